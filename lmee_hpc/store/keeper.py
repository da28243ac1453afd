"""The lease keeper: a small process that keeps a running attempt's lease alive while the
worker's own heartbeat thread cannot.

A worker renews its lease from a thread (:class:`lmee_hpc.worker._Heartbeat`). That thread
needs Python's interpreter lock, and a long call into MUMPS, PETSc or DOLFINx holds it: a
factorisation of a few million unknowns, or a large mesh refinement, can keep the thread from
running for longer than the lease. Another worker's claim then takes the expired run back to the
queue, and a healthy attempt is lost (and may be solved twice). The keeper is a separate
process, so no lock of the worker's can stop it. Every lease/3 s it renews the lease of one
attempt, with the same SQL condition as a heartbeat (the run is RUNNING under this claim's
token), and one more: the worker's own thread must have renewed it within ``silence_s``
(``heartbeat_at``). A worker that is hung, not busy, therefore loses its run as a dead one
would, only ``silence_s`` later.

Lifetime: the worker writes one JSON line (database URL, run id, token, lease, silence) to the
keeper's stdin and keeps the pipe open; the keeper exits when the pipe closes (the attempt
ended, or the worker died and the OS closed it), when a renewal touches no row (the attempt is
no longer this claim's: finished, cancelled, taken over), or after ``silence_s`` without the
worker's heartbeat. The URL goes through the pipe, not the command line, so a password in it is
not shown by ``ps``. Nothing here imports MPI, PETSc or DOLFINx.
"""

from __future__ import annotations

import json
import logging
import os
import select
import subprocess
import sys
import time

from sqlalchemy import update

from .engine import Store
from .models import Run
from .queue import held_by

log = logging.getLogger(__name__)

#: The worker's own heartbeat may be this long overdue before the keeper stops renewing, s (a
#: call that holds the interpreter lock for longer is treated as a hang).
SILENCE_S = 7200.0


def renew(store: Store, run_id: str, token: str, lease_s: float, silence_s: float,
          now: float | None = None) -> bool:
    """Extend the lease of the attempt (``run_id``, ``token``) to now + ``lease_s``; False (and
    nothing changed) unless it is RUNNING under that token and its worker's heartbeat is at
    most ``silence_s`` old."""
    now = time.time() if now is None else now
    with store.write() as s:
        return s.execute(update(Run).where(
            *held_by(run_id, token), Run.heartbeat_at >= now - silence_s)
            .values(lease_expires_at=now + lease_s)).rowcount == 1


def start(store: Store, run_id: str, token: str, lease_s: float,
          silence_s: float = SILENCE_S) -> subprocess.Popen | None:
    """Start the keeper of one attempt; None where a second process cannot share the database
    (an in-memory SQLite database) or the process cannot be started (the worker's heartbeat
    thread then renews alone, as before)."""
    from sqlalchemy.engine import make_url

    u = make_url(store.url)
    if u.get_backend_name() == "sqlite" and u.database in (None, "", ":memory:"):
        return None
    try:
        proc = subprocess.Popen([sys.executable, "-m", "lmee_hpc.store.keeper"],
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                stderr=None, close_fds=True, env=_env())
        proc.stdin.write((json.dumps({"url": store.url, "run_id": run_id, "token": token,
                                      "lease_s": lease_s, "silence_s": silence_s}) + "\n")
                         .encode())
        proc.stdin.flush()
    except OSError as exc:
        log.warning("lease keeper of %s not started (%s): the heartbeat thread renews alone",
                    run_id[:12], exc)
        return None
    return proc


#: Keepers told to end and not yet seen to exit (reaped by later calls of :func:`stop`).
_ending: list[subprocess.Popen] = []


def stop(proc: subprocess.Popen | None) -> None:
    """Tell a keeper to end by closing its pipe, without waiting for it: a keeper still starting
    up needs most of a second to get there, which a short run should not pay. It exits on the
    closed pipe, or at its next renewal, which touches no row once the attempt has ended.
    Keepers that have exited by now are reaped."""
    if proc is not None:
        try:
            proc.stdin.close()
        except OSError:
            pass
        _ending.append(proc)
    _ending[:] = [p for p in _ending if p.poll() is None]


def _env() -> dict[str, str]:
    # An MPI launcher's variables would make a library that reads them think this process is a
    # rank; the keeper is not one.
    return {k: v for k, v in os.environ.items()
            if not k.startswith(("OMPI_", "PMIX_", "PMI_", "MPICH_", "HYDRA_"))}


def main() -> int:
    line = sys.stdin.buffer.readline()
    if not line:
        return 0
    cfg = json.loads(line)
    from .engine import default_results_root, make_engine

    store = Store(make_engine(cfg["url"]), cfg["url"], default_results_root(cfg["url"]))
    interval = max(0.05, float(cfg["lease_s"]) / 3.0)
    fd = sys.stdin.buffer.fileno()
    try:
        while True:
            try:
                if not renew(store, cfg["run_id"], cfg["token"], float(cfg["lease_s"]),
                             float(cfg["silence_s"])):
                    return 0
            except Exception as exc:  # a database hiccup: try again at the next beat
                print(f"lmee lease keeper: renewal of {cfg['run_id'][:12]} failed: {exc}",
                      file=sys.stderr)
            ready, _, _ = select.select([fd], [], [], interval)
            if ready and not os.read(fd, 4096):
                return 0  # the worker closed the pipe, or died
    finally:
        store.dispose()


if __name__ == "__main__":
    sys.exit(main())
