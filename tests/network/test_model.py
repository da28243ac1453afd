"""The network model through ``run_scene``: exact answers of the affine law, records, specs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.errors import SpecInvalid
from lmee_hpc.geometry.graph import link_resistance
from lmee_hpc.network.law import AffineLaw, eshelby_gauge
from lmee_hpc.pipeline import run_scene
from lmee_hpc.spec.job import RunSpec, canonical_json, job_from_data


def _spec(geometry, **loading):
    return RunSpec.model_validate({"geometry": geometry, "solver": {"model": "network"},
                                   "loading": {"lambda_max": 1.5, "steps": 5, **loading}})


def test_straight_chain_is_the_series_sum_and_pouillet():
    # 5 droplets, 4 links of k = 1.7; the end droplets are centred on the faces (ideal contacts)
    r = run_scene(_spec({"family": "linear", "k": 1.7, "n": 4}), None)
    assert r.omega0_dimless == pytest.approx(4 * float(link_resistance(1.7, 1.0, 1.0)), rel=1e-12)
    # affine wires along x: Ω ∝ λ², the quadratic fit of G is exact
    assert [s.dR for s in r.steps] == pytest.approx([s.lam ** 2 - 1 for s in r.steps], rel=1e-10)
    assert r.gauge_factor == pytest.approx(2.0, rel=1e-9)
    assert r.error_method == "affine_vs_eshelby"
    expected = abs(math.expm1(0.5 * float(eshelby_gauge(1.7, 0.0))) - 1.25)
    assert r.error_estimate == pytest.approx(expected, rel=1e-9)
    assert r.gamma_path == math.inf and r.tortuosity == pytest.approx(1.0)
    assert r.checks["network"]["max_current_imbalance"] < 1e-10


@pytest.mark.parametrize("theta", [20.0, 50.0])
def test_sawtooth_follows_the_affine_link_law(theta):
    r = run_scene(_spec({"family": "sawtooth", "k": 1.7, "theta": theta, "n": 4}), None)
    c2 = math.cos(math.radians(theta)) ** 2
    assert [s.dR for s in r.steps] == pytest.approx(
        [s.lam ** 2 * c2 + (1 - c2) / s.lam - 1 for s in r.steps], rel=1e-9)
    # G is the pipeline's fit (quadratic through the first three steps) of this exact curve;
    # its bias against the slope 2c² − (1 − c²) comes from the cubic term −(1 − c²)(λ − 1)³
    from lmee_hpc.pipeline import gauge_factor
    exact = gauge_factor([s.lam for s in r.steps],
                         [s.lam ** 2 * c2 + (1 - c2) / s.lam - 1 for s in r.steps])[0]
    assert r.gauge_factor == pytest.approx(exact, rel=1e-9)
    assert r.gauge_factor == pytest.approx(2 * c2 - (1 - c2), abs=0.03 * (1 - c2))


def test_tellegen_gauge_factor_is_the_slope_of_the_curve():
    # G = Σ wₑ G_link,e (power-weighted link gauge factors) against a fine finite difference
    spec = _spec({"family": "random", "Lx": 12, "Ly": 12, "Lz": 12, "phi": 0.4, "seed": 5,
                  "placement": "boolean"}, lambda_max=1.0001, steps=1)
    r = run_scene(spec, None)
    slope = r.steps[0].dR / 1e-4  # the curvature term of the affine law adds O(1e-4)
    assert r.checks["network"]["gauge_factor_tellegen"] == pytest.approx(slope, abs=5e-4)


def test_random_cluster_record_and_dead_ends():
    spec = _spec({"family": "random", "Lx": 8, "Ly": 8, "Lz": 8, "phi": 0.35, "seed": 2,
                  "mechanics_droplets": "all"})
    r = run_scene(spec, None)
    assert r.percolates and r.n_droplets > 0 and len(r.steps) == 5
    net = r.checks["network"]
    # dead ends and side branches carry no current: the backbone-only scene gives the same Ω
    rb = run_scene(_spec({**spec.geometry.model_dump(), "mechanics_droplets": "backbone"}), None)
    assert rb.omega0_dimless == pytest.approx(r.omega0_dimless, rel=1e-9)
    assert rb.checks["network"]["nodes"] <= net["nodes"]
    assert math.isnan(r.steps[0].stress)
    d = r.to_dict()
    assert d["solver_options"]["model"] == "network"


@pytest.mark.parametrize("placement", ["boolean", "sequential"])
def test_not_percolating_is_a_result(placement):
    r = run_scene(_spec({"family": "random", "Lx": 20, "Ly": 6, "Lz": 6, "phi": 0.05, "seed": 0,
                         "placement": placement}), None)
    assert not r.percolates and r.omega0 == math.inf and r.gauge_factor is None
    assert r.n_droplets > 0 and r.steps == []


def test_defaults_keep_run_ids_and_invalid_combinations_fail_at_submit():
    fem = RunSpec.model_validate({"geometry": {"family": "linear"}})
    text = canonical_json(fem.model_dump(mode="json"))
    assert '"model"' not in text and "link_law" not in text and "placement" not in text
    with pytest.raises(SpecInvalid, match="placement"):
        job_from_data({"name": "x", "geometry": {"family": "random", "placement": "boolean"}}
                      )[0].expand()
    with pytest.raises(SpecInvalid, match="solver.model"):
        job_from_data({"name": "x", "geometry": {"family": "cylinder"},
                       "solver": {"model": "network"}})[0].expand()
    with pytest.raises(SpecInvalid, match="link_law"):
        job_from_data({"name": "x", "geometry": {"family": "linear"},
                       "solver": {"model": "network", "link_law": "law-zz"}})[0].expand()


def test_affine_law_gauge_at_two_angles():
    # G_link = 2cos²θ − sin²θ: 2 along the stretch, −1 across it, 0 at tan²θ = 2
    law = AffineLaw()
    from lmee_hpc.network.law import LinkState
    st = LinkState(omega0=np.ones(3), k=np.full(3, 1.7), theta=np.array([0.0, 90.0, 54.7356]),
                   ratio=np.ones(3))
    h = 1e-6
    g = (law.link_factor(st, 1 + h) - law.link_factor(st, 1 - h)) / (2 * h)
    assert g == pytest.approx([2.0, -1.0, 0.0], abs=1e-6)


@pytest.mark.mpi
def test_every_rank_gets_the_same_network_result(comm):
    # rank 0 computes, the group receives its record (the model is serial SciPy)
    spec = _spec({"family": "random", "Lx": 8, "Ly": 8, "Lz": 8, "phi": 0.35, "seed": 4})
    r = run_scene(spec, comm)
    values = comm.allgather((r.omega0_dimless, r.dR_at_lambda_max, r.ranks))
    assert all(v == values[0] for v in values) and values[0][2] == comm.size


def test_a_network_run_imports_no_finite_element_stack():
    import subprocess
    import sys
    code = ("import sys\n"
            "from lmee_hpc.spec.job import RunSpec\n"
            "from lmee_hpc.pipeline import run_scene\n"
            "s = RunSpec.model_validate({'geometry': {'family': 'random', 'placement': 'boolean',"
            " 'Lx': 10, 'Ly': 10, 'Lz': 10, 'phi': 0.4}, 'solver': {'model': 'network'}})\n"
            "run_scene(s, None)\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'dolfinx', 'petsc4py', 'ufl', 'basix', 'gmsh', 'h5py'}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
