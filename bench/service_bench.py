"""Cost of the job service itself, on SQLite.

    .venv/bin/python bench/service_bench.py            # service costs only
    .venv/bin/python bench/service_bench.py --real     # plus the smallest real pipeline run

Measures:

1. per run: claim, heartbeat, store (SQL rows + HDF5 file), with a synthetic result
   (target: ≤ 0.2 s per run in all);
2. submit of a large sweep: expansion + validation, and the SQL insert (target ≥ 500 runs/s);
3. ``lmee query`` over 100,000 result rows, through the console script (target ≤ 1 s).

Output files go to bench/out/ (git-ignored).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO / "tests" / "store"))

from lmee_hpc.spec.job import RunSpec, job_from_data  # noqa: E402
from lmee_hpc.store import open_store, queue  # noqa: E402
from lmee_hpc.store.arrays import arrays_path, write_arrays  # noqa: E402
from lmee_hpc.store.records import curve_rows, result_row  # noqa: E402


class _Comm:
    rank, size = 0, 1


def _fresh(out: Path, name: str) -> str:
    for suffix in ("", "-wal", "-shm"):
        p = out / f"{name}.db{suffix}"
        if p.exists():
            p.unlink()
    return f"sqlite:///{out / name}.db"


def bench_per_run(out: Path, n: int) -> list[tuple[str, float, str]]:
    import standin

    url = _fresh(out, "per_run")
    st = open_store(url, out / "results")
    job, _ = job_from_data({"name": "per-run", "geometry": {"family": "linear", "n": 2},
                            "loading": {"lambda_max": 1.5, "steps": 10},
                            "sweep": {"grid": {"k": [1.0 + 0.9 * i / n for i in range(n)]}}})
    plans = job.expand()
    t0 = time.perf_counter()
    queue.submit(st, job, plans)
    t_submit = (time.perf_counter() - t0) / n
    t_claim = t_hb = t_store = t_h5 = 0.0
    for _ in range(n):
        a = time.perf_counter()
        c = queue.claim(st, "bench", 60)
        b = time.perf_counter()
        queue.heartbeat(st, c, (1, 10, 1.05))
        h = time.perf_counter()
        res = standin.run_scene(RunSpec.model_validate_json(c.scene), _Comm())
        s0 = time.perf_counter()
        path = write_arrays(arrays_path(st.results_root / "arrays", c.run_id), c.run_id, res)
        s1 = time.perf_counter()
        queue.complete(st, c, result_row(res, str(path)), curve_rows(res))
        s2 = time.perf_counter()
        t_claim += b - a
        t_hb += h - b
        t_h5 += s1 - s0
        t_store += s2 - s1
    st.dispose()
    total = t_submit + (t_claim + t_hb + t_h5 + t_store) / n
    return [("submit (per run, in a sweep)", t_submit * 1e3, "ms"),
            ("claim", t_claim / n * 1e3, "ms"),
            ("heartbeat", t_hb / n * 1e3, "ms"),
            ("store: HDF5 file", t_h5 / n * 1e3, "ms"),
            ("store: SQL rows (11 curve points)", t_store / n * 1e3, "ms"),
            ("service cost per run (target ≤ 200 ms)", total * 1e3, "ms")]


def bench_submit(out: Path, n_side: int) -> list[tuple[str, float, str]]:
    url = _fresh(out, "submit")
    st = open_store(url, out / "results")
    ks = [1.0 + 0.9 * i / n_side for i in range(n_side)]
    thetas = [10.0 + 70.0 * i / n_side for i in range(n_side)]
    job, _ = job_from_data({"name": "big", "geometry": {"family": "sawtooth", "n": 4},
                            "sweep": {"grid": {"k": ks, "theta": thetas}}})
    t0 = time.perf_counter()
    plans = job.expand()
    t1 = time.perf_counter()
    queue.submit(st, job, plans)
    t2 = time.perf_counter()
    again = time.perf_counter()
    rep = queue.submit(st, job, plans)
    t3 = time.perf_counter()
    st.dispose()
    n = len(plans)
    assert rep.n_new == 0
    return [(f"sweep of {n} runs: expand + validate", n / (t1 - t0), "runs/s"),
            (f"sweep of {n} runs: SQL insert (one transaction)", n / (t2 - t1), "runs/s"),
            (f"sweep of {n} runs: submit in all (target ≥ 500)", n / (t2 - t0), "runs/s"),
            ("re-submit (0 new runs)", (t3 - again) * 1e3, "ms")]


def bench_query(out: Path, n: int) -> list[tuple[str, float, str]]:
    from sqlalchemy import insert

    from lmee_hpc.store.models import Job, JobRun, Result, Run

    url = _fresh(out, "query")
    st = open_store(url, out / "results")
    now = time.time()
    with st.write() as s:
        s.add(Job(job_id="j" * 64, name="q100k", family="sawtooth", spec={}, source=None,
                  output_dir=None, swept=["k", "theta"], param_keys=["k", "theta", "n"],
                  n_runs=n, max_attempts=3, created_at=now))
        s.flush()
        chunk = 5000
        for i0 in range(0, n, chunk):
            ids = [f"{i:064x}" for i in range(i0, min(n, i0 + chunk))]
            s.execute(insert(Run), [dict(run_id=r, seq=i0 + j, job_id="j" * 64, family="sawtooth",
                                         scene="{}", result_format=1,
                                         params={"k": 1 + (i0 + j) % 90 / 100,
                                                 "theta": 10.0 + (i0 + j) % 70, "n": 4},
                                         state="DONE", attempts=1, max_attempts=3, created_at=now)
                                    for j, r in enumerate(ids)])
            s.execute(insert(JobRun), [dict(job_id="j" * 64, run_id=r, position=i0 + j,
                                            params={"k": 1 + (i0 + j) % 90 / 100,
                                                    "theta": 10.0 + (i0 + j) % 70, "n": 4})
                                       for j, r in enumerate(ids)])
            s.execute(insert(Result), [dict(run_id=r, omega0=1.0, gauge_factor=1.0 + (i0 + j) % 7 / 7,
                                            gamma=((i0 + j) % 50) / 10, gamma_path=1.0,
                                            tortuosity=1.2, lambda_max=2.0, dR_at_lambda_max=2.5,
                                            dofs=1000, wall_time_s=5.0,
                                            timings={"mesh": 1.0, "mechanics": 3.0},
                                            record={}, stored_at=now)
                                       for j, r in enumerate(ids)])
    st.dispose()
    lmee = str(REPO / ".venv" / "bin" / "lmee")
    rows = []
    for label, args in ((f"lmee query --format csv ({n} rows)", ["--format", "csv"]),
                        (f"lmee query --format json ({n} rows)", ["--format", "json"]),
                        ("lmee query --where 'gamma < 2 and k > 1.5' --format csv",
                         ["--where", "gamma < 2 and k > 1.5", "--format", "csv"]),
                        ("lmee status", None)):
        cmd = [lmee, "status", "--db", url] if args is None else [lmee, "query", "--db", url, *args]
        best = 1e9
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - t0)
        rows.append((label + " (target ≤ 1 s)" if args == ["--format", "csv"] else label,
                     best, "s"))
    return rows


def bench_real(out: Path) -> list[tuple[str, float, str]]:
    from lmee_hpc.pipeline import run_scene
    from lmee_hpc.worker import world_comm

    job, _ = job_from_data({"name": "tiny", "geometry": {"family": "linear", "k": 1.7, "n": 2},
                            "loading": {"lambda_max": 1.2, "steps": 2}, "mesh": {"h": 0.6}})
    scene = job.expand()[0].scene
    run_scene(scene, world_comm())  # JIT warm-up
    t0 = time.perf_counter()
    run_scene(scene, world_comm())
    return [("pipeline: smallest real scene (warm JIT cache)", time.perf_counter() - t0, "s")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200, help="runs for the per-run costs")
    ap.add_argument("--sweep-side", type=int, default=71, help="k × θ grid side (≈ 5000 runs)")
    ap.add_argument("--query-rows", type=int, default=100_000)
    ap.add_argument("--real", action="store_true", help="also time the real pipeline")
    args = ap.parse_args()
    out = HERE / "out"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    rows = bench_per_run(out, args.runs) + bench_submit(out, args.sweep_side) \
        + bench_query(out, args.query_rows)
    if args.real:
        rows += bench_real(out)
    w = max(len(r[0]) for r in rows)
    print(f"{'measurement'.ljust(w)}  {'value':>10}  unit")
    for name, value, unit in rows:
        print(f"{name.ljust(w)}  {value:10.3f}  {unit}")


if __name__ == "__main__":
    main()
