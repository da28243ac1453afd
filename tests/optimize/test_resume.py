"""Killing ``lmee optimize`` with SIGKILL mid-way and starting it again loses no run and
repeats none (real subprocesses, the stand-in pipeline)."""

from __future__ import annotations

import collections
import os
import signal
import subprocess
from pathlib import Path

import pytest
import yaml
from sqlalchemy import func, select

from lmee_hpc.optimize.history import load
from lmee_hpc.optimize.spec import load_optimize
from lmee_hpc.store import open_store
from lmee_hpc.store.models import Result

from svc import LMEE, env, wait_for

pytestmark = pytest.mark.serial
HERE = Path(__file__).resolve().parent
BUDGET = 10


def _spec(tmp_path) -> Path:
    p = tmp_path / "opt.yaml"
    p.write_text(yaml.safe_dump({
        "name": "kill", "geometry": {"family": "sawtooth", "k": 1.6, "n": 2},
        "loading": {"lambda_max": 1.1, "steps": 1}, "mesh": {"h": 0.6},
        "free": {"theta": {"low": 20, "high": 70}, "k": {"low": 1.4, "high": 1.9}},
        # A tolerance no candidate meets: the budget ends the optimisation.
        "objective": {"kind": "gauge_factor", "target": 0.5, "tolerance": 0.01},
        "budget": {"evaluations": BUDGET}, "optimizer": {"batch": 2}}))
    return p


def _env(mark: Path, sleep: float = 0.4, **extra) -> dict:
    e = env(LMEE_STANDIN_SLEEP=sleep, LMEE_STANDIN_MARK=mark, **extra)
    e["PYTHONPATH"] = os.pathsep.join([str(HERE), e["PYTHONPATH"]])
    return e


def _start(spec: Path, db: str, results: Path, mark: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([str(LMEE), "optimize", str(spec), "--db", db, "--results",
                             str(results), "--pipeline", "standin_opt:run_scene", "--lease", "1",
                             "--poll", "0.1", *args], env=_env(mark), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_sigkill_and_restart_lose_nothing_and_repeat_nothing(db_url, tmp_path):
    spec = _spec(tmp_path)
    sp = load_optimize(spec)
    mark = tmp_path / "mark"
    mark.mkdir()
    results = tmp_path / "results"
    st = open_store(db_url, results)

    def state():
        h = load(st, sp)
        return h, sum(c.state == "DONE" for c in h.candidates)

    a = _start(spec, db_url, results, mark)
    calls_file = mark / "calls.txt"

    def executing():  # some candidates done, and the pipeline is inside the next one
        h, done = state()
        n_calls = len(calls_file.read_text().splitlines()) if calls_file.exists() else 0
        return done >= 3 and any(c.state == "RUNNING" for c in h.candidates) \
            and n_calls == done + 1

    # Kill while a run is executing, after some candidates are done (mid-way).
    try:
        wait_for(executing, 120, 0.02)
    finally:
        a.send_signal(signal.SIGKILL)
        a.wait(timeout=10)
    before, done_before = state()
    assert 3 <= done_before < BUDGET and before.pending()

    b = _start(spec, db_url, results, mark)
    try:
        out, err = b.communicate(timeout=300)
    finally:
        b.kill()  # no-op once it has ended; never leave it running after a failed test
    assert b.returncode == 1, err[-3000:]  # budget used, target (0.5) not reached
    assert "stopped: evaluation budget used" in out

    after, _ = state()
    ids = [c.run_id for c in after.candidates]
    # Nothing lost: every candidate known before the kill is still there, in the same place.
    assert ids[:len(before.candidates)] == [c.run_id for c in before.candidates]
    # Nothing repeated: the budget's worth of distinct candidates, each with one result.
    assert len(ids) == len(set(ids)) == BUDGET
    assert {c.state for c in after.candidates} == {"DONE"}
    with st.read() as s:
        assert s.scalar(select(func.count()).select_from(Result)) == BUDGET
    # Each scene was executed once, except the attempt the kill interrupted (run again once).
    calls = collections.Counter(line.split()[0] for line in
                                calls_file.read_text().splitlines())
    assert len(calls) == BUDGET
    assert sorted(calls.values()) == [1] * (BUDGET - 1) + [2]
    st.dispose()


def test_batches_keep_separate_workers_busy(db_url, tmp_path):
    """--no-work --batch 2: the optimiser only proposes; two `lmee worker` processes (without
    --idle-exit) solve the candidates, both at once."""
    from lmee_hpc.store.models import Run

    spec = _spec(tmp_path)
    sp = load_optimize(spec)
    mark = tmp_path / "mark"
    mark.mkdir()
    results = tmp_path / "results"
    opt = _start(spec, db_url, results, mark, "--no-work", "--batch", "2")
    workers = [subprocess.Popen([str(LMEE), "worker", "--db", db_url, "--results", str(results),
                                 "--pipeline", "standin_opt:run_scene", "--poll", "0.05",
                                 "--lease", "5"], env=_env(mark, 0.5, LMEE_STANDIN_TOGETHER=20),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for _ in range(2)]
    try:
        out, err = opt.communicate(timeout=300)
    finally:
        opt.kill()
        for w in workers:
            w.terminate()
            w.wait(timeout=30)
    assert opt.returncode == 1 and "stopped: evaluation budget used" in out, err[-3000:]
    st = open_store(db_url, results)
    hist = load(st, sp)
    assert len(hist.candidates) == BUDGET and {c.state for c in hist.candidates} == {"DONE"}
    with st.read() as s:
        spans = {r.run_id: (r.claimed_at, r.finished_at, r.worker) for r in s.scalars(select(Run))}
    st.dispose()
    # While the budget lasts two candidates are pending: each run overlaps a run of the other
    # worker (the optimiser refills the queue as each run ends). A run waits up to 20 s for
    # one of the other worker to start (LMEE_STANDIN_TOGETHER), so a loaded machine does not
    # decide this; with one candidate pending at a time no run would find a partner.
    order = [spans[c.run_id] for c in hist.candidates]
    overlapped = [any(w != w2 and a < b2 and a2 < b for (a2, b2, w2) in order)
                  for (a, b, w) in order]
    assert len({w for _, _, w in order}) == 2
    assert sum(overlapped) >= BUDGET - 1, order
