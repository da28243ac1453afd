"""The cluster projection of ``bench/random_scale.py --project``: the cost laws it fits and the
run it plans, on runs made from known laws (no solves here; the measured series is in
bench/RESULTS.md)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "bench" / "random_scale.py"


@pytest.fixture(scope="module")
def rs():
    spec = importlib.util.spec_from_file_location("random_scale", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# the laws the synthetic runs follow: mechanics s per load step = A·m^B, extension s per step =
# AE·m, MB per rank = 0.01·m, efficiency E of a doubling, 10 Newton iterations per step
A, B, AE, E = 2e-6, 1.25, 5e-5, 0.8


def run(ranks: int, dofs: int) -> dict:
    m = dofs / ranks
    s_step = A * m ** B / (E if ranks == 2 else 1.0)
    s_ext = AE * m / (E if ranks == 2 else 1.0)
    return {"ranks": ranks, "solver": "iterative", "dofs": {"mechanics": dofs}, "n_droplets": 17,
            "newton": [10, 10], "krylov": [1000, 1000], "memory_mb": [0.01 * m] * ranks,
            "timings": {"assembly": 0.25 * 2 * s_step, "factorisation": 0.25 * 2 * s_step,
                        "solve": 0.5 * 2 * s_step, "extension": 2 * s_ext}}


MESHED = {"ranks": 1, "n_droplets": 100, "cells": 10 ** 6, "dofs": {"mechanics": 10 ** 6},
          "timings": {"mesh": 100.0}, "memory_mb": [5000.0]}


def test_fit_recovers_the_laws_the_runs_follow(rs):
    solved = [rs.per_newton(run(1, 100_000)), rs.per_newton(run(1, 200_000)),
              rs.per_newton(run(2, 400_000))]
    model = rs.fit(solved, "iterative")
    assert model["a"] == pytest.approx(A, rel=1e-9) and model["b"] == pytest.approx(B, rel=1e-9)
    assert model["ae"] == pytest.approx(AE, rel=1e-9) and model["be"] == pytest.approx(1.0)
    assert model["eff"] == pytest.approx(E, rel=1e-9)
    assert model["per_step"] == 10 and model["hi"] == 200_000
    assert rs.fit(solved[:2], "iterative") is None  # no 2-rank run: no efficiency


def test_plan_keeps_ranks_within_the_measured_size_and_the_node_memory(rs):
    model = rs.fit([rs.per_newton(run(1, 100_000)), rs.per_newton(run(1, 200_000)),
                    rs.per_newton(run(2, 400_000))], "iterative")
    p = rs.plan(model, 1.6e6, MESHED)
    # 1.6 M dofs: 8 ranks bring the dofs per rank to the measured 200 k (16 would be below it)
    assert p["ranks"] == 8 and p["per_rank"] == 200_000
    m, slow = 200_000, E ** 3
    expected = (100.0 * 1.6 + 5 * A * m ** B / slow + 5 * AE * m / slow) / 3600
    assert p["wall_h"] == pytest.approx(expected, rel=1e-9)
    assert p["core_h"] == pytest.approx(8 * expected, rel=1e-9)
    assert p["mesh_mb"] == pytest.approx(8000.0)
    # the same Krylov count in every run: holding it flat changes nothing
    assert model["krylov_step"] == 1000 and model["eff_flat"] == pytest.approx(E, rel=1e-9)
    assert p["wall_h_flat"] == pytest.approx(expected, rel=1e-9)
    # a node with less memory per core than the law asks for at 200 k dofs: twice the ranks
    tight = dict(model, am=0.03, bm=1.0)  # 6000 MB at 200 k > 4000 MB per core
    assert rs.plan(tight, 1.6e6, MESHED)["ranks"] == 16
    # MUMPS-like memory that doubles with every doubling of the ranks never comes down: the
    # plan stops at the smallest measured dofs per rank (100 k: 16 ranks) and says it is over
    assert model["grow"] == pytest.approx(1.0) and model["compound"] is False
    over = rs.plan(dict(model, grow=2.0, compound=True), 1.6e6, MESHED)
    assert over["fits"] is False and over["ranks"] == 16 and over["mb"] == pytest.approx(16000)
    # a Krylov solver's step from 1 to 2 ranks is taken once: 2 × 2000 MB fits at 8 ranks
    once = rs.plan(dict(model, grow=2.0), 1.6e6, MESHED)
    assert once["fits"] and once["ranks"] == 8 and once["mb"] == pytest.approx(4000)


def test_project_reads_the_scripts_own_output(rs, tmp_path, capsys):
    log = tmp_path / "series.log"
    runs = [run(1, 100_000), run(1, 200_000), run(2, 400_000), MESHED]
    log.write_text("".join(f"  raw: {json.dumps(r)}\n  1 rank(s): noise\n" for r in runs))
    assert rs.main(["--project", str(log), "--targets", "100,200"]) == 0
    out = capsys.readouterr().out
    assert "| iterative | 2 | 17 | 400,000 | 200,000 | 20 (2) |" in out
    assert "| 200 backbone droplets | 2,000,000 | 16 |" in out
    with pytest.raises(SystemExit, match="no mesh-only run"):
        log.write_text("".join(f"  raw: {json.dumps(r)}\n" for r in runs[:3]))
        rs.main(["--project", str(log)])
