"""Droplet centres of the deterministic families, in units of R (definitions and
pictures: docs/theory/geometry.md).

Each family gives a :class:`Layout`: the raw centres (before the scene builder shifts and centres
them), the *intended links* (the pairs the family means to join, each tagged with the spec
parameter that sets its length), the family's own γ, and the parameter blamed when two droplets
that are *not* meant to touch come out degenerate.

Conventions (ℓ = k·R, angles in degrees from +x, counter-clockwise in the x–y plane):

* **linear**: cᵢ = (iℓ, 0, 0), i = 0…n. γ = ∞.
* **sawtooth**: cᵢ = (iℓcosθ, (i mod 2)ℓ sinθ, 0), i = 0…n. γ = cot θ.
* **horseshoe**: a chain of links; half-period h is the link sequence
  A = (ℓ₂, θ₂), B = (ℓ₁, 180° − θ₁), C = (ℓ₂, 0°), D = (ℓ₂, −θ₂) in the order ``link_order``
  (default ABCD), with all angles negated on odd h (mirror in y) unless ``halves`` is
  "repeated"; 2·periods half-periods, 8·periods + 1 droplets.
  γ = (−ℓ₁cosθ₁ + 2ℓ₂cosθ₂ + ℓ₂)/(ℓ₁sinθ₁ + ℓ₂sinθ₂): net x advance of a half-period over its
  largest excursion in y.
* **rectangular**: square wave, per period m links along +y, p along +x, m along −y, p along +x;
  the first leg therefore lies in the face x = 0 and the path ends at x = L after the last
  +x leg. γ = p/m.
* **diamond / tetrahedral / pentahedral**: junctions (2jℓcosθ, 0, 0), j = 0…n; between junctions
  j and j + 1, branch droplets at x = (2j + 1)ℓcosθ, at distance ℓ sinθ from the x axis, at
  azimuths (measured from +y towards +z) 0°/180° (diamond: ±y), 0°/120°/240° (tetrahedral: one
  along +y, the other two mirror images in z), 0°/90°/180°/270° (pentahedral: ±y, ±z). Each branch
  is linked to both neighbouring junctions (at distance ℓ). γ = cot θ.
* **custom**: the given centres and radii; no intended links (every pair is computed), γ = nan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import GeometryInvalid

__all__ = ["Layout", "family_layout", "horseshoe_gamma"]


@dataclass(frozen=True)
class Layout:
    """Raw droplet layout of a family, in R.

    Attributes:
        centres: (n, 3) centres as the family formula gives them.
        radii: (n,) radii.
        links: (m, 2) intended links (i < j).
        link_params: the spec parameter setting each intended link's length ("k", "k1", ...).
        family_gamma: the family's own γ.
        shape_param: the parameter blamed for degenerate or near-tangent accidental pairs.
        length: box length override (custom ``length``), else None (x range of the centres).
        ends: the first and last path droplets (centred on x = 0 and x = L), None for custom.
    """

    centres: np.ndarray
    radii: np.ndarray
    links: np.ndarray
    link_params: tuple[str, ...]
    family_gamma: float
    shape_param: str
    length: float | None = None
    ends: tuple[int, int] | None = None


def horseshoe_gamma(k1: float, k2: float, theta1: float, theta2: float) -> float:
    """Family γ of the horseshoe, (−ℓ₁cosθ₁ + 2ℓ₂cosθ₂ + ℓ₂)/(ℓ₁sinθ₁ + ℓ₂sinθ₂) (angles in °)."""
    t1, t2 = math.radians(theta1), math.radians(theta2)
    den = k1 * math.sin(t1) + k2 * math.sin(t2)
    num = -k1 * math.cos(t1) + 2.0 * k2 * math.cos(t2) + k2
    return num / den if den > 1e-12 else math.inf


def _cot(theta_deg: float) -> float:
    return 1.0 / math.tan(math.radians(theta_deg))


def _chain(steps: list[tuple[float, float, str]]) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Centres of a planar chain from (length, angle°, parameter) steps, starting at the origin."""
    pts = [np.zeros(3)]
    for ell, ang, _ in steps:
        a = math.radians(ang)
        pts.append(pts[-1] + ell * np.array([math.cos(a), math.sin(a), 0.0]))
    n = len(steps)
    links = np.column_stack([np.arange(n), np.arange(1, n + 1)]).astype(np.int64)
    return np.array(pts), links.reshape(-1, 2), tuple(p for _, _, p in steps)


def _linear(g) -> Layout:
    c, links, params = _chain([(g.k, 0.0, "k")] * g.n)
    return Layout(c, np.ones(len(c)), links, params, math.inf, "k", ends=(0, g.n))


def _sawtooth(g) -> Layout:
    i = np.arange(g.n + 1)
    t = math.radians(g.theta)
    c = np.column_stack([i * g.k * math.cos(t), (i % 2) * g.k * math.sin(t), np.zeros(len(i))])
    links = np.column_stack([i[:-1], i[1:]]).astype(np.int64)
    return Layout(c, np.ones(len(c)), links, ("k",) * g.n, _cot(g.theta), "theta",
                  ends=(0, g.n))


