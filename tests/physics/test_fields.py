"""Fields for ParaView (``outputs.fields``) against the exact homogeneous stretch of a straight
liquid-metal cylinder, on 1 and 2 ranks, and their XDMF files read back.

Cylinder r = 0.5 R along x through a box of length L = 3 R (quarter model), h = 0.5 R, λ 1 → 1.5
in one step. The exact state is a homogeneous isochoric stretch: u_x = (λ − 1)X; φ(X) = X/L on
the reference mesh; the current density in the deformed metal |j| = σV/(λL) (the wire is λ times
longer); det F = 1; the fluid pressure 0 (the elastomer around a through-going cylinder carries no
lateral stress); and in the elastomer, from σ_yy = μ(dev B̄)_yy − p = 0 with B̄ = diag(λ², 1/λ,
1/λ), p = μ(1/(3λ) − λ²/3) (−0.528 μ at λ = 1.5). Tolerances: the faceted lateral surface has
facets tilted against x (their vertices lie on the curved surface at different x), which bends
the current and the stretch locally; measured at this h: |j| within 1.2 % of exact in every cell,
φ within 1.2e-3, u_x within 3.1e-3 R, det F within 6.7e-3, the elastomer pressure within 1 %; the
bounds are about 2× these. A missing or inverted F⁻ᵀ in |j| would be off by 50 % at λ = 1.5.
"""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from lmee_hpc.pipeline import run_scene

from .scenes import spec

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

L = 3.0


def _cylinder(comm):
    return run_scene(spec({"family": "cylinder", "r": 0.5, "length": L}, lambda_max=1.5, steps=1,
                          h=0.5, outputs={"fields": True}), comm)


def _order(points):
    """A permutation sorting points by rounded coordinates (to match two numberings)."""
    key = np.round(points, 9)
    return np.lexsort(key.T[::-1])


def _compare(a: dict, b: dict, rtol=1e-8):
    """The same fields in two vertex and cell numberings."""
    for part in ("lm", "elastomer"):
        pa, pb = a[part], b[part]
        assert pa["geometry"].shape == pb["geometry"].shape
        assert pa["topology"].shape == pb["topology"].shape
        na, nb = _order(pa["geometry"]), _order(pb["geometry"])
        assert np.allclose(pa["geometry"][na], pb["geometry"][nb], atol=1e-12)
        ca = _order(pa["geometry"][pa["topology"]].mean(axis=1))
        cb = _order(pb["geometry"][pb["topology"]].mean(axis=1))
        for i in pa["steps"]:
            for name, va in pa["steps"][i].items():
                vb = pb["steps"][i][name]
                o_a, o_b = (ca, cb) if len(va) == len(pa["topology"]) else (na, nb)
                scale = max(1.0, float(np.abs(vb).max()))
                assert np.allclose(va[o_a], vb[o_b], rtol=rtol, atol=rtol * scale), (part, i, name)


@pytest.mark.mpi
def test_cylinder_fields_are_the_homogeneous_stretch(tmp_path):
    comm = MPI.COMM_WORLD
    r = _cylinder(comm)
    failure = None
    if comm.rank == 0:
        try:
            # C8 for the fields: the same mesh on one rank gives the same values
            ref = _cylinder(MPI.COMM_SELF).fields if comm.size > 1 else None
            _check_cylinder(r, ref, tmp_path)
        except Exception as exc:  # noqa: BLE001 - handed to every rank below
            failure = exc
    else:
        assert r.fields == {}  # the arrays live on rank 0
    failure = comm.bcast(failure, root=0)  # every rank passes or fails together
    if failure is not None:
        raise failure


def _check_cylinder(r, ref, tmp_path):
    f = r.fields
    assert f["format"] == "lmee-fields-1" and f["mirror"] == "y,z"
    assert f["lambda"] == pytest.approx([1.0, 1.5])
    lm, el = f["lm"], f["elastomer"]
    X, Xe = lm["geometry"], el["geometry"]
    for part in (lm, el):
        n = len(part["geometry"])
        assert part["topology"].min() == 0 and part["topology"].max() == n - 1
        assert len(np.unique(part["topology"])) == n  # every vertex belongs to a cell
    for i, lam in enumerate(f["lambda"]):
        st, se = lm["steps"][str(i)], el["steps"][str(i)]
        assert set(st) == {"displacement", "pressure", "potential", "current_density", "det_F"}
        assert set(se) == {"displacement", "pressure", "det_F"}
        assert st["current_density"].shape == (len(lm["topology"]),)
        assert st["displacement"].shape == X.shape and se["displacement"].shape == Xe.shape
        assert np.abs(st["current_density"] * lam * L - 1.0).max() < 0.025
        assert np.abs(st["potential"] - X[:, 0] / L).max() < 2.5e-3
        assert np.abs(st["displacement"][:, 0] - (lam - 1.0) * X[:, 0]).max() < 6e-3
        assert np.abs(se["displacement"][:, 0] - (lam - 1.0) * Xe[:, 0]).max() < 6e-3
        assert np.abs(st["det_F"] - 1.0).max() < 1.5e-2 and np.abs(se["det_F"] - 1.0).max() < 1.5e-2
        assert np.abs(st["pressure"]).max() < 1e-4
        assert se["pressure"] == pytest.approx(1.0 / (3.0 * lam) - lam ** 2 / 3.0, rel=0.02,
                                               abs=1e-12)
    if ref is not None:
        _compare(f, ref)

    # the files a user opens: the HDF5 arrays and their XDMF views, read back with meshio
    import meshio

    from lmee_hpc.store.arrays import write_arrays
    from lmee_hpc.store.xdmf import write_xdmf
    h5 = write_arrays(tmp_path / "ab" / "abcdef.h5", "abcdef", r)
    for path, part in zip(write_xdmf(h5, "abcdef"), ("lm", "elastomer")):
        with meshio.xdmf.TimeSeriesReader(str(path)) as rd:
            points, cells = rd.read_points_cells()
            assert points.shape == f[part]["geometry"].shape
            assert cells[0].data.shape == f[part]["topology"].shape
            assert rd.num_steps == 2
            t, point, cell = rd.read_data(1)
            assert t == pytest.approx(1.5)
            assert np.allclose(point["displacement"], f[part]["steps"]["1"]["displacement"])
            assert np.allclose(cell["det_F"][0], f[part]["steps"]["1"]["det_F"])
