"""The measured value of each check C1–C9 on the test scenes (the tests assert the tolerances;
this prints how far inside them each one lands). docs/theory/checks.md quotes its output.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/checks.py             # C1–C3, C5, C6, C9 (serial)
    mpirun -n 2 --bind-to core .venv/bin/python bench/checks.py --c8    # C8 and C9 on 2 ranks
    .venv/bin/python bench/checks.py --only c9                          # one check

C4 (random composite stiffness) takes minutes per sample: ``bench/c4_stiffness.py``. C7 (mesh
convergence) is a study: ``lmee run jobs/accuracy-<family>.yaml`` then ``lmee report accuracy``.
Scenes are those of ``tests/physics/test_checks.py`` (imported from there).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the package tests/physics


def say(comm, *a):
    if comm.rank == 0:
        print(*a, flush=True)


def c1(comm):
    from physics.scenes import spec

    from lmee_hpc.pipeline import run_scene
    r = run_scene(spec({"family": "cylinder", "r": 0.5, "length": 6.0}, lambda_max=3.0, steps=4,
                       h=0.5), comm)
    dev = max(abs(s.dR - (s.lam ** 2 - 1)) / (s.lam ** 2 - 1) for s in r.steps)
    say(comm, f"C1 cylinder r = 0.5 R, L = 6 R, h = 0.5 R, λ → 3 in 4 steps: max |ΔΩ/Ω0 − (λ² − 1)|"
              f"/(λ² − 1) = {dev:.2e} (bound 1e-4); G = {r.gauge_factor:.6f} (exact 2); "
              f"LM volume change {r.checks['max_lm_volume_change']:.1e}; {r.wall_time_s:.1f} s")


def c2(comm):
    from physics.scenes import block_scene

    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance
    t0 = time.perf_counter()
    ms = block_scene(comm)
    mech = Mechanics(ms, rtol=1e-11, atol=1e-13)
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))
    history, devs = [1.0], []
    for lam in (1.25, 1.5, 2.0):
        advance(mech, history[-1], lam, history, min_increment=1e-4, max_cutbacks=8)
        devs.append(abs(mech.reaction() / area / (lam - lam ** -2) - 1))
    mech.destroy()
    say(comm, f"C2 homogeneous block, λ = 1.25, 1.5, 2: max |P/(μ(λ − λ⁻²)) − 1| = {max(devs):.1e}"
              f" (bound 1e-6); {time.perf_counter() - t0:.1f} s")


def c3(comm):
    import ufl
    from dolfinx import fem

    from lmee_hpc.geometry.scene import Scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.physics.dofs import assemble
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance
    from lmee_hpc.spec.scene import MeshOptions
    t0 = time.perf_counter()
    half = 3.2
    scene = Scene(family="custom", centres=np.array([[half, 0.0, 0.0]]), radii=np.ones(1),
                  box_lo=np.array([0.0, -half, -half]), box_hi=np.array([2 * half, half, half]),
                  mirror=("y", "z"))
    ms = build_mesh(scene, MeshOptions(h=0.3, h_far=1.0), comm)
    mech = Mechanics(ms)
    eps = 1e-3
    advance(mech, 1.0, 1.0 + eps, [1.0], min_increment=1e-6, max_cutbacks=4)
    dx = ufl.Measure("dx", domain=ms.mesh, subdomain_data=ms.cell_tags)
    tag = ms.lm_clusters[0]
    strain = assemble(comm, fem.form(mech.u[0].dx(0) * dx(tag)))
    volume = assemble(comm, fem.form(fem.Constant(ms.mesh, 1.0) * dx(tag)))
    mech.destroy()
    ratio = strain / volume / eps
    say(comm, f"C3 dilute droplet φ = {4 / 3 * math.pi / (2 * half) ** 3:.1%}, strain 1e-3, "
              f"h = 0.3 R: droplet/applied axial strain = {ratio:.4f} (5/3 = 1.6667, "
              f"{ratio / (5 / 3) - 1:+.2%}; bound 3 %); {time.perf_counter() - t0:.1f} s")


def c5(comm):
    from physics.scenes import spec

    from lmee_hpc.pipeline import run_scene
    t0 = time.perf_counter()
    r = run_scene(spec({"family": "cylinder", "r": 0.5, "length": 3.0}, lambda_max=1.0, h=0.15),
                  comm)
    exact = 3.0 / (math.pi * 0.25)
    om, holm = [], []
    for k in (1.95, 1.99):
        res = run_scene(spec({"family": "linear", "n": 1, "k": k}, lambda_max=1.0, h=0.4), comm)
        om.append(res.omega0_dimless)
        holm.append(1.0 / (2.0 * math.sqrt(1.0 - k * k / 4.0)))
    say(comm, f"C5 cylinder r = 0.5 R, L = 3 R, h = 0.15 R: Ω0·σR = {r.omega0_dimless:.5f} against "
              f"L/(πr²) = {exact:.5f} ({r.omega0_dimless / exact - 1:+.2%}; bound 2 %); two "
              f"droplets k = 1.95 → 1.99: ΔΩ·σR = {om[1] - om[0]:.4f} against Δ(1/(2a)) = "
              f"{holm[1] - holm[0]:.4f} (ratio {(om[1] - om[0]) / (holm[1] - holm[0]):.3f}; "
              f"bound 1 ± 0.05); {time.perf_counter() - t0:.1f} s")


def c6(comm):
    from physics.scenes import spec

    from lmee_hpc.pipeline import run_scene
    t0 = time.perf_counter()
    geo = {"family": "linear", "n": 1, "k": 1.7}
    dR = {}
    for eps in (1e-3, 1e-5):
        dR[eps] = run_scene(spec(geo, lambda_max=1.3, steps=3, h=0.5, material={
            "lm_model": "soft_solid", "lm_ratio": eps}), comm).dR_at_lambda_max
    cav = run_scene(spec(geo, lambda_max=1.3, steps=3, h=0.5), comm).dR_at_lambda_max
    say(comm, f"C6 two droplets k = 1.7, h = 0.5 R, λ = 1.3: soft solid ΔΩ/Ω0 = {dR[1e-3]:.6f} "
              f"(ε = 1e-3), {dR[1e-5]:.6f} (ε = 1e-5), change {abs(dR[1e-5] / dR[1e-3] - 1):.2%} "
              f"(bound 0.5 %); fluid cavity {cav:.6f} ({dR[1e-5] / cav - 1:+.2%} from ε = 1e-5; "
              f"bound 1 %); {time.perf_counter() - t0:.1f} s")


def c8(comm):
    from physics.scenes import spec

    from lmee_hpc.pipeline import run_scene
    s = spec({"family": "linear", "n": 1, "k": 1.7}, lambda_max=1.2, steps=2, h=0.6)
    world = run_scene(s, comm)
    ref = None
    if comm.rank == 0:
        r = run_scene(s, MPI.COMM_SELF)
        ref = (r.omega0_dimless, [st.dR for st in r.steps])
    ref = comm.bcast(ref, root=0)
    d0 = abs(world.omega0_dimless / ref[0] - 1)
    d1 = max(abs(a / b - 1) for a, b in zip([st.dR for st in world.steps], ref[1]))
    say(comm, f"C8 two droplets k = 1.7, h = 0.6 R, λ → 1.2, 1 against {comm.size} ranks: "
              f"|ΔΩ0|/Ω0 = {d0:.1e}, max |Δ(ΔΩ/Ω0)|/(ΔΩ/Ω0) = {d1:.1e} (bound 1e-6)")


def c9(comm):
    from physics.scenes import zigzag_voxel_scene
    from physics.test_checks import C9_REFERENCE

    from lmee_hpc.physics.electrostatics import Electrostatics
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance
    ms = zigzag_voxel_scene(comm)
    mech = Mechanics(ms)
    es = Electrostatics(ms, mech)
    devs = [abs(es.resistance() / C9_REFERENCE["omega0"] - 1)]
    history = [1.0]
    dp = 0.0
    for lam in (1.15, 1.3):
        advance(mech, history[-1], lam, history, min_increment=1e-4, max_cutbacks=8)
        omega, force, pressure = C9_REFERENCE[lam]
        devs += [abs(es.resistance() / omega - 1), abs(mech.reaction() / force - 1)]
        dp = max(dp, abs(mech.lm_state()[0]["pressure"] - pressure))
    mech.destroy()
    import dolfinx
    say(comm, f"C9 zig-zag voxel scene (no gmsh), DOLFINx {dolfinx.__version__}, {comm.size} "
              f"rank(s): max relative deviation of Ω0, Ω, reaction from the Debian 12 pins "
              f"{max(devs):.1e} (bound 1e-6), LM pressure {dp:.1e} μ (bound 1e-8 μ)")


def main() -> int:
    import logging
    logging.basicConfig(level=logging.WARNING)  # no form-compiler chatter between the lines
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--c8", action="store_true", help="C8 and C9 only (run under mpirun)")
    ap.add_argument("--only", nargs="+", choices=["c1", "c2", "c3", "c5", "c6", "c8", "c9"],
                    help="run these checks only")
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    checks = (c8, c9) if args.c8 else (c1, c2, c3, c5, c6, c9)
    if args.only:
        checks = [globals()[name] for name in args.only]
    for check in checks:
        check(comm)
    return 0


if __name__ == "__main__":
    sys.exit(main())
