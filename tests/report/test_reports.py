"""``lmee report curves|gamma``: PNG + CSV from stored results (stand-in pipeline data)."""

from __future__ import annotations

import csv

import pytest

from svc import lmee, write_job

pytestmark = pytest.mark.serial


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rep")
    url = f"sqlite:///{tmp / 'lmee.db'}"
    spec = write_job(tmp, name="saw", family="sawtooth",
                     grid={"k": [1.5, 1.7], "theta": [30.0, 45.0]})
    r = lmee("run", spec, "--db", url, "--pipeline", "standin:run_scene", cwd=tmp)
    assert r.returncode == 0, r.stderr
    return tmp, url


def test_curves_png_and_csv(filled):
    tmp, url = filled
    out = tmp / "out"
    r = lmee("report", "curves", "--job", "saw", "--db", url, "--out", out)
    assert r.returncode == 0, r.stderr
    (png,) = out.glob("curves-saw-*.png")
    (table,) = out.glob("curves-saw-*.csv")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(table.open()))
    assert {"job", "run_id", "k", "theta", "lambda", "dR", "pouillet", "stress"} <= set(rows[0])
    assert len(rows) == 4 * 4  # 4 runs × (3 steps + λ = 1)
    last = rows[-1]
    assert float(last["pouillet"]) == pytest.approx(float(last["lambda"]) ** 2 - 1)


def test_gamma_png_and_csv(filled):
    tmp, url = filled
    out = tmp / "g"
    r = lmee("report", "gamma", "--db", url, "--out", out)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "gamma.csv").open()))
    assert len(rows) == 4 and {"gamma", "G_mean", "G_std", "count"} <= set(rows[0])
    g45 = [r for r in rows if "theta=45.0" in r["params"]]
    assert float(g45[0]["gamma"]) == pytest.approx(1.0)
    assert (out / "gamma.png").read_bytes()[:4] == b"\x89PNG"


def test_report_unknown_job_exit_4(filled):
    tmp, url = filled
    r = lmee("report", "curves", "--job", "nope", "--db", url, "--out", tmp / "x")
    assert r.returncode == 4
