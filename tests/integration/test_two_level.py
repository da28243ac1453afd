"""The real pipeline's two-level error estimate through ``lmee run`` and ``lmee query``, on the
smallest real scene (straight cylinder, L = 3R, h = 0.5R, λ_max = 1.1 in one step: seconds)."""

from __future__ import annotations

import json
import math

import pytest
import yaml

from svc import lmee
from test_real_pipeline import needs_pipeline

pytestmark = pytest.mark.serial

SPEC = {"name": "cyl-2lvl", "geometry": {"family": "cylinder", "length": 3.0},
        "loading": {"lambda_max": 1.1, "steps": 1}, "mesh": {"h": 0.5},
        "outputs": {"error_estimate": "two_level"}}


@needs_pipeline
def test_two_level_estimate_is_stored_and_shown(tmp_path):
    spec = tmp_path / "cyl.yaml"
    spec.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    r = lmee("run", spec, "--db", url, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    (row,) = json.loads(lmee("query", "--db", url, "--format", "json", cwd=tmp_path).stdout)
    assert row["state"] == "DONE"
    assert row["error_method"] == "two_level(p=2)"
    err = row["error_estimate"]
    assert isinstance(err, float) and math.isfinite(err) and 0 < err < 0.05
    t_coarse = row["t_error_estimate"]
    assert 0 < t_coarse < row["wall_time_s"]
    table = lmee("query", "--db", url, cwd=tmp_path).stdout
    assert "error_method" in table.splitlines()[0] and "two_level(p=2)" in table


@needs_pipeline
def test_nested_two_level_gives_every_quantity_an_error_and_query_shows_it(tmp_path):
    """mesh.refine = 1: the coarse level is the same gmsh mesh unrefined (nested, ratio 2);
    Ω0, ΔΩ/Ω0 and G each get an estimate, queryable as columns, with the dual bound of Ω0."""
    doc = dict(SPEC, name="cyl-nested", mesh={"h": 0.6, "refine": 1},
               outputs={"error_estimate": "two_level", "resistance_bounds": True})
    spec = tmp_path / "cyl.yaml"
    spec.write_text(yaml.safe_dump(doc, sort_keys=False))
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    r = lmee("run", spec, "--db", url, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    (row,) = json.loads(lmee("query", "--db", url, "--format", "json", cwd=tmp_path).stdout)
    assert row["error_method"] == "two_level_nested(p=2)"
    assert row["h"] == pytest.approx(0.3)  # the refined size, mesh.h / 2
    # the faceted cylinder's Ω0 converges like h² (a few per cent here); the stretch of a
    # prism is homogeneous, so ΔΩ/Ω0 and G are exact up to the faceting's small effect
    assert 1e-3 < row["omega0_error"] / row["omega0"] < 0.2
    assert 0 <= row["gauge_factor_error"] < 1e-3 and 0 <= row["dR_error"] < 1e-3
    assert row["omega0"] <= row["omega0_upper"] < row["omega0"] * (1 + 1e-3)
    picked = json.loads(lmee("query", "--db", url, "--format", "json", "--columns",
                             "gauge_factor,gauge_factor_error", "--where",
                             "gauge_factor_error < 1", cwd=tmp_path).stdout)
    assert len(picked) == 1 and set(picked[0]) >= {"gauge_factor", "gauge_factor_error"}
    pts = json.loads(lmee("query", "--db", url, "--curves", "--format", "json",
                          cwd=tmp_path).stdout)
    assert [p["lambda"] for p in pts] == pytest.approx([1.0, 1.1])
    for p in pts:  # the bound per step: Ω_h ≤ Ω_up, ΔΩ/Ω0 inside its interval
        assert p["omega"] <= p["omega_upper"] and p["dR_low"] <= p["dR"] <= p["dR_high"]
