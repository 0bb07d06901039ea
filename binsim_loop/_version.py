"""The package version (also in pyproject.toml; every saved run records it)."""

__version__ = "0.2.0"
