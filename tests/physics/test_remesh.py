"""Electrostatics on a fresh mesh of the deformed liquid metal, and the pipeline's switch to it
where the LM mesh extension cannot follow its boundary."""

from __future__ import annotations

import pytest
from mpi4py import MPI

from lmee_hpc.errors import ElementInverted
from lmee_hpc.geometry import build_scene
from lmee_hpc.mesh import build_mesh
from lmee_hpc.physics.electrostatics import Electrostatics
from lmee_hpc.physics.mechanics import Mechanics
from lmee_hpc.physics.remesh import RemeshedElectrostatics
from lmee_hpc.physics.stepping import advance
from lmee_hpc.pipeline import run_scene

from .scenes import spec

pytestmark = pytest.mark.mpi  # the surface is gathered to rank 0 and the mesh distributed

CHAIN = {"family": "linear", "k": 1.7, "n": 2}


def test_remeshed_resistance_matches_the_pulled_back_one():
    """At λ = 1 the fresh mesh fills the same faceted surface as the reference mesh (split
    into four triangles per facet), so the two Ω differ by discretisation error only; both are
    Galerkin energies (Ω_h ≤ Ω) and the fresh mesh is finer, so it gives the larger Ω.
    Measured at h = 0.6 R: 6.9643 against 6.9482 (+0.23 %). At λ = 1.3 the relative change
    Ω(1.3)/Ω(1) of the two discretisations agrees to 1.3·10⁻³ (measured); the bound 5·10⁻³ is
    the remeshed curve's discretisation error at this h (3.3·10⁻³ in ΔΩ/Ω0 at λ = 1.4, from
    h = 0.6 → 0.3 R with p = 2) with a margin for the mesh generator's release-to-release
    differences."""
    s = spec(CHAIN, h=0.6)
    ms = build_mesh(build_scene(s.geometry), s.mesh, MPI.COMM_WORLD)
    mech = Mechanics(ms)
    es = Electrostatics(ms, mech)
    try:
        remeshed = RemeshedElectrostatics(es, timings={})
        a0, b0 = es.resistance(), remeshed.resistance()
        assert 0.0 < b0 / a0 - 1.0 < 5e-3
        history = [1.0]
        advance(mech, 1.0, 1.3, history, min_increment=1e-3, max_cutbacks=6)
        a1, b1 = es.resistance(), remeshed.resistance()
        assert a1 / a0 > 1.5  # stretched by 1.3: the chain's resistance rises by ~60 %
        assert abs((b1 / b0) / (a1 / a0) - 1.0) < 5e-3
        assert remeshed.remeshes == 2 and remeshed.cells > 0
    finally:
        es.destroy()
        mech.destroy()


def _failing_extension(monkeypatch, beyond: float) -> None:
    """Make the LM mesh extension fail at every load level above ``beyond``."""
    orig = Mechanics.extend
    monkeypatch.setattr(Mechanics, "extend",
                        lambda self: False if self.lam > beyond else orig(self))


def test_run_switches_to_remeshing_where_the_extension_fails(monkeypatch):
    """The same run with and without a failing extension beyond λ = 1.15: the mechanics is
    untouched (the LM interior does not enter it), the steps up to the switch are identical,
    and the remeshed steps agree with the pulled-back ones within the remeshed curve's
    discretisation error at h = 0.6 R (5·10⁻³, see above; measured about 1·10⁻³ at λ = 1.2
    and 2·10⁻³ at λ = 1.3)."""
    s = spec(CHAIN, lambda_max=1.3, steps=3, h=0.6)
    ref = run_scene(s)
    _failing_extension(monkeypatch, 1.15)
    run = run_scene(s)
    sw = run.checks["lm_remesh"]
    assert sw["from_lambda"] == pytest.approx(1.1)
    assert sw["remeshes"] == 2 + 2  # the steps at 1.2 and 1.3, the reference and switch states
    assert abs(sw["dR_difference"]) < 5e-3
    assert any("could not follow its boundary beyond λ = 1.1" in w for w in run.warnings)
    assert run.steps[0].dR == pytest.approx(ref.steps[0].dR, rel=1e-10)  # (parallel sums)
    for a, b in zip(ref.steps, run.steps):
        assert b.stress == pytest.approx(a.stress, rel=1e-7)  # mechanics unchanged
        assert abs(b.dR - a.dR) < 5e-3
    assert abs(run.gauge_factor - ref.gauge_factor) < 5e-3 / 0.3
    assert "lm_remesh" not in ref.checks


#: A chain with a relaxed surface tension γ_s/(μR) = 1 (R = 10 µm, μ = 100 kPa, γ_s = 1 N/m): the
#: necks fill in at λ = 1, so the settled reference differs from the as-built shape (its Ω0 is
#: lower by several per cent at this mesh).
RELAXED = {"material": {"mu": 1.0e5, "surface_tension": 1.0, "capillary_reference": "relaxed"}}


