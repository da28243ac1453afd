"""The ``lmee`` CLI: exit codes, bad specs, idempotent submit, formats, masking, fast imports."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
import yaml
from typer.testing import CliRunner

from lmee_hpc.cli import get_app

from svc import LMEE, REPO, env, lmee, write_job

pytestmark = pytest.mark.serial  # subprocesses and databases: not under mpirun

runner = CliRunner()


def invoke(*args):
    return runner.invoke(get_app(), [str(a) for a in args])


def snapshot(db_path):
    """Every row of every table (the database 'unchanged' check)."""
    import sqlite3
    con = sqlite3.connect(db_path)
    tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")]
    snap = {t: sorted(map(repr, con.execute(f"SELECT * FROM {t}"))) for t in sorted(tables)}
    con.close()
    return snap


@pytest.fixture
def db(tmp_path):
    """A database holding one job, for 'unchanged' checks."""
    spec = write_job(tmp_path, name="base", grid={"k": [1.5, 1.6]})
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    r = invoke("submit", spec, "--db", url)
    assert r.exit_code == 0, r.output
    return url, tmp_path / "lmee.db"


GOOD = {"name": "bad", "geometry": {"family": "linear", "n": 2},
        "loading": {"lambda_max": 1.2, "steps": 2}}

BAD_SPECS = [
    ("name: x\ngeometry: {family: linear\n", "line"),                      # YAML syntax
    ("name: x\ngeometry:\n  family: linear\n  family: sawtooth\n", "duplicate key"),
    ("- just\n- a list\n", "mapping"),
    ({"geometry": {"family": "linear", "k": 2.0}}, "geometry.k"),          # touching rule
    ({"geometry": {"family": "linear", "k": -1}}, "geometry.k"),
    ({"geometry": {"family": "linear", "typo": 1}}, "geometry.typo"),     # unknown key
    ({"geometry": {"family": "linear", "n": "two"}}, "geometry.n"),       # wrong type
    ({"geometry": {"family": "nope"}}, "geometry"),                         # unknown family
    ({"geometry": {"family": "sawtooth", "theta": 0}}, "geometry.theta"),
    ({"geometry": {"family": "horseshoe", "theta2": 90}}, "geometry.theta2"),
    ({"geometry": {"family": "cylinder", "r": 0}}, "geometry.r"),
    ({"geometry": {"family": "linear", "radius": -1e-3}}, "geometry.radius"),
    ({"loading": {"lambda_max": 0.0}}, "loading.lambda_max"),              # λ_max ≤ 0
    ({"loading": {"lambda_max": 1.5, "steps": -3}}, "loading.steps"),
    ({"material": {"mu": -5}}, "material.mu"),                              # negative modulus
    ({"material": {"sigma": 0}}, "material.sigma"),
    ({"mesh": {"h": -0.1}}, "mesh.h"),
    ({"solver": {"newton_rtol": 2}}, "solver.newton_rtol"),
    ({"extra_top": 1}, "extra_top"),
    ({"sweep": {}}, "empty sweep"),                                         # empty sweep
    ({"sweep": {"grid": {"k": [1.5], "geometry.k": [1.6]}}}, "duplicate sweep key"),
    ({"sweep": {"grid": {"k": [1.5, 2.2]}}}, "geometry.k"),                # one bad run of many
    ({"sweep": {"zip": {"k": [1.5], "n": [2, 3]}}}, "same length"),
    ({"sweep": {"grid": {"material.mu": [1e5, -1]}}}, "material.mu"),
    ({"seeds": [1, 2]}, "seeds"),
    ({"output_dir": "../elsewhere"}, "output_dir"),                         # escaping path
    ({"output_dir": "/tmp/abs"}, "output_dir"),
]


@pytest.mark.parametrize("spec,needle", BAD_SPECS, ids=[f"kind{i}" for i in range(len(BAD_SPECS))])
def test_bad_spec_exit_2_names_field_database_unchanged(db, tmp_path, spec, needle):
    url, path = db
    before = snapshot(path)
    f = tmp_path / "bad.yaml"
    if isinstance(spec, str):
        f.write_text(spec)
    else:
        doc = json.loads(json.dumps(GOOD))
        for k, v in spec.items():
            doc[k] = v if not isinstance(v, dict) or k in ("sweep", "geometry") else \
                {**doc.get(k, {}), **v}
        f.write_text(yaml.safe_dump(doc))
    r = invoke("submit", f, "--db", url)
    assert r.exit_code == 2, r.output
    assert needle in r.output, r.output
    assert snapshot(path) == before


def test_bad_spec_through_the_real_console_script(db, tmp_path):
    url, path = db
    before = snapshot(path)
    f = tmp_path / "bad.yaml"
    f.write_text("name: x\ngeometry: {family: linear, k: 2.5}\n")
    r = lmee("submit", f, "--db", url)
    assert r.returncode == 2 and "geometry.k" in r.stderr
    assert snapshot(path) == before


def test_resubmit_queues_nothing_new(tmp_path):
    spec = write_job(tmp_path, name="again", grid={"k": [1.5, 1.6, 1.7]})
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    r1 = lmee("submit", spec, "--db", url)
    assert r1.returncode == 0 and "3 new runs" in r1.stdout
    r2 = lmee("submit", spec, "--db", url)
    assert r2.returncode == 0 and "0 new runs" in r2.stdout, r2.stdout
    st = lmee("status", "--db", url, "--format", "json")
    (job,) = json.loads(st.stdout)["jobs"]
    assert job["total"] == 3 and job["QUEUED"] == 3


def test_old_schema_database_refused(db, tmp_path):
    import sqlite3
    url, path = db
    con = sqlite3.connect(path)
    con.execute("UPDATE alembic_version SET version_num = '0001'")
    con.commit()
    con.close()
    before = snapshot(path)
    for cmd in (["status"], ["query"], ["submit", write_job(tmp_path, name="n")],
                ["cancel", "--job", "base"]):
        r = invoke(*cmd, "--db", url)
        assert r.exit_code == 3 and "older" in r.output and "lmee db upgrade" in r.output, \
            r.output
        assert len(r.output.strip().splitlines()) == 1, r.output
    assert snapshot(path) == before


def test_status_and_query_import_no_mpi_petsc_dolfinx(db):
    url, _ = db
    code = (
        "import sys, time\n"
        "t = time.time()\n"
        "from lmee_hpc.cli import main\n"
        "for args in (['status'], ['query', '--format', 'json', '--where', 'k > 1'],"
        " ['query', '--stats']):\n"
        "    sys.argv = ['lmee', *args, '--db', %r]\n"
        "    try:\n"
        "        main()\n"
        "    except SystemExit as e:\n"
        "        assert not e.code, e.code\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('petsc4py', 'dolfinx', 'mpi4py', 'ufl', 'basix', 'gmsh', 'h5py', 'matplotlib',"
        " 'alembic'))\n"
        "print('HEAVY', heavy, 'TIME', time.time() - t, file=sys.stderr)\n" % url)
    t0 = time.time()
    r = subprocess.run([sys.executable, "-c", code], env=env(), capture_output=True, text=True,
                       timeout=60)
    wall = time.time() - t0
    assert r.returncode == 0, r.stderr
    assert "HEAVY []" in r.stderr, r.stderr
    assert wall < 5.0  # interpreter start + three commands; each answers well under a second


def test_query_formats_and_curves(tmp_path):
    spec = write_job(tmp_path, name="fmt", grid={"k": [1.5, 1.7]})
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    r = lmee("run", spec, "--db", url, "--pipeline", "standin:run_scene", "--lease", "2",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "DONE" in r.stdout and "fmt" in r.stdout
    r = invoke("query", "--db", url, "--format", "csv", "--columns", "k,gauge_factor,gamma")
    lines = r.output.strip().splitlines()
    assert lines[0] == "k,gauge_factor,gamma" and len(lines) == 3 and lines[1].startswith("1.5,")
    rows = json.loads(invoke("query", "--db", url, "--format", "json").output)
    for key in ("run_id", "job_id", "family", "params", "state", "attempts", "failure_class",
                "failure_message", "omega0", "gauge_factor", "gamma", "gamma_path",
                "tortuosity", "lambda_max", "dR_at_lambda_max", "error_estimate", "dofs",
                "wall_time_s", "t_mesh"):
        assert key in rows[0], key
    assert rows[0]["params"] == {"k": 1.5, "n": 4}
    pts = json.loads(invoke("query", "--db", url, "--curves", "--format", "json",
                            "--where", "k == 1.7").output)
    assert len(pts) == 4 and {"lambda", "dR", "stress"} <= set(pts[0])
    st = json.loads(invoke("query", "--db", url, "--stats", "--format", "json",
                           "-c", "gauge_factor").output)
    assert st[0]["gauge_factor_count"] == 1 and "gauge_factor_ci95_low" in st[0]
    r = invoke("query", "--db", url, "--family", "linear", "--state", "DONE")
    assert r.exit_code == 0 and r.output.count("DONE") == 2


@pytest.mark.parametrize("expr", ["gamma < 2; DROP TABLE runs", "1=1 --", "k < 1.7) OR (1=1",
                                  "nonsense_column > 1"])
def test_where_injection_is_usage_error_and_changes_nothing(db, expr):
    url, path = db
    before = snapshot(path)
    r = invoke("query", "--db", url, "--where", expr)
    assert r.exit_code == 2, r.output
    assert snapshot(path) == before


def test_password_never_printed(tmp_path):
    url = "postgresql+psycopg://alice:TopSecret42@127.0.0.1:1/nowhere"
    for args in (["status", "--db", url], ["query", "--db", url],
                 ["submit", write_job(tmp_path, name="pw"), "--db", url],
                 ["db", "current", "--db", url], ["db", "upgrade", "--db", url]):
        r = lmee(*args)
        assert r.returncode == 3, (r.stdout, r.stderr)
        assert "TopSecret42" not in r.stdout + r.stderr and "***" in r.stderr


def test_lmee_db_environment_variable(tmp_path):
    spec = write_job(tmp_path, name="envdb")
    url = f"sqlite:///{tmp_path / 'env.db'}"
    r = lmee("submit", spec, LMEE_DB=url)
    assert r.returncode == 0 and (tmp_path / "env.db").exists()


def test_cancel_retry_via_cli(db):
    url, _ = db
    r = invoke("cancel", "--job", "base", "--db", url)
    assert r.exit_code == 0 and "2 runs cancelled" in r.output
    rows = json.loads(invoke("query", "--db", url, "--format", "json").output)
    assert {x["state"] for x in rows} == {"CANCELLED"}
    r = invoke("retry", rows[0]["run_id"][:10], "--db", url)
    assert r.exit_code == 0 and "1 runs queued again" in r.output
    r = invoke("retry", "--job", "base", "--db", url)
    assert "1 runs queued again" in r.output
    assert invoke("cancel", "--job", "missing", "--db", url).exit_code == 4
    assert invoke("cancel", "--db", url).exit_code == 2


def test_run_reports_failure_exit_1(tmp_path):
    spec = write_job(tmp_path, name="failing", steps=7)
    url = f"sqlite:///{tmp_path / 'lmee.db'}"
    r = lmee("run", spec, "--db", url, "--pipeline", "standin:run_scene")
    assert r.returncode == 1, r.stderr
    assert "FAILED" in r.stdout and "NEWTON_DIVERGED" in r.stdout


def test_dry_run_touches_nothing(tmp_path):
    spec = write_job(tmp_path, name="dry", grid={"k": [1.5, 1.6]})
    r = invoke("submit", spec, "--dry-run", "--db", f"sqlite:///{tmp_path / 'x.db'}")
    assert r.exit_code == 0 and "2 runs valid" in r.output
    assert not (tmp_path / "x.db").exists()


def test_schema_check_and_write(tmp_path):
    assert invoke("schema", "--check", "--out", REPO / "schemas" / "jobspec.schema.json"
                  ).exit_code == 0
    out = tmp_path / "s.json"
    assert invoke("schema", "--out", out).exit_code == 0
    assert json.loads(out.read_text())["title"] == "JobSpec"


def test_worker_rejects_bad_ranks_per_run(tmp_path):
    r = lmee("worker", "--db", f"sqlite:///{tmp_path / 'w.db'}", "--ranks-per-run", "0")
    assert r.returncode == 2


def test_help_lists_commands():
    r = subprocess.run([str(LMEE), "--help"], capture_output=True, text=True)
    for cmd in ("submit", "worker", "status", "query", "report", "cancel", "retry", "schema",
                "run", "db"):
        assert cmd in r.stdout
