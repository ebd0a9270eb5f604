"""The version of cnnpath (``cnnpath.__version__``), importable from every layer."""

__version__ = "0.1.0"
