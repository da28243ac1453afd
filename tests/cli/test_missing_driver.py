"""A database URL whose driver is not installed: one line naming the driver and how to install
it, exit 3 (database error), the password never shown. The missing module is simulated by a
``None`` entry in ``sys.modules`` (what Python's import system treats as "not importable")."""

from __future__ import annotations

import subprocess
import sys

import pytest

from svc import env, write_job

pytestmark = pytest.mark.serial

SECRET = "TopSecret42"


def run_without(module: str, *args) -> subprocess.CompletedProcess:
    code = (f"import sys; sys.modules[{module!r}] = None\n"
            "from lmee_hpc.cli import main\n"
            f"sys.argv = ['lmee', *{[str(a) for a in args]!r}]\n"
            "main()\n")
    return subprocess.run([sys.executable, "-c", code], env=env(), capture_output=True,
                          text=True, timeout=60)


@pytest.mark.parametrize("cmd", ["status", "query", "worker", "db current", "db upgrade"])
def test_postgresql_without_psycopg(cmd):
    url = f"postgresql+psycopg://alice:{SECRET}@db.example:5432/lmee"
    r = run_without("psycopg", *cmd.split(), "--db", url)
    assert r.returncode == 3, (r.stdout, r.stderr)
    assert SECRET not in r.stdout + r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "'psycopg'" in line and "not installed" in line
    assert "pip install '.[postgres]'" in line and "scripts/setup.sh --postgres" in line
    assert "alice:***@db.example" in line


def test_short_postgresql_url_and_submit_without_psycopg(tmp_path):
    spec = write_job(tmp_path, name="nodriver")
    r = run_without("psycopg", "submit", spec, "--db", f"postgresql://bob:{SECRET}@h/db")
    assert r.returncode == 3 and SECRET not in r.stdout + r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "'psycopg'" in line and "postgresql+psycopg" in line


def test_other_missing_drivers():
    r = run_without("psycopg2", "status", "--db", f"postgresql+psycopg2://u:{SECRET}@h/db")
    assert r.returncode == 3 and SECRET not in r.stdout + r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "'psycopg2'" in line and "pip install 'psycopg2-binary'" in line
    r = run_without("pg8000", "status", "--db", f"postgresql+pg8000://u:{SECRET}@h/db")
    assert r.returncode == 3 and SECRET not in r.stdout + r.stderr
    assert "pip install 'pg8000'" in r.stderr.strip()
