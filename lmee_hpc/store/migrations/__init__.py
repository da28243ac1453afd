"""Alembic migrations of the lmee database (run by ``lmee db upgrade``; see
:mod:`lmee_hpc.store.migrate`). Revisions live in ``versions/`` as ``NNNN_slug.py``, one linear
chain; ``0001`` is schema version 2, the last layout before migrations."""