def test_a_remeshed_run_with_surface_tension_measures_from_the_settled_reference(monkeypatch):
    """The remeshed discretisation's Ω0 is that of the reference state at λ = 1, which under
    surface tension is the settled state, not the as-built shape (u = 0, as it was taken):
    with the extension failing beyond λ = 1.15, ΔΩ/Ω0 agrees with the run that never
    remeshes within the remeshed curve's discretisation error (5·10⁻³, above)."""
    s = spec({**CHAIN, "radius": 1.0e-5}, lambda_max=1.3, steps=3, h=0.6, **RELAXED)
    ref = run_scene(s)
    _failing_extension(monkeypatch, 1.15)
    run = run_scene(s)
    assert run.checks["lm_remesh"]["from_lambda"] == pytest.approx(1.1)
    for a, b in zip(ref.steps, run.steps):
        assert b.stress == pytest.approx(a.stress, rel=1e-7)
        assert abs(b.dR - a.dR) < 5e-3


def test_necks_that_relax_further_than_the_mesh_can_follow_are_remeshed_from_the_reference(
        monkeypatch):
    """Where the LM mesh cannot follow the necks while they relax under surface tension at
    λ = 1 (here: every extension after the first fails), the run no longer fails: every state,
    the reference included, is solved on fresh meshes of the deformed liquid metal, the
    mechanics is that of the run without the failure, and Ω0 and ΔΩ/Ω0 agree with it within the
    remeshed discretisation's error at h = 0.6 R (Ω0 5·10⁻³ relative, from the λ = 1 comparison
    above; ΔΩ/Ω0 5·10⁻³)."""
    s = spec({**CHAIN, "radius": 1.0e-5}, lambda_max=1.2, steps=2, h=0.6, **RELAXED)
    ref = run_scene(s)
    orig, calls = Mechanics.extend, []

    def extend(self):
        calls.append(1)
        return orig(self) if len(calls) == 1 else False

    monkeypatch.setattr(Mechanics, "extend", extend)
    run = run_scene(s)
    sw = run.checks["lm_remesh"]
    assert sw["from_lambda"] == 1.0 and sw["during"]
    assert any("while they relaxed under surface tension" in w for w in run.warnings)
    assert 0.0 < run.omega0 / ref.omega0 - 1.0 < 5e-3
    for a, b in zip(ref.steps, run.steps):
        assert b.stress == pytest.approx(a.stress, rel=1e-7)
        assert abs(b.dR - a.dR) < 5e-3


def test_a_fold_of_the_liquid_metal_map_alone_also_switches(monkeypatch):
    """A converged state whose only folded cells are the liquid metal's (the extension passed
    its own checks, but its map folds at a check point of the fold test) is not a failure of
    the material: the run detaches the LM interior and remeshes, as where the extension fails,
    and the mechanics is that of the run without the fold (here made by reporting a folded
    LM cell beyond λ = 1.15)."""
    s = spec(CHAIN, lambda_max=1.2, steps=2, h=0.6)
    ref = run_scene(s)
    min_det_f, fold_site = Mechanics.min_det_f, Mechanics.fold_site

    def folded(self):
        return not self.lm_detached and self.lam > 1.15

    monkeypatch.setattr(Mechanics, "min_det_f",
                        lambda self: -1e-3 if folded(self) else min_det_f(self))
    monkeypatch.setattr(Mechanics, "fold_site", lambda self: (
        {"det_f": -1e-3, "at": [1.0, 0.5, 0.0], "phase": "liquid metal"} if folded(self)
        else fold_site(self)))
    run = run_scene(s)
    assert run.checks["lm_remesh"]["from_lambda"] == pytest.approx(1.1)
    assert run.steps[-1].stress == pytest.approx(ref.steps[-1].stress, rel=1e-7)
    assert abs(run.steps[-1].dR - ref.steps[-1].dR) < 5e-3


def test_after_detaching_the_fold_site_is_an_elastomer_cell():
    """Once the LM interior is detached only the elastomer's cells are checked; the reported
    most folded cell must be one of them, with the smallest det F of the check (its index had
    been taken as a cell of the whole mesh, naming some other cell, often a liquid-metal one)."""
    s = spec(CHAIN, h=0.6)
    ms = build_mesh(build_scene(s.geometry), s.mesh, MPI.COMM_WORLD)
    mech = Mechanics(ms)
    try:
        history = [1.0]
        advance(mech, 1.0, 1.1, history, min_increment=1e-3, max_cutbacks=6)
        mech.detach_lm()
        site = mech.fold_site()
        assert site["phase"] == "elastomer"
        assert site["det_f"] == pytest.approx(mech.min_det_f(), rel=1e-12)
    finally:
        mech.destroy()


