"""The names of the identification methods (``identify(method=...)``, the plan's ``acquisition.method``),
in a module of their own so that a plan or a CLI parser can name them without importing the
identification's numerical stack (scipy.signal: 2 s at start-up)."""

__all__ = ["METHODS"]

METHODS = ("auto", "era", "logdec", "ssi", "rdt")
