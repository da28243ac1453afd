"""Link laws: the resistance of one neck and of one electrode contact, against stretch.

A link joins droplets i and j (radii rᵢ, rⱼ, centre distance d, all in R). Its state is

* k = d / r̄ with r̄ = (rᵢ + rⱼ)/2 (the spacing of the families, k = ℓ/R for equal droplets);
* θ ∈ [0°, 90°], the angle of its axis to the stretch axis x in the reference state (uniaxial
  stretch is axisymmetric and even in x, so only |cos θ| matters);
* q = min(r)/max(r), the radius ratio;
* ρ, the neck rim radius in R (``mesh.neck_fillet`` of the finite-element runs it came from);
* γ_s/(μR), the elastocapillary number (0 until surface tension exists; a slot in the law).

Its resistance, in units of 1/(σR), is split into the reference value and the stretch factor:

    Ω_link(λ) = Ω₀(d, rᵢ, rⱼ) · c₀(k) · f(k, θ, λ, q, ρ, γ_s),     f(λ = 1) = 1,

with Ω₀ the bulk-plus-constriction proxy of :func:`lmee_hpc.geometry.graph.link_resistance`
(ℓ/(πr̄²) + (1 − a/r̄)/(2a)) and c₀ a calibration of that proxy against the finite elements at
λ = 1. An electrode contact (a droplet of radius r cut by the face at centre distance h) is

    Ω_c(λ) = Ω₀,c(h, r) · c₀,c · f_c(h/r, λ),    Ω₀,c = h/(πr²) + (1 − a_f/r)/(4a_f).

Two laws exist:

* :class:`AffineLaw` (built in, ``solver.link_law: affine``): c₀ = 1 and each link is a thin
  incompressible wire carried by the macroscopic stretch F = diag(λ, λ^−1/2, λ^−1/2): its length
  grows as |F e| and its volume is kept, so f = |F e|² = λ²cos²θ + sin²θ/λ and
  G_link = df/dλ(1) = 2cos²θ − sin²θ; contacts (along x) follow f_c = λ².
* :class:`TableLaw`: calibrated from finite-element runs (``lmee network fit``), stored in the
  database with its provenance; f is either a table over the calibrated axes with linear
  interpolation or a fitted form (:mod:`.fit`), whichever reproduces the runs better.

Every law also states its own accuracy (:meth:`LinkLaw.relative_error`): the RMS and worst
relative error of f at the calibration points; for a table, which reproduces those exactly, at
the held-back points of its coarser first fit (an upper estimate of how well the full grid
interpolates). 0 is claimed for the affine law, which is an idealisation, not a fit; its model
error is measured against the finite elements in the docs.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..geometry.graph import link_resistance

__all__ = ["AXES", "AffineLaw", "LinkLaw", "LinkState", "TableLaw", "contact_proxy",
           "eshelby_gauge", "law_from_dict", "link_states"]

#: Axes a calibrated law may vary over, in their storage order (λ last).
AXES = ("k", "theta", "ratio", "rho", "gamma_s", "lam")


@dataclass(frozen=True)
class LinkState:
    """Reference state of each link (arrays of length m)."""

    omega0: np.ndarray   # proxy resistance at λ = 1, 1/(σR)
    k: np.ndarray        # d / r̄
    theta: np.ndarray    # degrees from x, folded into [0, 90]
    ratio: np.ndarray    # min(r)/max(r)


def link_states(centres: np.ndarray, radii: np.ndarray, links: np.ndarray) -> LinkState:
    """:class:`LinkState` of the links (i, j) of droplets ``centres``/``radii`` (in R).

    A droplet nested inside another (d ≤ |rᵢ − rⱼ|) has no neck circle; its link gets the
    neck of the smaller droplet (a = min r: the constriction term vanishes)."""
    ri, rj = radii[links[:, 0]], radii[links[:, 1]]
    vec = centres[links[:, 1]] - centres[links[:, 0]]
    d = np.linalg.norm(vec, axis=1)
    rbar = 0.5 * (ri + rj)
    nested = d <= np.abs(ri - rj)
    omega0 = link_resistance(d, ri, rj)
    if nested.any():
        omega0 = np.where(nested, d / (math.pi * rbar ** 2), omega0)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(d > 0, np.abs(vec[:, 0]) / np.where(d > 0, d, 1.0), 1.0)
    theta = np.degrees(np.arccos(np.clip(c, 0.0, 1.0)))
    return LinkState(omega0=omega0, k=d / rbar, theta=theta,
                     ratio=np.minimum(ri, rj) / np.maximum(ri, rj))


def contact_proxy(h: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Ω₀,c of droplets cut by a face at centre distance |h| < r, in 1/(σR)."""
    h, r = np.abs(np.asarray(h, float)), np.asarray(r, float)
    af = np.sqrt(np.clip(r * r - h * h, 0.0, None))
    return h / (math.pi * r * r) + (1.0 - af / r) / (4.0 * np.maximum(af, 1e-300))


