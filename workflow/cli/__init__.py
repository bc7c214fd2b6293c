"""The `soilbin` command line: the parser and one module per group of verbs."""
from .main import main

__all__ = ["main"]
