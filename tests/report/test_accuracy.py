"""``lmee report accuracy`` on a real three-level study of a straight cylinder (electrostatics
only, λ_max = 1: seconds)."""

from __future__ import annotations

import csv
import importlib
import json
import math

import pytest
import yaml

from svc import lmee

# ---------------------------------------------------------------------------------------------
# The CLI on the real pipeline

def _pipeline_error() -> str | None:
    try:
        mod = importlib.import_module("lmee_hpc.pipeline")
    except Exception as exc:  # noqa: BLE001
        return f"lmee_hpc.pipeline does not import ({type(exc).__name__}: {exc})"
    return None if hasattr(mod, "run_scene") else "lmee_hpc.pipeline has no run_scene"


_why = _pipeline_error()
needs_pipeline = pytest.mark.skipif(_why is not None, reason=_why or "")


def _study(tmp, name, h):
    doc = {"name": name, "geometry": {"family": "cylinder", "r": 0.5, "length": 6.0},
           "loading": {"lambda_max": 1.0, "steps": 1}, "mesh": {"h": h},
           "convergence": {"levels": 3, "ratio": 1.5}}
    spec = tmp / f"{name}.yaml"
    spec.write_text(yaml.safe_dump(doc, sort_keys=False))
    return spec


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    if _why is not None:
        pytest.skip(_why)
    tmp = tmp_path_factory.mktemp("acc")
    url = f"sqlite:///{tmp / 'lmee.db'}"
    for name, h in (("cyl-coarse", 0.8), ("cyl", 0.4)):
        r = lmee("run", _study(tmp, name, h), "--db", url, cwd=tmp, timeout=300)
        assert r.returncode == 0, r.stderr[-3000:]
    return tmp, url


@needs_pipeline
@pytest.mark.serial
def test_report_accuracy_errors_decrease(studies):
    """h = 0.4, 0.267, 0.178 R: Ω0 converges monotonically; errors fall with the level."""
    tmp, url = studies
    out = tmp / "out"
    r = lmee("report", "accuracy", "--job", "cyl", "--db", url, "--out", out, cwd=tmp)
    assert r.returncode == 0, r.stderr
    assert "Omega0: richardson, order p =" in r.stdout
    assert (out / "accuracy.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "accuracy.txt").read_text() in r.stdout
    rows = list(csv.DictReader((out / "accuracy.csv").open()))
    assert [int(x["level"]) for x in rows] == [0, 1, 2]
    assert [float(x["h"]) for x in rows] == pytest.approx([0.4, 0.4 / 1.5, 0.4 / 2.25])
    assert all(int(x["dofs"]) > 0 and float(x["wall_time_s"]) > 0 for x in rows)
    errs = [float(x["Omega0_error"]) for x in rows]
    assert errs[0] > errs[1] > errs[2] > 0
    p = float(rows[0]["Omega0_order"])
    assert 0.5 <= p <= 6
    # Exact Ω0 of the straight cylinder: L/(σπr²) → Ω0·σ·R = 6/(π/4); the estimate is an
    # order of magnitude, so only check the extrapolation lands within 2 % of it.
    lim = float(rows[0]["Omega0_extrapolated"])
    q = json.loads(lmee("query", "--job", "cyl", "--db", url, "--format", "json").stdout)
    scale = q[0]["omega0_dimless"] / q[0]["omega0"]
    dimless = lim * scale
    assert dimless == pytest.approx(6.0 / (math.pi * 0.25), rel=0.02)
    # λ_max = 1: ΔΩ/Ω0 is 0 on every level and there is no G; the table says so.
    assert "round-off" in rows[0]["dR/Omega0@lmax_note"]
    assert rows[0]["G_note"]


@needs_pipeline
@pytest.mark.serial
def test_report_accuracy_refuses_pre_asymptotic(studies):
    """h = 0.8, 0.533, 0.356 R is too coarse for r = 0.5: Ω0 does not converge monotonically,
    and the report says so instead of printing a number."""
    tmp, url = studies
    out = tmp / "coarse"
    r = lmee("report", "accuracy", "--job", "cyl-coarse", "--db", url, "--out", out, cwd=tmp)
    assert r.returncode == 0, r.stderr
    assert "Omega0: no estimate (richardson-refused: non-monotone)" in r.stdout
    rows = list(csv.DictReader((out / "accuracy.csv").open()))
    assert all(x["Omega0_error"] == "" and "non-monotone" in x["Omega0_note"] for x in rows)
    assert (out / "accuracy.png").exists()


def test_report_accuracy_without_study(tmp_path):
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    from lmee_hpc.store import open_store

    open_store(url, tmp_path / "results").dispose()
    r = lmee("report", "accuracy", "--db", url, "--out", tmp_path / "o")
    assert r.returncode == 0
    assert "no finished convergence study" in r.stderr
