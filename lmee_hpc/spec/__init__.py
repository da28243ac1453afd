"""Pydantic specs: one scene (:mod:`.scene`) and jobs of many scenes (:mod:`.job`)."""

from .scene import (CustomGeometry, CylinderGeometry, DETERMINISTIC_GEOMETRIES, DiamondGeometry,
                    Geometry, HorseshoeGeometry, LinearGeometry, Loading, Material, MeshOptions,
                    Outputs, PentahedralGeometry, RectangularGeometry, SawtoothGeometry, SceneSpec,
                    SolverOptions, TetrahedralGeometry)

__all__ = ["CustomGeometry", "CylinderGeometry", "DETERMINISTIC_GEOMETRIES", "DiamondGeometry",
           "Geometry", "HorseshoeGeometry", "LinearGeometry", "Loading", "Material", "MeshOptions",
           "Outputs", "PentahedralGeometry", "RectangularGeometry", "SawtoothGeometry", "SceneSpec",
           "SolverOptions", "TetrahedralGeometry"]
