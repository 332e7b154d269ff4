"""whirl-rig: control, acquisition and analysis of a whirl-flutter wind-tunnel demonstrator.

The repository's top-level folders are mapped under this namespace:
``whirlrig.rig``, ``whirlrig.predictions``, ``whirlrig.drivers``,
``whirlrig.procedures`` and ``whirlrig.analysis``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("whirl-rig")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
