"""The package's version, its one source: pyproject.toml reads it from here (``dynamic``)."""
__version__ = "0.1.0"
