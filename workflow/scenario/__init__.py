"""The soil-bin scenario: particles and the settled bed, the tools (parametric sweeps and STL
meshes), the tool's placement and pass with its recorders and energy ledger. Imports only the
engine."""
from pathlib import Path

from soilbin.engine.version import code_digest

# of this package's modules, docstrings and comments aside: part of every bed's and run's
# identity, so that results of older scenario code are computed again, not reused
CODE_DIGEST = code_digest(Path(__file__).resolve().parent)
