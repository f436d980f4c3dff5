"""The package's version, for the files it writes and ``drrs --version``."""

__version__ = "0.1.0"
