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

#: Below this many unknowns the sparse LU is faster than AMG-CG (bench/network_scale.py).
DIRECT_LIMIT = 20_000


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
        rtol: relative residual of the iterative solve.
        method: "direct", "amg" or "auto" (by :data:`DIRECT_LIMIT`).

    Raises:
        LinearSolverFailed: CG did not reach ``rtol``, or the solution is not finite.
    """
    t0 = time.perf_counter()
    links = np.asarray(links, np.int64).reshape(-1, 2)
    diag = np.zeros(n)
    np.add.at(diag, lo, g_lo)
    np.add.at(diag, hi, g_hi)
    b = np.zeros(n)
    np.add.at(b, lo, g_lo)
    A = _matrix(n, links, g, diag)
    if method == "auto":
        method = "direct" if n <= DIRECT_LIMIT else "amg"
    its = 0
    if method == "direct":
        from scipy.sparse.linalg import spsolve
        V = spsolve(A.tocsc(), b)
    else:
        import pyamg
        from scipy.sparse.linalg import cg
        ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=500)
        M = ml.aspreconditioner(cycle="V")
        count = [0]

        def cb(_x):
            count[0] += 1
        kw = {"rtol": rtol} if "rtol" in cg.__code__.co_varnames else {"tol": rtol}
        V, info = cg(A, b, M=M, maxiter=500, callback=cb, atol=0.0, **kw)
        its = count[0]
        if info != 0:
            res = float(np.linalg.norm(b - A @ V) / np.linalg.norm(b))
            raise LinearSolverFailed(f"network CG+AMG did not converge in {its} iterations "
                                     f"(relative residual {res:.2e} > {rtol:g})")
    if not np.all(np.isfinite(V)):
        raise LinearSolverFailed("network solve gave a non-finite potential")
    i_lo = g_lo * (1.0 - V[lo])
    i_hi = g_hi * V[hi]
    current = float(i_lo.sum())
    if not current > 0:
        raise LinearSolverFailed("no current flows between the electrodes")
    imbalance = abs(current - float(i_hi.sum())) / current
    omega = 1.0 / current
    dv = V[links[:, 0]] - V[links[:, 1]]
    # power share of element e: Ω_e I_e² / (Ω I²) = g_e ΔV_e² / I  (V = 1 across the sample)
    link_share = g * dv * dv / current
    contact_share = np.concatenate([i_lo ** 2 / g_lo, i_hi ** 2 / g_hi]) / current
    return Solution(omega=omega, potential=V, link_share=link_share,
                    contact_share=contact_share, iterations=its, method=method,
                    imbalance=imbalance, seconds=time.perf_counter() - t0)

