"""Extrapolation of a mesh-convergence sequence: Richardson (three levels, or two with an
assumed order) and a least-squares fit over four or more levels with an uncertainty.

NumPy only: this runs inside the pipeline (two-level estimates), in the store (study back-fill)
and in the report, and imports nothing of MPI, PETSc or DOLFINx.

The maths
---------
A quantity f computed on a mesh of size h behaves, in the asymptotic range, as

    f(h) = f∞ + C h^p + o(h^p).

**Richardson** (:func:`richardson`). Take the three finest levels h1 < h2 < h3 (level 1 finest)
with values f1, f2, f3. With a constant ratio r = h2/h1 = h3/h2 the observed order is

    p = ln((f3 − f2)/(f2 − f1)) / ln r

(the differences of the coarser pair over those of the finer pair), the extrapolated value is

    f∞ = f1 + (f1 − f2)/(r^p − 1),

and the error estimate of level i is |f_i − f∞|. When the ratio is not constant (r21 = h2/h1,
r32 = h3/h2 differ), p solves the fixed-point equation of Celik et al. (2008, "Procedure for
estimation and reporting of uncertainty due to discretization in CFD applications"):

    p = |ln|e32/e21| + ln((r21^p − s)/(r32^p − s))| / ln r21,   s = sign(e32/e21),

with e21 = f2 − f1, e32 = f3 − f2; it is solved by iteration and f∞ = f1 + (f1 − f2)/(r21^p − 1).

With exactly two levels no order can be observed; :func:`richardson` then needs
``formal_order`` (the order the discretisation should reach) and returns the two-level estimate
f∞ = f1 + (f1 − f2)/(r^p − 1) with that p, marked ``method="two_level"``. It trusts the order
blindly: use it only as a rough size of the error.

**Least squares** (:func:`least_squares`, after Eça & Hoekstra 2014, "A procedure for the
estimation of the numerical uncertainty of CFD calculations based on grid refinement studies",
J. Comput. Phys. 262). With n ≥ 4 levels the three unknowns f∞, C, p are fitted to all levels
by least squares: for each p of a fine grid over the plausible range, f∞ and C are the linear
least-squares solution, and p is the one of smallest residual (refined by a golden-section
search). The fit does not need monotone data: level-to-level scatter (unstructured meshes that
are not nested) goes into the residual, and from it into the **uncertainty** of f∞: the standard
error from the linearised covariance s²(JᵀJ)⁻¹ of the three parameters, s² = (residual sum of
squares)/(n − 3), J the Jacobian [1, h^p, C h^p ln h]. The error of level i is |f_i − f∞|
± that standard error. When the best p sits on the edge of the range (the data show no order),
the fit is repeated with p fixed to ``formal_order`` if one is given (two unknowns, s² over
n − 2), and marked so; otherwise it is refused.

When the estimate is not trustworthy
------------------------------------
* The differences f1 − f2 and f2 − f3 change sign (oscillating, non-monotone convergence): the
  meshes are not in the asymptotic range and no order can be defined. Richardson refuses.
* The observed order is outside a plausible range (default 0.5 ≤ p ≤ 6): the levels are
  pre-asymptotic, or the differences are at round-off / solver-tolerance level, so the ratio of
  differences is noise. The estimator refuses.
* The differences are zero (to relative 1e-14): nothing to extrapolate; refused with that reason.
* Fewer than three levels and no formal order: refused.
* Even when accepted, the estimate assumes one dominant error term. Unstructured meshes refined
  by changing the target size h are not nested, so the "ratio" is only nominal and the estimate
  carries the mesh generator's noise. Nested levels (``mesh.refine``: one coarse mesh split
  uniformly, its new boundary nodes on the exact surfaces) have the exact ratio 2 and no
  generator noise: there the estimate is trustworthy once the order is observed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

#: Observed orders outside this range are taken as "not in the asymptotic range".
P_MIN, P_MAX = 0.5, 6.0


@dataclass
class Richardson:
    """Outcome of :func:`richardson`.

    Attributes:
        ok: True when an extrapolation was made.
        reason: why not (``ok`` False), else "".
        code: the reason as a short tag (``non-monotone``, ``order-out-of-range``,
            ``no-difference``, ``too-few-levels``, ``bad-mesh-sizes``, ``non-finite``, or the
            caller's own), else "".
        method: "richardson" (three or more levels), "two_level" (assumed order),
            "least_squares" (fit over four or more levels), or None.
        order: observed (or assumed) order p.
        limit: extrapolated value f∞.
        errors: |f_i − f∞| per level, in the order the levels were given.
        h: the mesh sizes, in the order given.
        values: the values, in the order given.
        uncertainty: standard error of f∞ (and so of every level's error) from the residual
            of a least-squares fit; None for Richardson and two-level estimates (an exact fit
            of as many values as unknowns has no residual).
    """

    ok: bool
    reason: str = ""
    code: str = ""
    method: str | None = None
    order: float | None = None
    limit: float | None = None
    errors: list[float | None] = field(default_factory=list)
    h: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    uncertainty: float | None = None


def _refuse(reason: str, h, f, code: str = "refused") -> Richardson:
    return Richardson(ok=False, reason=reason, code=code, errors=[None] * len(f), h=list(h),
                      values=list(f))


def _levels(h, values) -> tuple[np.ndarray, np.ndarray, Richardson | None]:
    """Mesh sizes and values as arrays, and the refusal of a sequence no estimator can use
    (non-finite numbers, a mesh size ≤ 0, two levels of the same size), else None."""
    h_arr = np.asarray(h, dtype=float)
    f_arr = np.asarray(values, dtype=float)
    if h_arr.shape != f_arr.shape or h_arr.ndim != 1:
        raise ValueError("h and values must be 1-D sequences of the same length")
    if len(h_arr) and not (np.all(np.isfinite(h_arr)) and np.all(np.isfinite(f_arr))):
        return h_arr, f_arr, _refuse("non-finite mesh size or value", h, values, "non-finite")
    if np.any(h_arr <= 0):
        return h_arr, f_arr, _refuse("mesh sizes must be positive", h, values, "bad-mesh-sizes")
    if len(set(h_arr.tolist())) != len(h_arr):
        return h_arr, f_arr, _refuse("two levels have the same mesh size", h, values,
                                     "bad-mesh-sizes")
    return h_arr, f_arr, None


def _solve_order(e21: float, e32: float, r21: float, r32: float) -> float:
    """Observed order for a non-constant ratio (fixed-point iteration of Celik et al. 2008)."""
    q = e32 / e21
    s = 1.0 if q > 0 else -1.0
    p = abs(math.log(abs(q))) / math.log(r21)
    for _ in range(200):
        num, den = r21 ** p - s, r32 ** p - s
        if num <= 0 or den <= 0:
            break
        p_new = abs(math.log(abs(q)) + math.log(num / den)) / math.log(r21)
        if abs(p_new - p) < 1e-14 * max(1.0, p):
            return p_new
        p = p_new
    return p


def richardson(h: Sequence[float], values: Sequence[float], formal_order: float | None = None,
               p_range: tuple[float, float] = (P_MIN, P_MAX), rtol_same: float = 1e-14
               ) -> Richardson:
    """Observed order, extrapolated value and per-level error of a mesh-convergence sequence.

    Args:
        h: mesh sizes of the levels (any order; the three finest are used for p and f∞).
        values: the quantity on each level, same order as ``h``.
        formal_order: order assumed for a two-level estimate (only used with two levels).
        p_range: plausible observed orders; outside it the estimator refuses.
        rtol_same: differences below this (relative to |f1|) count as zero.

    Returns:
        A :class:`Richardson`; when ``ok`` is False, ``reason`` says why and there are no numbers.
    """
    h_arr, f_arr, refused = _levels(h, values)
    if refused is not None:
        return refused
    n = len(h_arr)
    order = np.argsort(h_arr)  # finest first
    hs, fs = h_arr[order], f_arr[order]
    if n < 2 or (n == 2 and formal_order is None):
        return _refuse(f"{n} level(s): need 3 for an observed order (or 2 with an assumed "
                       f"formal order)", h, values, "too-few-levels")
    scale = max(abs(fs[0]), np.finfo(float).tiny)
    f1, f2 = float(fs[0]), float(fs[1])
    r21 = float(hs[1] / hs[0])
    if n == 2:
        p = float(formal_order)
        method = "two_level"
        if abs(f1 - f2) <= rtol_same * scale:
            return _refuse("the two levels give the same value: nothing to extrapolate",
                           h, values, "no-difference")
    else:
        f3 = float(fs[2])
        r32 = float(hs[2] / hs[1])
        e21, e32 = f2 - f1, f3 - f2
        if abs(e21) <= rtol_same * scale or abs(e32) <= rtol_same * scale:
            return _refuse("differences between levels at round-off level: nothing to "
                           "extrapolate", h, values, "no-difference")
        if (e21 > 0) != (e32 > 0):
            return _refuse("non-monotone: the differences between levels change sign (no "
                           "asymptotic range)", h, values, "non-monotone")
        if math.isclose(r21, r32, rel_tol=1e-9):
            p = math.log(e32 / e21) / math.log(r21)
        else:
            p = _solve_order(e21, e32, r21, r32)
        method = "richardson"
        lo, hi = p_range
        if not (lo <= p <= hi) or not math.isfinite(p):
            return _refuse(f"observed order p = {p:.3g} outside the plausible range "
                           f"[{lo:g}, {hi:g}] (not in the asymptotic range)", h, values,
                           "order-out-of-range")
    limit = f1 + (f1 - f2) / (r21 ** p - 1.0)
    errors = [float(abs(v - limit)) for v in f_arr]
    return Richardson(ok=True, method=method, order=float(p), limit=float(limit), errors=errors,
                      h=[float(x) for x in h_arr], values=[float(x) for x in f_arr])


def _fit_fixed(hs: np.ndarray, fs: np.ndarray, p: float) -> tuple[float, float, float]:
    """Linear least squares of f = f∞ + C h^p for a fixed p → (f∞, C, residual sum of squares)."""
    A = np.column_stack([np.ones_like(hs), hs ** p])
    coef, *_ = np.linalg.lstsq(A, fs, rcond=None)
    res = fs - A @ coef
    return float(coef[0]), float(coef[1]), float(res @ res)


def _best_order(hs: np.ndarray, fs: np.ndarray, lo: float, hi: float) -> float:
    """The p in [lo, hi] of smallest residual: a grid, then a golden-section search."""
    grid = np.linspace(lo, hi, 111)
    rss = np.array([_fit_fixed(hs, fs, p)[2] for p in grid])
    k = int(np.argmin(rss))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    for _ in range(60):
        if _fit_fixed(hs, fs, c)[2] < _fit_fixed(hs, fs, d)[2]:
            b = d
        else:
            a = c
        c, d = b - g * (b - a), a + g * (b - a)
    return float(0.5 * (a + b))


def least_squares(h: Sequence[float], values: Sequence[float], formal_order: float | None = None,
                  p_range: tuple[float, float] = (P_MIN, P_MAX), rtol_same: float = 1e-14
                  ) -> Richardson:
    """Least-squares fit f = f∞ + C h^p over four or more levels, with the uncertainty of f∞.

    Args:
        h: mesh sizes of the levels (any order, all different).
        values: the quantity on each level, same order as ``h``.
        formal_order: the order to fix when the data show none (best p on the edge of
            ``p_range``); None refuses instead.
        p_range: plausible orders.
        rtol_same: spreads below this (relative to the largest |f|) count as zero.

    Returns:
        A :class:`Richardson` with ``method`` "least_squares" (or "least_squares(p fixed)"),
        ``uncertainty`` the standard error of f∞; refused (``ok`` False) with fewer than four
        levels, non-finite input, no spread, or no order without a ``formal_order``.
    """
    h_arr, f_arr, refused = _levels(h, values)
    if refused is not None:
        return refused
    n = len(h_arr)
    if n < 4:
        return _refuse(f"{n} level(s): a least-squares fit of f∞, C and p needs 4",
                       h, values, "too-few-levels")
    scale = max(float(np.max(np.abs(f_arr))), np.finfo(float).tiny)
    if float(np.ptp(f_arr)) <= rtol_same * scale:
        return _refuse("the levels give the same value: nothing to extrapolate", h, values,
                       "no-difference")
    # Fit in h/h_min so that h^p stays O(1) over the whole range of p.
    h0 = float(np.min(h_arr))
    hs = h_arr / h0
    lo, hi = p_range
    p = _best_order(hs, f_arr, lo, hi)
    edge = min(p - lo, hi - p) < 1e-3 * (hi - lo)
    method = "least_squares"
    if edge:
        if formal_order is None:
            return _refuse(f"no order in the data: the best least-squares order sits on the "
                           f"edge of [{lo:g}, {hi:g}] (p = {p:.3g})", h, values,
                           "order-out-of-range")
        p, method = float(formal_order), "least_squares(p fixed)"
    limit, C, rss = _fit_fixed(hs, f_arr, p)
    if edge:  # two unknowns
        J = np.column_stack([np.ones_like(hs), hs ** p])
        dof = n - 2
    else:
        J = np.column_stack([np.ones_like(hs), hs ** p, C * hs ** p * np.log(hs)])
        dof = n - 3
    s2 = rss / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        stderr = float(math.sqrt(max(cov[0, 0], 0.0)))
    except np.linalg.LinAlgError:
        stderr = math.inf
    if not math.isfinite(stderr):
        return _refuse("the least-squares fit is singular (levels too close together)",
                       h, values, "singular-fit")
    errors = [float(abs(v - limit)) for v in f_arr]
    return Richardson(ok=True, method=method, order=float(p), limit=float(limit),
                      errors=errors, h=[float(x) for x in h_arr],
                      values=[float(x) for x in f_arr], uncertainty=stderr)


def extrapolate(h: Sequence[float], values: Sequence[float], formal_order: float | None = None
                ) -> Richardson:
    """The estimator the number of levels allows: :func:`least_squares` for four or more,
    :func:`richardson` for three, two-level Richardson with ``formal_order`` for two."""
    if len(h) >= 4:
        return least_squares(h, values, formal_order=formal_order)
    return richardson(h, values, formal_order=formal_order if len(h) == 2 else None)
