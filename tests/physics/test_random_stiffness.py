"""Check C4 (docs/theory/checks.md): a non-percolating random liquid-metal composite is softer
than the elastomer by the factor (1 − φ)^{5/3} (Lefèvre & Lopez-Pamies 2017), at finite strain.

No electrostatics (a non-percolating sample has none): the mechanics is driven directly, as in
:func:`lmee_hpc.pipeline.solve_scene` — random scene with every droplet in the mechanics
(``mechanics_droplets: all``) → :func:`lmee_hpc.mesh.build_mesh` → fluid-cavity
:class:`~lmee_hpc.physics.mechanics.Mechanics` → :func:`~lmee_hpc.physics.stepping.advance`,
nominal stress = reaction / reference cross-section.

The prediction uses the liquid-metal fraction of the meshed box, φ_mesh = |LM mesh|/|box|: the
composition the discrete model has (the box includes a 0.5 R elastomer margin, and the faceted
droplets hold a few per cent less liquid metal than the exact union at these coarse h). The
larger study is ``bench/c4_stiffness.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"), pytest.mark.slow]


def stress_ratio(geometry: dict, lams=(1.2, 1.4), h=0.6, h_far=1.5, comm=MPI.COMM_WORLD,
                 neck_fillet=0.0):
    """(φ_mesh, [P/(μ(λ − λ⁻²)) at each λ], droplets) of a non-percolating random scene."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance
    from lmee_hpc.spec.random import RandomGeometry
    from lmee_hpc.spec.scene import MeshOptions

    g = RandomGeometry.model_validate({"mechanics_droplets": "all", "margin": 0.5, **geometry})
    scene = build_scene(g)
    assert not scene.percolates, "C4 needs a sample that does not percolate: pick another seed"
    ms = build_mesh(scene, MeshOptions(h=h, h_far=h_far, neck_fillet=neck_fillet), comm)
    phi_mesh = ms.volumes["lm_mesh"] / ms.volumes["box"]
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))
    mech = Mechanics(ms, linear_solver="direct")
    ratios, history = [], [1.0]
    try:
        for lam in lams:
            advance(mech, history[-1], lam, history, min_increment=1e-3, max_cutbacks=10)
            ratios.append(mech.reaction() / area / (lam - lam ** -2))
    finally:
        mech.destroy()
    return phi_mesh, ratios, scene.n_droplets


@pytest.mark.parametrize("phi,L", [pytest.param(0.1, 6.0, marks=pytest.mark.mpi), (0.2, 5.0)])
def test_c4_random_composite_stiffness(phi, L):
    """Nominal stress / (μ(λ − λ⁻²)) within 4 % of (1 − φ_mesh)^{5/3} at λ = 1.2 and 1.4, and
    constant in λ to 1 % (the effective response is neo-Hookean).

    Samples: seed 0, L = 6 R at φ = 0.1 (6 droplets, φ_mesh ≈ 0.067) and L = 5 R at φ = 0.2
    (8 droplets in 4 clusters, φ_mesh ≈ 0.139); h = 0.6 R, ~16 k and ~44 k dofs. The φ = 0.2
    sample costs ~2 min (12 MUMPS factorisations of a cube-shaped 3D mesh, ~8 s each), so only
    the φ = 0.1 one is repeated on 2 ranks.
    Measured (seed 0): +1.1 % (φ = 0.1) and +2.5 % / +3.1 % (φ = 0.2, λ = 1.2 / 1.4).
    Tolerance 4 %: with a handful of droplets the sample's own softening scatters by a few per
    cent around the ensemble value (finite size); the box is not periodic (free lateral faces
    with a droplet-poorer skin: at L = 5 R the liquid metal sits in the central ~half of the
    cross-section, and a parallel-layer estimate of that alone gives +1.5 %; the frictionless grips are mirror
    planes and cost nothing); and h = 0.6 R is coarse (the mesh part was measured as +0.5 %
    from h = 0.35 to 0.5 R on a 6 R cube at φ = 0.1). bench/c4_stiffness.py does larger samples.
    The five necks of the φ = 0.2 sample are kept sharp (``neck_fillet: 0``): the reference is a
    composite of liquid inclusions whatever their neck shape, and with the default rims of
    0.15 R, four times thinner than these h = 0.6 R cells, the sample folded at λ = 1.208
    (ELEMENT_INVERTED, measured on Debian 12): the rims need cells of their own size.
    """
    phi_mesh, ratios, n = stress_ratio({"Lx": L, "Ly": L, "Lz": L, "phi": phi, "seed": 0})
    expect = (1.0 - phi_mesh) ** (5.0 / 3.0)
    for ratio in ratios:
        assert abs(ratio - expect) <= 0.04 * expect, (phi, phi_mesh, ratios, expect, n)
    assert abs(ratios[-1] - ratios[0]) <= 0.01 * ratios[0]
