"""Shared fixtures. Physics tests marked ``mpi`` run again under ``mpirun -n 2`` (scripts/test.sh)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# Service-test helpers (stand-in pipeline, backends, CLI runner) live in tests/store/svc.py.
sys.path.insert(0, str(Path(__file__).resolve().parent / "store"))


def _world_size() -> int:
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover - mpi4py is part of the required stack
        return 1
    return MPI.COMM_WORLD.size


@pytest.fixture(scope="session")
def comm():
    from mpi4py import MPI
    return MPI.COMM_WORLD


def pytest_collection_modifyitems(config, items):
    if _world_size() > 1:
        skip = pytest.mark.skip(reason="serial-only test (running under mpirun)")
        for item in items:
            if "mpi" not in item.keywords:
                item.add_marker(skip)


def pytest_configure(config):
    config.addinivalue_line("markers", "mpi: physics test that must also pass on 2 MPI ranks")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request, tmp_path):
    """The same test on an SQLite file and on PostgreSQL (skipped without LMEE_TEST_PG_URL)."""
    from svc import backend_url

    return backend_url(request.param, tmp_path)


@pytest.fixture
def store(db_url, tmp_path):
    from lmee_hpc.store import open_store

    st = open_store(db_url, tmp_path / "results")
    yield st
    st.dispose()
