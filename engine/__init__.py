"""soilbin's DEM engine: rigid clumps of spheres, walls, Yade-compatible contact laws.

Arrays in, arrays out; SI units everywhere. The engine knows no YAML, files or campaigns.
"""
from . import threading_layer
from ._jit_cache import clear_stale_cache

threading_layer.choose()  # before any parallel loop: see the module
clear_stale_cache()

from .materials import Material  # noqa: E402
from .scene import Scene, SceneBuilder  # noqa: E402
from .simulation import Simulation, SimulationDiverged  # noqa: E402
from .version import ENGINE_VERSION  # noqa: E402

__all__ = ["ENGINE_VERSION", "Material", "Scene", "SceneBuilder", "Simulation",
           "SimulationDiverged"]
