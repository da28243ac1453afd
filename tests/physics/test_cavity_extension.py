"""The fluid-cavity model's two stages (mechanics, then the LM mesh extension) and the refusal
of a folded liquid metal by electrostatics."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from lmee_hpc.errors import ElementInverted
from lmee_hpc.geometry import build_scene
from lmee_hpc.mesh import build_mesh
from lmee_hpc.physics.electrostatics import Electrostatics
from lmee_hpc.physics.mechanics import Mechanics
from lmee_hpc.physics.stepping import advance

from .scenes import spec

pytestmark = pytest.mark.mpi  # the staging and the check are collective: also on 2 ranks


@pytest.fixture(scope="module")
def chain():
    s = spec({"family": "linear", "k": 1.7, "n": 2}, h=0.6)
    ms = build_mesh(build_scene(s.geometry), s.mesh, MPI.COMM_WORLD)
    mech = Mechanics(ms)
    yield ms, mech
    mech.destroy()


def _unloaded(mech) -> None:
    """Back to the reference state, with no factors carried over from earlier tests."""
    mech.w_prev.x.array[:] = 0.0
    mech.P_prev[:] = 0.0
    mech._tangent_warm = False
    mech.restore()  # (forgets the extension's factors too)


def _counting(monkeypatch, name: str) -> dict:
    """Count the calls of ``Mechanics.<name>`` in ``calls["n"]``."""
    calls = {"n": 0}
    orig = getattr(Mechanics, name)

    def counted(self):
        calls["n"] += 1
        return orig(self)

    monkeypatch.setattr(Mechanics, name, counted)
    return calls


def _mechanics_difference(mech, a, b) -> tuple[float, float]:
    """Max |b − a| and max |a| over the mechanics rows of two states (the LM-only rows,
    which carry only the extension, left out), over all ranks."""
    free = np.setdiff1d(np.arange(mech.A.getLocalSize()[0]), mech.ext_rows)
    scale = mech.comm.allreduce(float(np.max(np.abs(a[free]))), op=MPI.MAX)
    diff = mech.comm.allreduce(float(np.max(np.abs(b[free] - a[free]))), op=MPI.MAX)
    return diff, scale


def test_mechanics_residual_ignores_lm_interior(chain):
    """The staging rests on this: the cavity volumes and the elastomer residual depend on the
    LM boundary only (cof F written without division, J cubic integrated exactly), so moving
    the LM-only dofs arbitrarily leaves them unchanged to round-off."""
    _, mech = chain
    mech.restore()
    mech.set_stretch(1.3)
    mech.initial_guess(1.3, 1.0, None)
    mech.P[:] = 0.7
    r1 = mech._assemble_residual()
    b1, g1 = mech.b.array.copy(), mech.g.copy()
    rng = np.random.default_rng(0)
    mech.w.x.array[mech.ext_rows] += 0.05 * rng.standard_normal(len(mech.ext_rows))
    mech.w.x.scatter_forward()
    r2 = mech._assemble_residual()
    assert r1 > 1e-2
    assert np.max(np.abs(mech.b.array - b1)) < 1e-12 * r1
    assert np.max(np.abs(mech.g - g1)) < 1e-12
    assert abs(r2 - r1) < 1e-12 * r1


def test_lifting_is_left_out_only_when_the_state_has_its_dirichlet_values(chain, monkeypatch):
    """The residual skips the lifting term A·(g − w) when w already has every Dirichlet value
    (the predictor imposes them): it is then zero, and the residual is the one with it, to
    round-off. After a restore the grip is behind its new value and the lifting is assembled."""
    _, mech = chain
    mech.restore()
    mech.set_stretch(1.3)
    assert not mech._bcs_hold()  # the accepted state has the old grip
    mech.initial_guess(1.3, 1.0, None)
    mech.P[:] = 0.7
    assert mech._bcs_hold()
    r1 = mech._assemble_residual()
    b1 = mech.b.array.copy()
    monkeypatch.setattr(mech, "_bcs_hold", lambda: False)
    r2 = mech._assemble_residual()
    assert r1 > 1e-2
    assert np.max(np.abs(mech.b.array - b1)) < 1e-12 * r1
    assert abs(r2 - r1) < 1e-12 * r1


def test_reused_extension_tangent_gives_the_same_extension(chain, monkeypatch):
    """The extension's predictor reuses the last factorised tangent (one factorisation less
    per load step); Newton converges to the same LM interior as with a fresh tangent. The
    iterations after the predictor refactorise by the plain rate rule here (each must cut the
    residual 20-fold), so that only the predictor's reuse is counted: kept by the cost rule,
    the fresh path's factors carry it to convergence too and both take one factorisation."""
    _, mech = chain
    monkeypatch.setattr(Mechanics, "keep_factors",
                        staticmethod(lambda r, r_old, target, its_left: r <= 0.05 * r_old))
    interiors, factorisations = [], []
    calls = _counting(monkeypatch, "_ext_jacobian")
    for fresh in (True, False):
        _unloaded(mech)
        history = [1.0]
        advance(mech, 1.0, 1.15, history, min_increment=1e-4, max_cutbacks=8)
        calls["n"] = 0
        if fresh:
            mech._ext_warm = False  # as before the reuse: a new tangent at the accepted state
        advance(mech, 1.15, 1.3, history, min_increment=1e-4, max_cutbacks=8)
        interiors.append(mech.w.x.array[mech.ext_rows].copy())
        factorisations.append(calls["n"])
    scale = np.max(np.abs(interiors[0]))
    assert scale > 1e-2
    # both converged to the extension's tolerance (rtol 1e-9 of the boundary coupling)
    assert np.max(np.abs(interiors[1] - interiors[0])) < 1e-7 * scale
    assert factorisations[1] < factorisations[0], factorisations