def eshelby_gauge(k, theta_deg):
    """Small-strain Eshelby estimate of a link's gauge factor (unit droplets at spacing k).

    Each droplet deforms as a liquid inclusion in an incompressible matrix, ε_d = (5/3)ε_∞
    (ε_∞ = ε·diag(1, −½, −½)), while the centres follow ε_∞. Map each droplet back to a sphere
    by (I + ε_d)⁻¹: the pair is then two unit spheres at spacing k(1 + e·(ε_∞ − ε_d)·e) in a
    medium whose conductivity is σ(I − 2ε_d) to first order. With the current along the axis e
    and s = d ln Ω₀/d ln k of the proxy, dΩ/Ω = 2 e·ε_d·e − s·e·(ε_d − ε_∞)·e, i.e.

        G = c(θ)·(10/3 − (2/3)s(k)),    c(θ) = cos²θ − ½sin²θ

    (the affine wire gives 2c(θ); both change sign at θ = 54.7°)."""
    k = np.asarray(k, float)
    a = np.sqrt(1.0 - k * k / 4.0)
    omega0 = k / math.pi + (1.0 - a) / (2.0 * a)
    s = k * (1.0 / math.pi + k / (8.0 * a ** 3)) / omega0
    t = np.radians(np.asarray(theta_deg, float))
    c = np.cos(t) ** 2 - 0.5 * np.sin(t) ** 2
    return c * (10.0 / 3.0 - 2.0 / 3.0 * s)


