"""Helpers shared by the service tests (store, cli, report, integration)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
LMEE = REPO / ".venv" / "bin" / "lmee"
STANDIN_DIR = Path(__file__).resolve().parent
PG_URL = os.environ.get("LMEE_TEST_PG_URL")
PG_SKIP = ("PostgreSQL variant: LMEE_TEST_PG_URL is unset (scripts/test-services.sh starts a "
           "server and sets it when run as root)")


def reset_postgres(url: str) -> None:
    """Empty the test database (drop and recreate its public schema)."""
    from sqlalchemy import create_engine, text

    from lmee_hpc.store.engine import resolve_url

    eng = create_engine(resolve_url(url), isolation_level="AUTOCOMMIT")
    with eng.connect() as c:
        c.execute(text("DROP SCHEMA IF EXISTS public CASCADE"))
        c.execute(text("CREATE SCHEMA public"))
    eng.dispose()


def backend_url(kind: str, tmp_path: Path) -> str:
    if kind == "sqlite":
        return f"sqlite:///{tmp_path / 'lmee.db'}"
    if not PG_URL:
        pytest.skip(PG_SKIP)
    reset_postgres(PG_URL)
    return PG_URL


def env(**extra) -> dict[str, str]:
    """Environment for a subprocess `lmee`: the stand-in pipeline importable, no TTY tricks."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(STANDIN_DIR), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    e.pop("LMEE_DB", None)
    e.update({k: str(v) for k, v in extra.items()})
    return e


def lmee(*args, cwd=None, timeout=120, **extra_env) -> subprocess.CompletedProcess:
    """Run the real console script."""
    return subprocess.run([str(LMEE), *map(str, args)], cwd=cwd, env=env(**extra_env),
                          capture_output=True, text=True, timeout=timeout)


def spawn_worker(db: str, results: Path, *args, **extra_env) -> subprocess.Popen:
    return subprocess.Popen([str(LMEE), "worker", "--db", db, "--results", str(results),
                             "--pipeline", "standin:run_scene", *map(str, args)],
                            env=env(**extra_env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(pred, timeout=30.0, every=0.05):
    end = time.time() + timeout
    while time.time() < end:
        v = pred()
        if v:
            return v
        time.sleep(every)
    raise AssertionError("condition not met in time")


def write_job(folder: Path, name: str = "t", family: str = "linear", steps: int = 3,
              grid: dict | None = None, **extra) -> Path:
    """A small job file; ``grid`` becomes sweep.grid."""
    import yaml

    doc = {"name": name, "geometry": {"family": family, **extra.pop("geometry", {})},
           "loading": {"lambda_max": 1.2, "steps": steps}, **extra}
    if grid:
        doc["sweep"] = {"grid": grid}
    p = folder / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def python() -> str:
    return sys.executable