def test_next_level_starts_on_the_stability_checks_factors(chain, monkeypatch):
    """The stability check factorises the accepted state's Jacobian; the next load level's
    Newton starts on those factors and, at this step size, needs no Jacobian of its own. It
    converges to the state a cold start (fresh Jacobian at the predictor) reaches, to the
    Newton tolerance."""
    _, mech = chain
    calls = _counting(monkeypatch, "_assemble_jacobian")
    states, reactions, jacobians = [], [], []
    for warm in (False, True):
        _unloaded(mech)
        history = [1.0]
        advance(mech, 1.0, 1.15, history, min_increment=1e-4, max_cutbacks=8)
        if warm:
            assert mech.negative_modes() == 0
            assert mech._tangent_warm
        calls["n"] = 0
        advance(mech, 1.15, 1.3, history, min_increment=1e-4, max_cutbacks=8)
        jacobians.append(calls["n"])
        states.append(mech.w.x.array.copy())
        reactions.append(mech.reaction())
    diff, scale = _mechanics_difference(mech, states[0], states[1])
    assert scale > 1e-2
    # both converged to rtol 1e-9 of the first residual: states agree far below 1e-7
    assert diff < 1e-7 * scale, diff / scale
    assert abs(reactions[1] - reactions[0]) < 1e-7 * abs(reactions[0])
    assert jacobians == [1, 0], jacobians


def test_anderson_acceleration_takes_fewer_iterations_to_the_same_state(chain, monkeypatch):
    """Newton on the stability check's factors, plain and with Anderson acceleration: the
    accelerated mechanics takes fewer iterations and reaches the same state, to the Newton
    tolerance, with the same reaction (both stop on the exact residual's tolerance). The
    accelerated extension needs no more factorisations (its cheap iterations may be more: the
    cost rule keeps factors that Anderson makes worth keeping)."""
    _, mech = chain
    ext_jacobians = _counting(monkeypatch, "_ext_jacobian")
    states, reactions, its, ext_factors = [], [], [], []
    for depth in (0, Mechanics.ANDERSON_DEPTH):
        monkeypatch.setattr(Mechanics, "ANDERSON_DEPTH", depth)
        _unloaded(mech)
        history = [1.0]
        advance(mech, 1.0, 1.15, history, min_increment=1e-4, max_cutbacks=8)
        assert mech.negative_modes() == 0
        mech._anderson.depth = mech._anderson_ext.depth = depth
        ext_jacobians["n"] = 0
        out = advance(mech, 1.15, 1.3, history, min_increment=1e-4, max_cutbacks=8)
        its.append(out.newton_iterations)
        ext_factors.append(ext_jacobians["n"])
        states.append(mech.w.x.array.copy())
        reactions.append(mech.reaction())
    diff, scale = _mechanics_difference(mech, states[0], states[1])
    assert diff < 1e-7 * scale, diff / scale
    assert abs(reactions[1] - reactions[0]) < 1e-7 * abs(reactions[0])
    assert its[1] < its[0], its
    assert ext_factors[1] <= ext_factors[0], ext_factors