class LinkLaw:
    """Interface of a link law (module docstring). Subclasses set :attr:`name`."""

    name: str = "law"
    fixed: dict[str, float]

    def link_factor(self, st: LinkState, lam: float, rho: float = 0.0,
                    gamma_s: float = 0.0) -> np.ndarray:
        raise NotImplementedError

    def link_scale(self, st: LinkState) -> np.ndarray:
        """c₀(k) of each link (1 without a λ = 1 calibration)."""
        return np.ones_like(st.k)

    def contact_factor(self, h_over_r: np.ndarray, lam: float) -> np.ndarray:
        raise NotImplementedError

    def contact_scale(self) -> float:
        return 1.0

    def relative_error(self, lam: float) -> dict[str, float]:
        """{'rms', 'max'}: relative error of f at stretch λ over the calibration (0 at λ = 1)."""
        return {"rms": 0.0, "max": 0.0}

    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    @property
    def law_id(self) -> str:
        """Content hash of the law (what a spec names in ``solver.link_law``)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return "law-" + hashlib.sha256(text.encode()).hexdigest()[:16]


class AffineLaw(LinkLaw):
    """Thin incompressible wires carried by the macroscopic stretch (module docstring)."""

    name = "affine"
    fixed: dict[str, float] = {}

    def link_factor(self, st, lam, rho=0.0, gamma_s=0.0):
        c2 = np.cos(np.radians(st.theta)) ** 2
        return lam * lam * c2 + (1.0 - c2) / lam

    def contact_factor(self, h_over_r, lam):
        return np.full(np.shape(h_over_r), lam * lam)

    def to_dict(self):
        return {"kind": "affine"}

    @property
    def law_id(self) -> str:
        return "affine"


@dataclass
class TableLaw(LinkLaw):
    """A calibrated law (module docstring): f on a grid or as a fitted form, c₀(k), contact.

    Attributes:
        kind: "table" (multilinear interpolation on ``axes``) or "form" (:func:`.fit.form_eval`).
        axes: grid axes that vary (names from :data:`AXES`, λ last) → their sorted values.
        values: f on the grid, shape of the axes (table), or the form's coefficients.
        fixed: axes held at one value in the calibration (e.g. {"rho": 0.15, "ratio": 1}).
        scale_k, scale: c₀ at the calibrated k (interpolated linearly, clamped).
        contact: {"h_over_r": [...], "lam": [...], "values": [[...]], "scale": c₀,c} or {}.
        errors: {"calibration": {...}, "held_back": {...}} relative errors of f by λ.
        provenance: calibration job id, code version, date, runs used.
    """

    kind: str
    axes: dict[str, list[float]]
    values: Any
    fixed: dict[str, float] = field(default_factory=dict)
    scale_k: list[float] = field(default_factory=list)
    scale: list[float] = field(default_factory=list)
    contact: dict[str, Any] = field(default_factory=dict)
    errors: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    name: str = "table"

    def __post_init__(self):
        self._interp = None

    def _point(self, st: LinkState, lam: float, rho: float, gamma_s: float) -> np.ndarray:
        cols = {"k": st.k, "theta": st.theta, "ratio": st.ratio,
                "rho": np.full_like(st.k, rho), "gamma_s": np.full_like(st.k, gamma_s),
                "lam": np.full_like(st.k, lam)}
        return np.column_stack([cols[a] for a in self.axes])

    def clamped(self, st: LinkState, lam: float, rho: float = 0.0, gamma_s: float = 0.0) -> int:
        """Number of links outside the calibrated box (they are evaluated at its boundary)."""
        pts = self._point(st, lam, rho, gamma_s)
        lo = np.array([min(v) for v in self.axes.values()])
        hi = np.array([max(v) for v in self.axes.values()])
        return int(np.count_nonzero(np.any((pts < lo - 1e-9) | (pts > hi + 1e-9), axis=1)))

    def link_factor(self, st, lam, rho=0.0, gamma_s=0.0):
        if self.kind == "form":
            from .fit import form_eval
            return form_eval(self.values, st.k, st.theta, lam)
        from scipy.interpolate import RegularGridInterpolator
        if self._interp is None:
            self._interp = RegularGridInterpolator(
                tuple(np.asarray(v, float) for v in self.axes.values()),
                np.asarray(self.values, float), method="linear", bounds_error=False,
                fill_value=None)
        pts = self._point(st, lam, rho, gamma_s)
        lo = np.array([min(v) for v in self.axes.values()])
        hi = np.array([max(v) for v in self.axes.values()])
        lam_ax = list(self.axes).index("lam")
        inside = np.clip(pts, lo, hi)
        out = self._interp(inside)
        if lam > hi[lam_ax]:  # beyond the calibrated stretch: continue the last slope in λ
            lam_vals = self.axes["lam"]
            if len(lam_vals) > 1:
                p2 = inside.copy()
                p2[:, lam_ax] = lam_vals[-2]
                slope = (out - self._interp(p2)) / (lam_vals[-1] - lam_vals[-2])
                out = out + slope * (lam - lam_vals[-1])
        return out

    def link_scale(self, st):
        if not self.scale_k:
            return np.ones_like(st.k)
        return np.interp(st.k, self.scale_k, self.scale)

    def contact_factor(self, h_over_r, lam):
        c = self.contact
        if not c:
            return np.full(np.shape(h_over_r), lam * lam)
        from scipy.interpolate import RegularGridInterpolator
        f = RegularGridInterpolator((np.asarray(c["h_over_r"], float), np.asarray(c["lam"], float)),
                                    np.asarray(c["values"], float), bounds_error=False,
                                    fill_value=None)
        h = np.clip(np.asarray(h_over_r, float), min(c["h_over_r"]), max(c["h_over_r"]))
        return f(np.column_stack([h, np.full_like(h, min(lam, max(c["lam"])))]))

    def contact_scale(self):
        return float(self.contact.get("scale", 1.0)) if self.contact else 1.0

    def relative_error(self, lam):
        # A table reproduces its own grid exactly (calibration error 0 by construction): its
        # error is how well it interpolates, the held-back error. A form's is its calibration
        # error (the held-back one of the same form is of the same size).
        cal = self.errors.get("calibration", {})
        held = self.errors.get("held_back", {})
        if self.kind == "table" and held.get("lam"):
            cal = held
        if not cal.get("lam"):
            return {"rms": math.nan, "max": math.nan}
        lams = np.asarray(cal["lam"], float)
        rms = float(np.interp(lam, lams, cal["rms"]))
        mx = float(np.interp(lam, lams, cal["max"]))
        if lam > lams[-1]:  # grows at most linearly in (λ − 1) beyond the calibrated range
            grow = (lam - 1.0) / max(lams[-1] - 1.0, 1e-12)
            rms, mx = rms * grow, mx * grow
        return {"rms": rms, "max": mx}

    def to_dict(self):
        return {"kind": self.kind, "axes": self.axes, "values": _listify(self.values),
                "fixed": self.fixed, "scale_k": list(self.scale_k), "scale": list(self.scale),
                "contact": self.contact, "errors": self.errors, "provenance": self.provenance}


def _listify(v):
    return np.asarray(v, float).tolist() if not isinstance(v, dict) else v


def law_from_dict(d: dict[str, Any]) -> LinkLaw:
    """Inverse of :meth:`LinkLaw.to_dict`."""
    if d.get("kind") == "affine":
        return AffineLaw()
    return TableLaw(kind=d["kind"], axes={k: list(v) for k, v in d["axes"].items()},
                    values=d["values"], fixed=dict(d.get("fixed", {})),
                    scale_k=list(d.get("scale_k", [])), scale=list(d.get("scale", [])),
                    contact=dict(d.get("contact", {})), errors=dict(d.get("errors", {})),
                    provenance=dict(d.get("provenance", {})))