def test_without_remeshing_the_run_fails_classified(monkeypatch):
    """``solver.lm_remesh: false`` keeps the old behaviour: ELEMENT_INVERTED, saying that
    the mechanics converged and the LM mesh could not follow."""
    s = spec(CHAIN, lambda_max=1.2, steps=2, h=0.6, solver={"lm_remesh": False})
    _failing_extension(monkeypatch, 1.15)
    with pytest.raises(ElementInverted, match="cannot follow its boundary"):
        run_scene(s)


def test_lm_remesh_default_is_left_out_of_the_canonical_spec():
    """Run ids of every existing spec stay as they were."""
    on = spec(CHAIN).model_dump(mode="json")
    off = spec(CHAIN, solver={"lm_remesh": False}).model_dump(mode="json")
    assert "lm_remesh" not in on["solver"]
    assert off["solver"]["lm_remesh"] is False


def test_surface_fold_finds_a_sheet_of_zero_thickness():
    """Two triangles on one edge whose normals are opposite (the surface folded flat onto
    itself) are found and located in the reference state; a flat or convex surface is not."""
    import numpy as np

    from lmee_hpc.physics import remesh

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)

    def surface(third):
        p = pts.copy()
        p[3] = third
        tri = np.array([[0, 1, 2], [0, 3, 1]])  # consistently oriented across edge 0–1
        ones = np.ones(2, dtype=np.int32)
        return remesh.Surface(p, pts + 10.0, tri, ones, ones, -ones)

    assert remesh.surface_fold(surface([0, -1, 0])) is None          # flat
    assert remesh.surface_fold(surface([0, -1, -0.5])) is None       # a 27° bend
    at = remesh.surface_fold(surface([0.2, 1.0, 1e-4]))              # folded back flat
    assert at is not None and np.all(np.abs(at - 10.0) <= 1.0)       # reference coordinates


def test_a_liquid_metal_that_cannot_be_remeshed_fails_saying_where(monkeypatch):
    """Where the deformed liquid metal cannot be meshed either, the run fails ELEMENT_INVERTED
    naming the place (reference coordinates) and its nearest neck."""
    from lmee_hpc.physics import remesh

    s = spec(CHAIN, lambda_max=1.2, steps=2, h=0.6)
    _failing_extension(monkeypatch, 1.15)
    monkeypatch.setattr(remesh, "surface_fold", lambda surface: surface.ref[0])
    with pytest.raises(ElementInverted, match="folds onto itself near") as info:
        run_scene(s)
    exc = info.value
    assert "from the neck circle of droplets" in exc.message
    assert exc.context["fold_site"]["phase"] == "liquid-metal surface"
    assert "stopped after λ = 1.1" in exc.message


def test_a_gmsh_abort_while_remeshing_fails_the_run_not_the_process(monkeypatch):
    """gmsh 4.8 aborts the whole process when a surface mesher throws inside its OpenMP loop
    (seen on a squeezed random cluster). The remeshing runs gmsh in a child process, so such an
    abort (made here by the child calling abort()) fails the run ELEMENT_INVERTED with the
    signal named, and this process, a worker's, goes on."""
    import os

    from lmee_hpc.physics import remesh

    s = spec(CHAIN, lambda_max=1.2, steps=2, h=0.6)
    _failing_extension(monkeypatch, 1.15)
    monkeypatch.setattr(remesh, "mesh_surface", lambda *args: os.abort())
    with pytest.raises(ElementInverted, match="gmsh failed while meshing it .ended by SIGABRT"):
        run_scene(s)


def test_surface_crossing_finds_the_interface_beyond_a_mirror_plane():
    """An interface point that has passed through a face the liquid metal meets (a neck
    squeezed shut across a mirror plane) is found, with its depth and reference position."""
    import numpy as np

    from lmee_hpc.physics import remesh

    # a patch triangle on z = 0 and an interface triangle above it, one corner pushed below
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, 0.5], [0.6, 0.3, 0.5],
                    [0.3, 0.6, 0.5]], dtype=float)
    tri = np.array([[0, 2, 1], [3, 4, 5]])
    plane = np.array([4, -1])  # 2·axis + side: z = lo
    ones = np.ones(2, dtype=np.int32)
    lo, hi = np.array([0.0, -2.0, 0.0]), np.array([4.0, 2.0, 2.0])
    assert remesh.surface_crossing(remesh.Surface(pts, pts, tri, ones, ones, plane), lo, hi) \
        is None
    bent = pts.copy()
    bent[4, 2] = -0.04
    face, depth, at = remesh.surface_crossing(remesh.Surface(bent, pts, tri, ones, ones, plane),
                                              lo, hi)
    assert face == "z = 0" and depth == pytest.approx(0.04) and np.allclose(at, pts[4])
