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
