"""pvfc: passive velocity field control of redundant cable-driven robots."""

__version__ = "0.1.0"
