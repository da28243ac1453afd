"""Fixtures of the Slurm tests: the private single-node Slurm of ``scripts/test-services.sh``.

``scripts/test.sh`` starts it and exports ``SLURM_CONF`` and ``LMEE_TEST_SLURM=1``; a plain
``pytest tests/slurm`` run as root starts it here the same way (``test-services.sh --slurm``,
idempotent). The ``slurm`` tests skip, saying why, when not root or when Slurm cannot start.
"""

from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path

import pytest

from svc import REPO

from slurmsvc import Cluster


def _exports(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        if line.startswith("export "):
            key, _, value = line[len("export "):].partition("=")
            out[key] = " ".join(shlex.split(value))
    return out


@pytest.fixture(scope="session")
def slurm_env() -> dict[str, str]:
    """SLURM_CONF & co. of the running test Slurm (skip with the reason if there is none)."""
    if os.environ.get("LMEE_TEST_SLURM_SKIP"):
        pytest.skip(f"Slurm: {os.environ['LMEE_TEST_SLURM_SKIP']}")
    if os.environ.get("LMEE_TEST_SLURM") and os.environ.get("SLURM_CONF"):
        found = {k: os.environ[k] for k in ("SLURM_CONF", "LMEE_TEST_SLURM_DIR") if k in os.environ}
    else:
        if os.geteuid() != 0:
            pytest.skip("Slurm: not root (scripts/test-services.sh starts a private slurmctld and "
                        "slurmd only as root)")
        proc = subprocess.run(["bash", str(REPO / "scripts" / "test-services.sh"), "--slurm"],
                              capture_output=True, text=True, timeout=600)
        found = _exports(proc.stdout)
        if proc.returncode != 0 or "LMEE_TEST_SLURM_SKIP" in found or "SLURM_CONF" not in found:
            why = found.get("LMEE_TEST_SLURM_SKIP") or proc.stderr.strip()[-500:]
            pytest.skip(f"Slurm could not start: {why}")
    found.setdefault("LMEE_TEST_SLURM_DIR", str(Path(found["SLURM_CONF"]).parent))
    return found


@pytest.fixture
def cluster(slurm_env, tmp_path):
    c = Cluster(slurm_env, tmp_path)
    yield c
    c.cancel_all()
