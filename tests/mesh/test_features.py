"""``mesh.feature_size``: finer cells at the sub-cell CAD features that rims leave where they meet
a third droplet, and nothing changed in a scene without such features.

The option exists for the iterative mechanics solver: at h = 0.5 R the sliver cells on those
features make the displacement block's algebraic multigrid need 2–4× the iterations of an exact
block (bench/RESULTS.md, "Iterative mechanics with the default rims"). Small meshes here; the
iteration counts are measured in ``bench/random_scale.py --iterations … --feature-size F``.
"""

from __future__ import annotations

import pytest
from mpi4py import MPI

from lmee_hpc.geometry import build_scene
from lmee_hpc.mesh import build_mesh
from lmee_hpc.spec import SceneSpec
from lmee_hpc.spec.scene import MeshOptions


def _mesh(geometry: dict, **mesh):
    spec = SceneSpec.model_validate({"geometry": geometry, "mesh": {"h": 0.6, **mesh}})
    ms = build_mesh(build_scene(spec.geometry), spec.mesh, MPI.COMM_SELF)
    return ms, ms.mesh.topology.index_map(3).size_local


def test_feature_size_is_left_out_of_the_run_id_at_its_default():
    assert "feature_size" not in MeshOptions().model_dump(mode="json")
    assert MeshOptions(feature_size=0.2).model_dump(mode="json")["feature_size"] == 0.2
    with pytest.raises(ValueError, match="feature_size"):
        MeshOptions(feature_size=0.0)


def test_a_junction_gets_finer_cells_at_its_small_features():
    """Tetrahedral junction (k = 1.7, one cell): the rims meeting near the triple point leave
    edges shorter than h/2; with feature_size = 0.2 they are found and meshed finer (measured:
    27 short curves and 2 small faces; 4,615 → 6,070 cells), and the meshed liquid metal still
    passes the mesher's volume checks (it raises otherwise)."""
    geo = {"family": "tetrahedral", "n": 1}
    plain, n_plain = _mesh(geo)
    fine, n_fine = _mesh(geo, feature_size=0.2)
    assert "small_features" not in plain.info
    assert fine.info["small_features"]["curves"] > 0
    assert n_fine > 1.1 * n_plain
    lm = lambda ms: ms.volumes["lm_mesh"]  # noqa: E731
    assert lm(fine) == pytest.approx(lm(plain), rel=0.6 ** 2)


def test_a_scene_without_small_features_is_meshed_as_before():
    """A sharp two-droplet chain has no CAD feature below h/2 (its neck circle's quarter arcs are
    0.83 R long), so the option changes nothing: the same number of cells (gmsh is deterministic
    for the same model and size field). A rounded chain does have short curves, the rims' arcs
    of radius ρ on the mirror planes, and gets finer cells there too."""
    geo = {"family": "linear", "n": 1, "k": 1.7}
    _, n_plain = _mesh(geo, neck_fillet=0.0)
    fine, n_fine = _mesh(geo, neck_fillet=0.0, feature_size=0.2)
    assert fine.info["small_features"] == {"curves": 0, "surfaces": 0}
    assert n_fine == n_plain
