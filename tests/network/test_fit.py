"""Link-law fit through the real store: submit a pair/contact calibration job, run it with a
synthetic pipeline whose law is known, fit, store, and use the law in a network run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.geometry.graph import link_resistance
from lmee_hpc.network.fit import fit_law
from lmee_hpc.network.law import LinkState, contact_proxy
from lmee_hpc.network.store import list_laws, load_law, save_law
from lmee_hpc.result import RunResult, StepRecord
from lmee_hpc.spec.job import RunSpec, job_from_data
from lmee_hpc.store import queue
from lmee_hpc.worker import run_worker

pytestmark = pytest.mark.serial

C0 = 0.9  # synthetic FE/proxy ratio at λ = 1


def synthetic_f(k, theta, lam):
    """A smooth law that the fitted form can represent exactly."""
    c = math.cos(math.radians(theta)) ** 2
    return math.exp((lam - 1) * (-1.0 + 0.5 * k + 1.5 * c + 0.3 * k * c)
                    + (lam - 1) ** 2 * (0.2 - 0.1 * c))


def synthetic_pipeline(spec, comm, progress=None):
    g, ld = spec.geometry, spec.loading
    if g.family == "pair":
        om0 = C0 * float(link_resistance(g.k, 1.0, 1.0))
        f = [synthetic_f(g.k, g.theta, 1 + (ld.lambda_max - 1) * i / ld.steps)
             for i in range(1, ld.steps + 1)]
    else:
        om0 = 1.1 * float(contact_proxy(g.h, 1.0))
        f = [(1 + (ld.lambda_max - 1) * i / ld.steps) ** 2.5 for i in range(1, ld.steps + 1)]
    steps = [StepRecord(lam=1 + (ld.lambda_max - 1) * i / ld.steps, omega=om0 * fi, dR=fi - 1,
                        stress=0.0, stress_dimless=0.0) for i, fi in enumerate(f, 1)]
    return RunResult(family=g.family, params={}, radius=1.0, mu=1.0, sigma=1.0, length=1.0,
                     omega0=om0, omega0_dimless=om0, gauge_factor=None, gauge_fit="-",
                     lambda_max=ld.lambda_max, dR_at_lambda_max=f[-1] - 1,
                     secant_at_lambda_max=None, gamma=math.nan, gamma_path=None,
                     tortuosity=None, n_necks=None, neck_radii=[], n_droplets=2,
                     adjusted_pairs=[], steps=steps, dofs={}, cells=0, h=0.4, symmetry=[],
                     timings={}, wall_time_s=0.0, versions={}, solver_options={}, ranks=1,
                     memory_peak_mb=0.0, checks={})


def _calibrate(store):
    common = {"loading": {"lambda_max": 1.3, "steps": 3}, "mesh": {"neck_fillet": 0.15}}
    pair, _ = job_from_data({"name": "cal-pair", "geometry": {"family": "pair"}, **common,
                             "sweep": {"grid": {"k": [1.5, 1.7, 1.9],
                                                "theta": [0, 15, 30, 45, 60, 75, 90]}}})
    contact, _ = job_from_data({"name": "cal-contact", "geometry": {"family": "contact"},
                                **common, "sweep": {"grid": {"h": [0.2, 0.4, 0.6]}}})
    for job in (pair, contact):
        queue.submit(store, job, job.expand())
    run_worker(store=store, pipeline=synthetic_pipeline, idle_exit=True, lease_s=5, rich=False,
               poll_s=0.05, install_signals=False)


def test_fit_store_and_use(store, monkeypatch):
    _calibrate(store)
    rep = fit_law(store, ["cal-pair", "cal-contact"])
    cand = rep.candidates
    # the form contains the synthetic law: exact (to round-off) at held-back and all points
    assert cand["form"]["held_back"]["max_all"] < 1e-10
    assert rep.law.kind == "form"
    assert rep.law.errors["calibration"]["max_all"] < 1e-10
    # the table is exact at its own grid points, and its held-back error is the interpolation
    # error over a 30° θ spacing (θ = 15, 45, 75 held back), non-zero and below 5 %
    assert cand["table"]["calibration"]["max_all"] < 1e-12
    assert 1e-4 < cand["table"]["held_back"]["max_all"] < 0.05
    assert rep.hold_back == {"theta": [15, 45, 75]}
    assert rep.law.scale == pytest.approx([C0] * 3, rel=1e-12)
    assert rep.law.contact["scale"] == pytest.approx(1.1, rel=1e-12)
    law_id = save_law(store, rep.law, rep.job_id)
    assert save_law(store, rep.law, rep.job_id) == law_id  # idempotent
    rows = list_laws(store)
    assert [r["law_id"] for r in rows] == [law_id] and rows[0]["n_points"] == 21
    back = load_law(law_id, store=store)
    st = LinkState(omega0=np.ones(2), k=np.array([1.6, 1.8]), theta=np.array([20.0, 70.0]),
                   ratio=np.ones(2))
    assert back.link_factor(st, 1.2) == pytest.approx(
        [synthetic_f(1.6, 20, 1.2), synthetic_f(1.8, 70, 1.2)], rel=1e-10)
    assert back.provenance["calibration_jobs"] == rep.job_id

    # a network run names the law; the straight chain follows the calibrated f(k, 0°, λ)
    monkeypatch.setenv("LMEE_DB", store.url)
    from lmee_hpc.pipeline import run_scene
    spec = RunSpec.model_validate({"geometry": {"family": "linear", "k": 1.7, "n": 4},
                                   "solver": {"model": "network", "link_law": law_id},
                                   "loading": {"lambda_max": 1.3, "steps": 3}})
    r = run_scene(spec, None)
    assert r.omega0_dimless == pytest.approx(4 * C0 * float(link_resistance(1.7, 1, 1)),
                                             rel=1e-12)
    assert [s.dR for s in r.steps] == pytest.approx(
        [synthetic_f(1.7, 0, s.lam) - 1 for s in r.steps], rel=1e-9)
    assert r.error_method == "law_fit_propagation" and r.error_estimate < 1e-9
    assert r.solver_options["link_law"] == law_id


def test_submit_refuses_an_unknown_link_law(tmp_path):
    from svc import lmee
    job = tmp_path / "j.yaml"
    job.write_text("name: j\ngeometry: {family: linear}\n"
                   "solver: {model: network, link_law: law-0123456789abcdef}\n")
    out = lmee("submit", job, "--db", f"sqlite:///{tmp_path / 'x.db'}")
    assert out.returncode == 2 and "solver.link_law" in out.stderr
    assert "law-0123456789abcdef" in out.stderr


def test_the_form_turns_quadratic_in_k_over_a_wide_calibration():
    """Seven k values from 0.3 to 1.9 (the range of the random clusters' links): the fitted
    form gains k² terms and then represents a law quadratic in k exactly; a law linear in k
    keeps the 12-coefficient form (and old stored laws evaluate as before)."""
    from lmee_hpc.network.fit import QUADRATIC_K, CalPoint, _fit_form, form_eval

    def law(k, theta, lam):
        c = math.cos(math.radians(theta)) ** 2
        return math.exp((lam - 1) * (0.4 + 0.9 * k - 0.6 * k * k + 1.2 * c * (1 - 0.2 * k * k))
                        + (lam - 1) ** 2 * (0.1 * k * k - 0.3 * c))

    lams = (1.1, 1.3, 1.5)
    ks = (0.3, 0.6, 0.9, 1.2, 1.5, 1.7, 1.9)
    assert len(ks) >= QUADRATIC_K
    pts = [CalPoint(f"{k}-{t}", "pair", {"k": k, "theta": t, "ratio": 1.0, "rho": 0.15}, 1.0,
                    lams, tuple(law(k, t, lam) for lam in lams))
           for k in ks for t in (0, 30, 45, 60, 90)]
    coef = _fit_form(pts)
    assert len(coef) == 18
    for k, t in ((0.45, 20.0), (1.8, 75.0)):
        assert form_eval(coef, np.array([k]), np.array([t]), 1.4)[0] == pytest.approx(
            law(k, t, 1.4), rel=1e-10)
    few = [p for p in pts if p.params["k"] in (1.5, 1.7, 1.9)]
    assert len(_fit_form(few)) == 12


def test_a_table_law_states_its_held_back_error_not_its_zero_calibration_error():
    """A table reproduces its grid exactly, so its calibration error is 0 by construction; the
    error it states (what a network run propagates) is the held-back one. A form states its
    calibration error."""
    from lmee_hpc.network.law import TableLaw

    errors = {"calibration": {"lam": [1.25, 1.5], "rms": [0.0, 0.0], "max": [0.0, 0.0]},
              "held_back": {"lam": [1.25, 1.5], "rms": [0.02, 0.06], "max": [0.05, 0.12]}}
    table = TableLaw(kind="table", axes={"k": [1.5, 1.9], "theta": [0.0, 90.0],
                                         "lam": [1.25, 1.5]},
                     values=np.ones((2, 2, 2)).tolist(), errors=errors)
    assert table.relative_error(1.5) == {"rms": pytest.approx(0.06), "max": pytest.approx(0.12)}
    assert table.relative_error(1.375)["rms"] == pytest.approx(0.04)
    form = TableLaw(kind="form", axes=table.axes, values=[0.0] * 12,
                    errors={**errors, "calibration": {"lam": [1.25, 1.5], "rms": [0.01, 0.02],
                                                      "max": [0.02, 0.03]}})
    assert form.relative_error(1.5)["rms"] == pytest.approx(0.02)
