"""Device backends, one module per URL scheme, imported only when a URL asks for it
(``drivers/registry.py``): ``sim`` (digital twin), ``serial`` (pyserial), ``can``
(python-can), ``manual`` (operator in the loop)."""