@pytest.mark.parametrize("warm", [True, False])
def test_a_folding_predictor_halves_the_try_on_the_same_factors(chain, monkeypatch, warm):
    """A try whose predictor folds the map (NaN residual, simulated here for the first two
    residuals of the step) went too far; its tangent is not to blame. The fraction is halved at
    once, and the halved try starts on the same factors: the last converged extension's
    (``warm``) or the tangent factorised at the converged state of the continuation (cold
    start), with no new assembly. The step still converges."""
    _, mech = chain
    _unloaded(mech)
    history = [1.0]
    advance(mech, 1.0, 1.15, history, min_increment=1e-4, max_cutbacks=8)
    events, tries = [], []
    residual, jacobian = Mechanics._ext_residual, Mechanics._ext_jacobian
    extend_to = Mechanics._extend_to

    def folded_first(self):
        r = residual(self)
        if events.count("nan") < 2:
            events.append("nan")
            return np.full_like(r, np.nan)
        events.append("r")
        return r

    def counted(self):
        events.append("J")
        return jacobian(self)

    def recorded(self, done, trial, reuse=False):
        tries.append((reuse, mech._norm((trial - done)[: len(mech._ext_full.array)])))
        return extend_to(self, done, trial, reuse)

    def cold_newton(self, newton=Mechanics.newton):
        self._ext_warm = False
        return newton(self)

    monkeypatch.setattr(Mechanics, "_ext_residual", folded_first)
    monkeypatch.setattr(Mechanics, "_ext_jacobian", counted)
    monkeypatch.setattr(Mechanics, "_extend_to", recorded)
    if not warm:
        monkeypatch.setattr(Mechanics, "newton", cold_newton)
    advance(mech, 1.15, 1.3, history, min_increment=1e-4, max_cutbacks=8)
    start = [] if warm else ["J"]
    assert events[:len(start) + 3] == start + ["nan", "nan", "r"], events
    (r0, d0), (r1, d1), (r2, d2) = tries[:3]
    assert (r0, r1, r2) == (warm, True, True)
    assert d1 == pytest.approx(d0 / 2, rel=1e-9) and d2 == pytest.approx(d0 / 4, rel=1e-9)
    assert history[-1] == pytest.approx(1.3)


def test_a_try_whose_fresh_newton_direction_cannot_lower_the_residual_fails_at_once(
        chain, monkeypatch):
    """A residual that no step length lowers (simulated: every evaluation scaled up, by 10³
    and a little more than the last one): on the predictor's factors the try stays and refactorises; on the
    fresh tangent it fails at once, after two tangents and two line searches, instead of
    running all EXT_MAX_IT iterations with rising residuals."""
    _, mech = chain
    _unloaded(mech)
    history = [1.0]
    advance(mech, 1.0, 1.15, history, min_increment=1e-4, max_cutbacks=8)
    done = mech.w.x.array.copy()
    advance(mech, 1.15, 1.3, history, min_increment=1e-4, max_cutbacks=8)
    trial = mech.w.x.array.copy()
    calls = {"r": 0, "J": 0}
    residual, jacobian = Mechanics._ext_residual, Mechanics._ext_jacobian

    def rising(self):
        calls["r"] += 1
        return residual(self) * 1e3 * (1.0 + 0.1 * calls["r"])

    def counted(self):
        calls["J"] += 1
        return jacobian(self)

    monkeypatch.setattr(Mechanics, "_ext_residual", rising)
    monkeypatch.setattr(Mechanics, "_ext_jacobian", counted)
    assert mech._extend_to(done, trial, reuse=False) is False
    searches = Mechanics.LINE_SEARCH_HALVINGS + 3  # evaluations of one failed line search
    assert calls["J"] == 2
    assert calls["r"] == 1 + 2 * searches
    mech._set_state(trial)


def test_accepted_state_has_a_converged_extension(chain):
    """After a load step the extension is at its stationary point and the LM mesh is not
    folded: the residual on the LM-only rows of the accepted state is within the extension's
    tolerance, ``EXT_RTOL`` = 1e-6 of the boundary load ‖K_iΓ Δ_Γ‖ of its last try (12.9 on
    this step), so about 10⁻⁵ against the predictor's residual of 6·10⁻²; nothing after the
    extension moved the LM interior."""
    _, mech = chain
    _unloaded(mech)
    advance(mech, 1.0, 1.2, [1.0], min_increment=1e-4, max_cutbacks=8)
    r_ext = mech._norm(mech._ext_residual())
    assert r_ext <= mech.ext_tolerance <= 20 * Mechanics.EXT_RTOL
    assert mech.min_det_f() > 0.5
    assert mech.extension_iterations > 0


def test_folded_liquid_metal_is_refused(chain):
    """A map with J < 0 in the liquid metal makes the pulled-back conductivity indefinite:
    electrostatics raises ELEMENT_INVERTED instead of returning a number (here the mirror
    map x → −x, J = −1 everywhere)."""
    ms, mech = chain
    es = Electrostatics(ms, mech)
    try:
        mech.w.x.array[:] = 0.0  # the reference state: fine
        omega = es.resistance()
        assert np.isfinite(omega) and omega > 0
        V0, to_W = mech.W.sub(0).collapse()
        from dolfinx import fem
        u = fem.Function(V0)
        u.interpolate(lambda x: np.vstack([-2.0 * x[0], 0.0 * x[1], 0.0 * x[2]]))
        mech.w.x.array[np.asarray(to_W)] = u.x.array
        mech.w.x.scatter_forward()
        with pytest.raises(ElementInverted, match="liquid metal folds"):
            es.resistance()
    finally:
        es.destroy()
