"""Geometry layer: droplet centres per family, overlap graph, path statistics, LM volume.

Pure NumPy/SciPy/NetworkX; lengths in units of the droplet radius R. The entry point is
:func:`build_scene`, which turns a geometry spec into a :class:`Scene` for the mesher;
:func:`union_volume` / :func:`scene_lm_volume` give the exact liquid-metal volume the mesher checks
its booleans against.
"""

from .build import build_scene
from .scene import AdjustedPair, NetworkStats, PathStats, Scene
from .volume import scene_lm_volume, union_volume

__all__ = ["AdjustedPair", "NetworkStats", "PathStats", "Scene", "build_scene", "scene_lm_volume",
           "union_volume"]
