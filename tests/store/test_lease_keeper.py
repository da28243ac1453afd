"""The lease keeper: an attempt keeps its lease while its worker's interpreter is blocked.

A call into MUMPS, PETSc or DOLFINx holds Python's interpreter lock, so the worker's heartbeat
thread cannot renew the lease while it runs; another worker's claim would then requeue a healthy
attempt. The keeper is a separate process. Here the lock is held by a C ``sleep`` called through
``ctypes.PyDLL`` (which, unlike ``ctypes.CDLL``, keeps the lock during the call) for twice the
lease.
"""

from __future__ import annotations

import ctypes
import time

import pytest
from sqlalchemy import select

from lmee_hpc.spec.job import job_from_data
from lmee_hpc.store import keeper, queue
from lmee_hpc.store.models import RUNNING, Run

pytestmark = pytest.mark.serial

LEASE_S = 2.0


def _claimed(store):
    job, _ = job_from_data({"name": "keep", "geometry": {"family": "linear", "n": 2}})
    queue.submit(store, job, job.expand())
    c = queue.claim(store, "test", LEASE_S)
    assert c is not None
    return c


def _lease(store, run_id):
    with store.read() as s:
        return s.scalar(select(Run.lease_expires_at).where(Run.run_id == run_id))


def _wait_for_renewal(store, c, timeout=20.0):
    first = _lease(store, c.run_id)
    t0 = time.time()
    while _lease(store, c.run_id) == first:
        assert time.time() - t0 < timeout, "the keeper never renewed the lease"
        time.sleep(0.05)


def _block_interpreter(seconds):
    ctypes.PyDLL(None).sleep(int(seconds))


@pytest.mark.parametrize("with_keeper", [True, False])
def test_the_lease_outlives_a_blocked_interpreter_only_with_the_keeper(store, with_keeper):
    c = _claimed(store)
    proc = keeper.start(store, c.run_id, c.token, LEASE_S) if with_keeper else None
    try:
        if with_keeper:
            _wait_for_renewal(store, c)
        _block_interpreter(2 * LEASE_S)
        with store.write() as s:
            requeued = queue.requeue_expired(store, s)
        assert requeued == (0 if with_keeper else 1)
        with store.read() as s:
            assert (s.get(Run, c.run_id).state == RUNNING) is with_keeper
    finally:
        keeper.stop(proc)
    if proc is not None:
        assert proc.wait(timeout=20) == 0


def test_the_keeper_ends_when_the_attempt_is_no_longer_ours(store):
    c = _claimed(store)
    proc = keeper.start(store, c.run_id, c.token, LEASE_S)
    _wait_for_renewal(store, c)
    queue.cancel(store, runs=[c.run_id])
    assert proc.wait(timeout=20) == 0  # its next renewal touched no row
    keeper.stop(proc)


def test_a_silent_worker_is_not_renewed(store):
    # The worker's own heartbeat (heartbeat_at, set at the claim) must be at most silence_s old.
    c = _claimed(store)
    now = time.time()
    assert keeper.renew(store, c.run_id, c.token, LEASE_S, silence_s=60.0, now=now)
    assert not keeper.renew(store, c.run_id, c.token, LEASE_S, silence_s=60.0, now=now + 61)
    assert not keeper.renew(store, c.run_id, "not-the-token", LEASE_S, silence_s=60.0, now=now)