def _horseshoe(g) -> Layout:
    link = {"A": (g.k2, g.theta2, "k2"), "B": (g.k1, 180.0 - g.theta1, "k1"),
            "C": (g.k2, 0.0, "k2"), "D": (g.k2, -g.theta2, "k2")}
    half = [link[name] for name in g.link_order]
    steps = []
    for h in range(2 * g.periods):
        sign = -1.0 if h % 2 == 1 and g.halves == "mirrored" else 1.0
        steps += [(ell, sign * ang if ang != 0.0 else 0.0, p) for ell, ang, p in half]
    c, links, params = _chain(steps)
    return Layout(c, np.ones(len(c)), links, params,
                  horseshoe_gamma(g.k1, g.k2, g.theta1, g.theta2), "theta1",
                  ends=(0, len(c) - 1))


def _rectangular(g) -> Layout:
    period = ([(g.k, 90.0, "k")] * g.m + [(g.k, 0.0, "k")] * g.p + [(g.k, -90.0, "k")] * g.m
              + [(g.k, 0.0, "k")] * g.p)
    c, links, params = _chain(period * g.periods)
    return Layout(c, np.ones(len(c)), links, params, g.p / g.m, "m", ends=(0, len(c) - 1))


#: Azimuths (degrees from +y towards +z) of the branch droplets of the branched families.
BRANCH_AZIMUTHS = {"diamond": (0.0, 180.0), "tetrahedral": (0.0, 120.0, 240.0),
                   "pentahedral": (0.0, 90.0, 180.0, 270.0)}


def _branched(g) -> Layout:
    t = math.radians(g.theta)
    dx, rho = g.k * math.cos(t), g.k * math.sin(t)
    az = np.radians(BRANCH_AZIMUTHS[g.family])
    nb = len(az)
    junctions = np.column_stack([2.0 * dx * np.arange(g.n + 1), np.zeros((g.n + 1, 2))])
    centres = [junctions]
    links = []
    for j in range(g.n):
        base = g.n + 1 + j * nb
        br = np.column_stack([np.full(nb, (2 * j + 1) * dx), rho * np.cos(az), rho * np.sin(az)])
        # cos/sin of exact multiples of 90° leave 1e-16 residues; zero them so mirror tests are
        # exact and z = 0 stays planar for the diamond.
        br[np.abs(br) < 1e-14] = 0.0
        centres.append(br)
        for b in range(nb):
            links += [(j, base + b), (j + 1, base + b)]
    c = np.vstack(centres)
    links = np.sort(np.asarray(links, dtype=np.int64), axis=1)
    return Layout(c, np.ones(len(c)), links, ("k",) * len(links), _cot(g.theta), "theta",
                  ends=(0, g.n))


def _custom(g) -> Layout:
    c = np.asarray(g.centres, dtype=float).reshape(-1, 3)
    r = np.ones(len(c)) if g.radii is None else np.asarray(g.radii, dtype=float)
    return Layout(c, r, np.zeros((0, 2), dtype=np.int64), (), math.nan, "centres",
                  length=g.length)


_BUILDERS = {"linear": _linear, "sawtooth": _sawtooth, "horseshoe": _horseshoe,
             "rectangular": _rectangular, "diamond": _branched, "tetrahedral": _branched,
             "pentahedral": _branched, "custom": _custom}

#: Link-spacing parameters per family (checked against the degeneracy and touching limits).
SPACING_PARAMS = {"linear": ("k",), "sawtooth": ("k",), "horseshoe": ("k1", "k2"),
                  "rectangular": ("k",), "diamond": ("k",), "tetrahedral": ("k",),
                  "pentahedral": ("k",)}

#: Smallest link spacing k accepted: below it two linked centres are closer than a quarter
#: radius and the union is a degenerate, nearly doubled sphere
#: (see :mod:`~lmee_hpc.geometry.build`).
K_DEGENERATE = 0.25


def family_layout(geometry) -> Layout:
    """Raw layout of a deterministic (non-cylinder) family.

    Raises:
        GeometryInvalid: a spacing parameter outside [0.25, 2) (``parameter`` names it).
    """
    family = geometry.family
    if family not in _BUILDERS:
        raise GeometryInvalid(f"family {family!r} has no droplet layout", parameter="family")
    for name in SPACING_PARAMS.get(family, ()):
        k = float(getattr(geometry, name))
        if not k < 2.0:
            raise GeometryInvalid(
                f"{name} = {k}: linked droplets must overlap ({name} < 2); at {name} ≥ 2 "
                f"neighbours do not touch", parameter=name)
        if not k >= K_DEGENERATE:
            raise GeometryInvalid(
                f"{name} = {k}: overlap too deep, linked centres closer than "
                f"{K_DEGENERATE}R make a degenerate shape ({name} ≥ {K_DEGENERATE} required)",
                parameter=name)
    return _BUILDERS[family](geometry)
