"""XDMF views of a run's stored fields: they read back (meshio, h5py) with the stored sizes and
values, beside the HDF5 file or exported elsewhere, written whole or not at all; and through the
worker and ``lmee export``. Synthetic fields (tests/store/standin.py); the finite-element fields
themselves are tested in tests/physics/test_fields.py."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest
from typer.testing import CliRunner

from lmee_hpc.cli import get_app
from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store.arrays import arrays_path, write_arrays
from lmee_hpc.store.xdmf import FieldsMissing, export_fields, write_xdmf

import standin
from svc import write_job

pytestmark = pytest.mark.serial


class _Comm:
    rank, size = 0, 1


def _run(tmp_path, fields=True):
    job, _ = job_from_data({"name": "f", "geometry": {"family": "linear", "n": 2},
                            "loading": {"lambda_max": 1.5, "steps": 2},
                            "outputs": {"fields": fields}})
    plan = job.expand()[0]
    res = standin.run_scene(plan.scene, _Comm())
    return plan.run_id, res, write_arrays(arrays_path(tmp_path, plan.run_id), plan.run_id, res)


def _read(xdmf):
    """(points, cells, [(t, point_data, cell_data)]) through meshio's XDMF time-series reader."""
    with meshio.xdmf.TimeSeriesReader(str(xdmf)) as r:
        points, cells = r.read_points_cells()
        return points, cells, [r.read_data(k) for k in range(r.num_steps)]


def test_xdmf_beside_the_hdf5_file_reads_back(tmp_path):
    rid, res, h5 = _run(tmp_path)
    files = write_xdmf(h5, rid)
    assert [f.name for f in files] == [f"{rid}.lm.xdmf", f"{rid}.elastomer.xdmf"]
    assert not [f for f in h5.parent.iterdir() if f.name.endswith(".tmp")]
    want = res.fields
    for part, f in zip(("lm", "elastomer"), files):
        points, cells, steps = _read(f)
        g = want[part]
        assert points.shape == g["geometry"].shape and np.array_equal(points, g["geometry"])
        assert cells[0].type == "tetra" and np.array_equal(cells[0].data, g["topology"])
        assert [t for t, _, _ in steps] == pytest.approx([1.0, 1.25, 1.5])
        for (t, point, cell), (i, st) in zip(steps, sorted(g["steps"].items())):
            for name, value in st.items():
                got = point[name] if name in point else cell[name][0]
                assert got.shape == value.shape and np.allclose(got, value), (part, name)
        root = ET.parse(f).getroot()
        assert root.get("Version") == "3.0"
        # the heavy data are references into the run's own HDF5 file, by relative name
        refs = {d.text.split(":")[0] for d in root.iter("DataItem")}
        assert refs == {h5.name}
    with h5py.File(h5) as f:
        assert f["fields"].attrs["format"] == "lmee-fields-1"
        assert f["fields/lm/steps/2/current_density"][()] == pytest.approx([1 / 1.5, 1 / 1.5])


def test_export_elsewhere_copies_the_arrays(tmp_path):
    rid, res, h5 = _run(tmp_path / "results")
    out = tmp_path / "paraview"
    files = export_fields(h5, out, rid)
    assert sorted(f.name for f in files) == sorted(
        [f"{rid}.fields.h5", f"{rid}.lm.xdmf", f"{rid}.elastomer.xdmf"])
    h5.unlink()  # the exported folder stands alone
    points, cells, steps = _read(out / f"{rid}.lm.xdmf")
    assert points.shape == (5, 3) and cells[0].data.shape == (2, 4) and len(steps) == 3
    assert steps[-1][1]["displacement"][:, 0] == pytest.approx(0.5 * points[:, 0])


def test_no_fields_is_refused_and_writes_nothing(tmp_path):
    rid, _, h5 = _run(tmp_path, fields=False)
    before = sorted(p.name for p in h5.parent.iterdir())
    with pytest.raises(FieldsMissing, match="outputs.fields"):
        write_xdmf(h5, rid)
    with pytest.raises(FieldsMissing):
        export_fields(h5, tmp_path / "elsewhere", rid)
    assert sorted(p.name for p in h5.parent.iterdir()) == before
    assert not (tmp_path / "elsewhere").exists() or not any((tmp_path / "elsewhere").iterdir())


def test_worker_writes_xdmf_and_lmee_export(tmp_path):
    runner = CliRunner()
    spec = write_job(tmp_path, name="fx", grid={"k": [1.5]}, outputs={"fields": True})
    plain = write_job(tmp_path, name="plain", grid={"k": [1.6]})
    url = f"sqlite:///{tmp_path / 'lmee.db'}"

    def lmee(*args):
        return runner.invoke(get_app(), [str(a) for a in args])

    for s in (spec, plain):
        r = lmee("submit", s, "--db", url)
        assert r.exit_code == 0, r.output
    r = lmee("worker", "--db", url, "--idle-exit", "--pipeline", "standin:run_scene",
             "--poll", "0.05")
    assert r.exit_code == 0, r.output
    r = lmee("query", "--db", url, "--columns", "run_id,job", "--format", "json")
    rows = {row["job"]: row["run_id"] for row in json.loads(r.output)}
    rid = rows["fx"]
    h5 = next((tmp_path / "results" / "arrays").rglob(f"{rid}.h5"))
    assert (h5.parent / f"{rid}.lm.xdmf").exists()  # written by the worker with the HDF5 file
    assert (h5.parent / f"{rid}.elastomer.xdmf").exists()
    r = lmee("export", rid[:8], "--db", url, "--out", tmp_path / "pv")
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output and (tmp_path / "pv" / f"{rid}.lm.xdmf").exists()
    assert len(_read(tmp_path / "pv" / f"{rid}.elastomer.xdmf")[2]) == 4  # λ = 1 and 3 steps
    r = lmee("export", rows["plain"], "--db", url)
    assert r.exit_code == 4 and "outputs: {fields: true}" in r.output
    r = lmee("export", "ffffff", "--db", url)
    assert r.exit_code == 4 and "no run" in r.output
