"""The λ = 1 reference state under surface tension of a linear chain (k = 1.7), per γ_s/(μR):
whether it converges, the LM pressure against 2γ_s/R, the Newton iterations of the continuation
and the number of negative modes of its tangent stiffness (the table in docs/surface-tension.md).

    OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python docs/scripts/capillary_reference.py \\
        --links 2 --h 0.3 --reference preloaded 0.1 0.3 0.5 1

Meshes the chain once (``mesh.neck_fillet`` as given, default 0.15 R) and, for each tension,
builds the mechanics, settles the reference (:func:`lmee_hpc.physics.capillarity.settle`) and
counts the negative modes; a reference that cannot be reached prints its failure class.
Serial; lengths in R, pressures in μ.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tensions", type=float, nargs="+", help="γ_s/(μR) values")
    ap.add_argument("--links", type=int, default=2, help="links of the chain (droplets − 1)")
    ap.add_argument("--h", type=float, default=0.3, help="mesh size at the droplets, R")
    ap.add_argument("--fillet", type=float, default=0.15, help="mesh.neck_fillet, R")
    ap.add_argument("--reference", choices=("preloaded", "relaxed"), default="preloaded")
    args = ap.parse_args()

    from lmee_hpc.errors import LmeeError
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.physics import capillarity as cap
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.spec import SceneSpec

    spec = SceneSpec.model_validate({
        "geometry": {"family": "linear", "n": args.links, "k": 1.7, "radius": 1.0},
        "material": {"mu": 1.0}, "mesh": {"h": args.h, "neck_fillet": args.fillet}})
    scene = build_scene(spec.geometry)
    ms = build_mesh(scene, spec.mesh)
    print("rims (ρ, a) / R:", [(round(r.rho, 3), round(r.a, 3)) for r in ms.rims])
    for g in args.tensions:
        t0 = time.perf_counter()
        mech = Mechanics(ms, capillarity=cap.for_scene(scene, ms, g,
                                                       preload=args.reference == "preloaded"))
        try:
            ref = cap.settle(mech)
            print(f"γ_s/(μR) = {g:g} ({args.reference}): P/(2γ_s/R) = "
                  f"{ref['lm_pressure'][0] / (2 * g):.3f}, negative modes "
                  f"{mech.negative_modes()}, {ref['newton_iterations']} Newton iterations, "
                  f"{time.perf_counter() - t0:.1f} s")
        except LmeeError as exc:
            print(f"γ_s/(μR) = {g:g} ({args.reference}): {exc.failure_class}: {exc.message} "
                  f"({time.perf_counter() - t0:.1f} s)")
        finally:
            mech.destroy()


if __name__ == "__main__":
    main()
