"""Kirchhoff's laws on a resistor network with two electrodes.

Nodes are droplets with unknown potentials Vᵢ; a link (i, j) of conductance gᵢⱼ carries
Iᵢⱼ = gᵢⱼ(Vᵢ − Vⱼ); a droplet cut by x = 0 is joined to the electrode at V = 1 through its contact
conductance g_lo,ᵢ, one cut by x = L to the electrode at V = 0 through g_hi,ᵢ. Current
conservation at every droplet gives the weighted graph Laplacian system

    (L + diag(g_lo + g_hi)) V = g_lo,

symmetric positive definite when every component touches an electrode (the network of
:func:`lmee_hpc.network.graph.build_network` does). The end-to-end resistance is Ω = 1/I with
I = Σ g_lo,ᵢ(1 − Vᵢ), checked against the current into the other electrode, Σ g_hi,ᵢ Vᵢ.

Linear solver (measured in ``bench/network_scale.py``): sparse LU (SuperLU) below
:data:`DIRECT_LIMIT` unknowns; above, conjugate gradients preconditioned by smoothed-aggregation
algebraic multigrid (pyamg), relative residual ``rtol``. Tellegen's theorem gives the
sensitivity of Ω to each link, ∂Ω/∂Ωᵢⱼ = (Iᵢⱼ/I)², which :func:`solve` returns as the power
shares wᵢⱼ = Ωᵢⱼ Iᵢⱼ²/(Ω I²) (Σw = 1 over links and contacts): the weights of the error estimate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix

from ..errors import LinearSolverFailed

__all__ = ["DIRECT_LIMIT", "Solution", "solve"]

#: Below this many unknowns SuperLU is faster than pyamg CG (measured: 0.3 against 1.3 s at
#: 8·10⁴ nodes, 2.2 against 4.6 s at 2.5·10⁵; a tie at 8.5·10⁵, where LU needs 1.5 × the memory).
DIRECT_LIMIT = 300_000


@dataclass
class Solution:
    """Kirchhoff solution: Ω (in the conductance's units⁻¹), potentials, power shares."""

    omega: float
    potential: np.ndarray
    link_share: np.ndarray      # power share of each link
    contact_share: np.ndarray   # power share of each contact (lo then hi)
    iterations: int
    method: str
    imbalance: float            # |I_lo − I_hi| / I (current conservation check)
    seconds: float


def _matrix(n: int, links: np.ndarray, g: np.ndarray, diag: np.ndarray) -> csr_matrix:
    i, j = links[:, 0], links[:, 1]
    rows = np.concatenate([i, j, i, j, np.arange(n)])
    cols = np.concatenate([j, i, i, j, np.arange(n)])
    vals = np.concatenate([-g, -g, g, g, diag])
    return coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()


def solve(n: int, links: np.ndarray, g: np.ndarray, lo: np.ndarray, g_lo: np.ndarray,
          hi: np.ndarray, g_hi: np.ndarray, rtol: float = 1e-10,
          method: str = "auto") -> Solution:
    """Solve the network (module docstring).

    Args:
        n: number of droplets.
        links: (m, 2) index pairs; g: (m,) their conductances (> 0, finite).
        lo, g_lo: droplets cut by x = 0 and their contact conductances; hi, g_hi likewise at x = L.
            An infinite contact conductance (a droplet centred on the face) makes the droplet
            part of the electrode: its potential is fixed (eliminated, not penalised, so the
            system keeps the conditioning of the links).
        rtol: relative residual of the iterative solve.
        method: "direct", "amg" or "auto" (by :data:`DIRECT_LIMIT`).

    Raises:
        LinearSolverFailed: CG did not reach ``rtol``, or no current flows.
    """
    t0 = time.perf_counter()
    links = np.asarray(links, np.int64).reshape(-1, 2)
    lo, hi = np.asarray(lo, np.int64), np.asarray(hi, np.int64)
    g_lo, g_hi = np.asarray(g_lo, float), np.asarray(g_hi, float)
    fixed = np.full(n, np.nan)
    fixed[hi[np.isinf(g_hi)]] = 0.0
    fixed[lo[np.isinf(g_lo)]] = 1.0
    free = np.isnan(fixed)
    nl, nh = np.isfinite(g_lo), np.isfinite(g_hi)
    diag = np.zeros(n)
    np.add.at(diag, lo[nl], g_lo[nl])
    np.add.at(diag, hi[nh], g_hi[nh])
    b = np.zeros(n)
    np.add.at(b, lo[nl], g_lo[nl])
    A = _matrix(n, links, g, diag)
    V = np.where(free, 0.0, fixed)
    b = b - A @ np.where(free, 0.0, fixed)
    idx = np.flatnonzero(free)
    Au = A[idx][:, idx].tocsr()
    bu = b[idx]
    if method == "auto":
        method = "direct" if len(idx) <= DIRECT_LIMIT else "amg"
    its = 0
    if not len(idx):
        pass
    elif method == "direct":
        from scipy.sparse.linalg import spsolve
        V[idx] = spsolve(Au.tocsc(), bu)
    else:
        import pyamg
        from scipy.sparse.linalg import cg
        ml = pyamg.smoothed_aggregation_solver(Au, symmetry="symmetric", max_coarse=500)
        M = ml.aspreconditioner(cycle="V")
        count = [0]

        def cb(_x):
            count[0] += 1
        kw = {"rtol": rtol} if "rtol" in cg.__code__.co_varnames else {"tol": rtol}
        x, info = cg(Au, bu, M=M, maxiter=500, callback=cb, atol=0.0, **kw)
        its = count[0]
        if info != 0:
            res = float(np.linalg.norm(bu - Au @ x) / np.linalg.norm(bu))
            raise LinearSolverFailed(f"network CG+AMG did not converge in {its} iterations "
                                     f"(relative residual {res:.2e} > {rtol:g})")
        V[idx] = x
    if not np.all(np.isfinite(V)):
        raise LinearSolverFailed("network solve gave a non-finite potential")
    dv = V[links[:, 0]] - V[links[:, 1]]
    ie = g * dv
    # current leaving the x = 0 electrode: through its finite contacts, and out of its fixed
    # droplets along their links
    with np.errstate(invalid="ignore"):
        i_lo = np.where(nl, g_lo * (1.0 - V[lo]), 0.0)
        i_hi = np.where(nh, g_hi * V[hi], 0.0)
    at1 = fixed == 1.0
    at0 = fixed == 0.0
    current = float(i_lo.sum() + ie[at1[links[:, 0]]].sum() - ie[at1[links[:, 1]]].sum())
    out_hi = float(i_hi.sum() + ie[at0[links[:, 1]]].sum() - ie[at0[links[:, 0]]].sum())
    if not current > 0:
        raise LinearSolverFailed("no current flows between the electrodes")
    imbalance = abs(current - out_hi) / current
    omega = 1.0 / current
    # power share of element e: Ω_e I_e² / (Ω I²) = g_e ΔV_e² / I  (V = 1 across the sample)
    link_share = g * dv * dv / current
    with np.errstate(divide="ignore", invalid="ignore"):
        contact_share = np.concatenate([np.where(nl, i_lo ** 2 / g_lo, 0.0),
                                        np.where(nh, i_hi ** 2 / g_hi, 0.0)]) / current
    return Solution(omega=omega, potential=V, link_share=link_share,
                    contact_share=contact_share, iterations=its, method=method,
                    imbalance=imbalance, seconds=time.perf_counter() - t0)
