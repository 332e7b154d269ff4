"""The bottom layer: errors, clock, samples, the acquisition bus, the rig description (schema,
loading, overrides) and the whirl convention shared by predictions and analysis.

Everything above imports from here; nothing here imports from above (``pyproject.toml``'s
import-linter contracts).
"""
