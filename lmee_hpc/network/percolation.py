"""Percolation of penetrable spheres: spanning probability, threshold, conductivity exponent.

Checks of the network against continuum percolation theory (monodisperse Boolean spheres of
radius R, density n, reduced density η = n·4πR³/3, volume fraction φ = 1 − e^−η):

* threshold η_c = 0.34189 (Lorenz & Ziff, J. Chem. Phys. 114, 3659 (2001)), φ_c = 0.2895;
* spanning probability P_L(φ) of a cube of side L between the faces x = 0 and x = L: its
  midpoint φ₅₀(L) approaches φ_c as φ₅₀(L) − φ_c ∝ L^−1/ν (ν = 0.876 in 3D), and the curves of
  different L cross near φ_c;
* conductivity σ(φ) ∝ (φ − φ_c)^t with t ≈ 2.0 (3D random-resistor universality; the neck
  conductance distribution of penetrable spheres, p(g) ∝ g near g = 0, is regular enough for
  the lattice exponent, Halperin, Feng & Sen 1985).

Spanning uses :func:`~.graph.build_network` (a component touching both faces); conductivity
solves Kirchhoff with the λ = 1 links of :mod:`.law` and gives σ_eff/σ = L/(Ω·L²) (Ω in 1/(σR)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .graph import build_network
from .kirchhoff import solve
from .law import contact_proxy, link_states

__all__ = ["ETA_C", "NU", "PHI_C", "boolean_cube", "conductivity", "crossing", "fit_exponent",
           "fit_midpoint", "spans", "spanning_probability", "wilson"]

ETA_C = 0.34189
PHI_C = 1.0 - math.exp(-ETA_C)   # 0.2896
NU = 0.876


def boolean_cube(phi: float, L: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit spheres of the Boolean model in [0, L]³ at volume fraction φ (N ~ Poisson(ηL³·3/4π),
    so that the density is exact in expectation)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    eta = -math.log1p(-phi)
    n = rng.poisson(eta * L ** 3 / (4.0 / 3.0 * math.pi))
    return L * rng.random((n, 3)), np.ones(n)


def spans(phi: float, L: float, seed: int) -> bool:
    c, r = boolean_cube(phi, L, seed)
    return build_network(c, r, L).percolates


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def spanning_probability(phi: float, L: float, samples: int, seed0: int = 0) -> tuple[float, int]:
    """(fraction of ``samples`` independent cubes that span, count spanning)."""
    k = sum(spans(phi, L, seed0 + s) for s in range(samples))
    return k / samples, k


@dataclass(frozen=True)
class Midpoint:
    phi50: float     # φ with P_L = 1/2
    width: float     # erf width: P = ½(1 + erf((φ − φ50)/(√2 width)))
    se: float        # standard error of phi50 (from the binomial likelihood curvature)


def fit_midpoint(phis, k, n) -> Midpoint:
    """Maximum-likelihood fit of P(φ) = Φ((φ − φ50)/w) to k spanning of n at each φ."""
    from scipy.optimize import minimize
    from scipy.special import ndtr
    phis, k, n = (np.asarray(v, float) for v in (phis, k, n))

    def nll(p):
        q = np.clip(ndtr((phis - p[0]) / abs(p[1])), 1e-12, 1 - 1e-12)
        return -float(np.sum(k * np.log(q) + (n - k) * np.log(1 - q)))
    p0 = [float(np.interp(0.5, k / n, phis)) if np.all(np.diff(k / n) >= 0) else phis.mean(),
          0.02]
    res = minimize(nll, p0, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-9})
    m, w = res.x[0], abs(res.x[1])
    h = 1e-4
    curv = (nll([m + h, w]) - 2 * nll([m, w]) + nll([m - h, w])) / (h * h)
    return Midpoint(phi50=float(m), width=float(w), se=float(1 / math.sqrt(max(curv, 1e-30))))


def crossing(phis, p1, p2) -> float | None:
    """φ where the curves p1(φ), p2(φ) cross (linear interpolation of p2 − p1), or None."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    d = p2 - p1
    # only where neither curve is flat at 0 or 1 (there they "cross" trivially)
    live = ~(((p1 == 0) & (p2 == 0)) | ((p1 == 1) & (p2 == 1)))
    for i in range(len(d) - 1):
        if not (live[i] and live[i + 1]):
            continue
        if d[i] == 0:
            return float(phis[i])
        if d[i] * d[i + 1] < 0:
            return float(phis[i] - d[i] * (phis[i + 1] - phis[i]) / (d[i + 1] - d[i]))
    return None


def conductivity(phi: float, L: float, seed: int) -> float:
    """σ_eff/σ of one Boolean cube (0 when it does not span)."""
    c, r = boolean_cube(phi, L, seed)
    net = build_network(c, r, L)
    if not net.percolates:
        return 0.0
    st = link_states(net.centres, net.radii, net.links)
    gl = 1.0 / np.maximum(contact_proxy(net.centres[net.lo, 0], net.radii[net.lo]), 1e-9)
    gh = 1.0 / np.maximum(contact_proxy(L - net.centres[net.hi, 0], net.radii[net.hi]), 1e-9)
    sol = solve(net.n, net.links, 1.0 / st.omega0, net.lo, gl, net.hi, gh)
    return L / (sol.omega * L * L)


def fit_exponent(phis, sigma_mean, sigma_se=None, phi_c: float = PHI_C) -> tuple[float, float]:
    """(t, its standard error) of ln σ = t·ln(φ − φ_c) + c (weighted by the sample errors)."""
    x = np.log(np.asarray(phis, float) - phi_c)
    y = np.log(np.asarray(sigma_mean, float))
    if sigma_se is None:
        w = np.ones_like(x)
    else:
        w = (np.asarray(sigma_mean, float) / np.asarray(sigma_se, float)) ** 2
    A = np.vstack([x, np.ones_like(x)]).T
    W = np.diag(w)
    cov = np.linalg.inv(A.T @ W @ A)
    coef = cov @ A.T @ W @ y
    resid = y - A @ coef
    dof = max(len(x) - 2, 1)
    chi2 = float(resid @ W @ resid) / dof
    return float(coef[0]), float(math.sqrt(cov[0, 0] * max(chi2, 1.0)))
