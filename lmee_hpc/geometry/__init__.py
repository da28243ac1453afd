"""Geometry layer: droplet centres per family, overlap graph, path statistics, LM volume.

Pure NumPy/SciPy/NetworkX; lengths in units of the droplet radius R. The entry point is
:func:`build_scene`, which turns a geometry spec into a :class:`Scene` for the mesher.
"""

from .build import build_scene
from .scene import AdjustedPair, PathStats, Scene

__all__ = ["AdjustedPair", "PathStats", "Scene", "build_scene"]
