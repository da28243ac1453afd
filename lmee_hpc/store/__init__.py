"""Persistence of the job service: SQL tables (:mod:`.models`), engine and schema checks
(:mod:`.engine`), the run queue (:mod:`.queue`), query language (:mod:`.where`, :mod:`.query`)
and one HDF5 file per run (:mod:`.arrays`). Nothing here imports MPI, PETSc or DOLFINx."""

from .engine import DEFAULT_URL, SchemaMismatch, Store, StoreError, mask_url, open_store
from .models import CANCELLED, DONE, FAILED, QUEUED, RUNNING, SCHEMA_VERSION, STATES

__all__ = ["CANCELLED", "DEFAULT_URL", "DONE", "FAILED", "QUEUED", "RUNNING", "SCHEMA_VERSION",
           "STATES", "SchemaMismatch", "Store", "StoreError", "mask_url", "open_store"]
