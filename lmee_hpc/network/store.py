"""Link laws in the database (table ``link_laws``, :class:`lmee_hpc.store.models.LinkLawRecord`).

A law is stored once under its content hash; a spec names it in ``solver.link_law``. The table
comes with revision 0003 of the database (``lmee db upgrade``).
"""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import select

from .. import __version__
from .law import LinkLaw, law_from_dict

__all__ = ["list_laws", "load_law", "save_law"]


def save_law(store, law: LinkLaw, job_id) -> str:
    """Store ``law`` (idempotent: the same content is one row) with its calibration job id(s)
    (``job_id``: one id or a list; the first is the indexed column). Returns the law's id."""
    if isinstance(job_id, (list, tuple)):
        job_id = job_id[0] if job_id else None
    from ..store.models import LinkLawRecord
    d = law.to_dict()
    cal = d.get("errors", {}).get("calibration", {})
    held = d.get("errors", {}).get("held_back", {})
    with store.write() as s:
        if s.get(LinkLawRecord, law.law_id) is None:
            s.add(LinkLawRecord(
                law_id=law.law_id, kind=d["kind"], job_id=job_id, code_version=__version__,
                n_points=int(cal.get("n", 0)), n_held_back=int(held.get("n", 0)),
                fit_rms=cal.get("rms_all"), fit_max=cal.get("max_all"),
                held_back_rms=held.get("rms_all"), held_back_max=held.get("max_all"),
                law=d, created_at=time.time()))
    return law.law_id


def load_law(law_id: str, url: str | None = None, store=None) -> LinkLaw | None:
    """The stored law ``law_id`` (None if absent), from ``store`` or the database at ``url``
    (default ``$LMEE_DB``)."""
    from ..store.engine import open_store
    from ..store.models import LinkLawRecord
    own = store is None
    store = store or open_store(url, create=False)
    try:
        with store.read() as s:
            row = s.get(LinkLawRecord, law_id)
            return None if row is None else law_from_dict(row.law)
    finally:
        if own:
            store.dispose()


def list_laws(store) -> list[dict[str, Any]]:
    """One dict per stored law (newest first), without the law's arrays."""
    from ..store.models import LinkLawRecord
    with store.read() as s:
        rows = s.scalars(select(LinkLawRecord).order_by(LinkLawRecord.created_at.desc())).all()
        return [{"law_id": r.law_id, "kind": r.kind, "job_id": r.job_id,
                 "code_version": r.code_version, "n_points": r.n_points,
                 "n_held_back": r.n_held_back, "fit_rms": r.fit_rms, "fit_max": r.fit_max,
                 "held_back_rms": r.held_back_rms, "held_back_max": r.held_back_max,
                 "fixed": r.law.get("fixed", {}), "axes": {k: v for k, v in
                                                           r.law.get("axes", {}).items()},
                 "created_at": r.created_at} for r in rows]
