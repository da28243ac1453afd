from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "store"))

from svc import backend_url  # noqa: E402


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request, tmp_path):
    """The same test on an SQLite file and on PostgreSQL (skipped without LMEE_TEST_PG_URL)."""
    return backend_url(request.param, tmp_path)


@pytest.fixture
def store(db_url, tmp_path):
    from lmee_hpc.store import open_store

    st = open_store(db_url, tmp_path / "results")
    yield st
    st.dispose()
