"""Anderson acceleration of a fixed-point iteration z ← z + f(z) (collective over ``comm``).

Newton on kept factors (a chord iteration) is such an iteration: f(z) = −M r(z), with M the
inverse of a Jacobian factorised at some earlier state. It converges linearly, at the rate of
the slowest modes of I − M J(z). Anderson's method (Walker & Ni, SIAM J. Numer. Anal. 49, 2011)
keeps the last m differences Δz_i = z_{i+1} − z_i and Δf_i = f_{i+1} − f_i and takes

    γ = argmin ‖f_k − ΔF γ‖₂,   z_{k+1} = z_k + f_k − (ΔZ + ΔF) γ,

which on a linear problem is GMRES on M J (the slow modes are removed a few at a time, not
damped one iteration at a time). Nothing is assumed about convergence: the caller's exact
residual still decides it, and the caller undoes a step that does not lower it.

Vectors are the caller's owned entries (numpy); an entry held identically on every rank (a
cluster pressure) must be given on one rank only, so that the inner products count it once.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI


class Anderson:
    """Anderson mixing of depth ``depth`` (β = 1) on local arrays of one distributed vector.

    Args:
        comm: communicator over which the vector is distributed.
        depth: differences kept (m); 5 on the reference chain (see :meth:`step`).
        rcond: singular values of ΔF below rcond·(largest) are dropped from the least squares
            (near-parallel differences, as the iteration converges).
        shared: the last ``shared`` entries of every vector are held identically on all ranks;
            rank 0 alone counts them in the inner products.
    """

    def __init__(self, comm, depth: int = 5, rcond: float = 1e-6, shared: int = 0):
        self.comm, self.depth, self.rcond = comm, depth, rcond
        self.shared = shared if comm.rank != 0 else 0
        self.reset()

    def reset(self) -> None:
        """Forget the history (the map f changed: new factors, or a rejected step)."""
        self._z = self._f = None
        self._dz: list[np.ndarray] = []
        self._df: list[np.ndarray] = []

    def step(self, z: np.ndarray, f: np.ndarray) -> np.ndarray:
        """The increment to add to ``z`` given the plain increment ``f`` = f(z): f itself on the
        first call after a reset, Anderson's combination afterwards."""
        if self._z is not None:
            self._dz.append(z - self._z)
            self._df.append(f - self._f)
            if len(self._df) > self.depth:
                self._dz.pop(0), self._df.pop(0)
        self._z, self._f = z.copy(), f.copy()
        if not self._df:
            return f.copy()
        dF = np.column_stack(self._df)
        n = len(f) - self.shared
        local = np.concatenate([(dF[:n].T @ dF[:n]).ravel(), dF[:n].T @ f[:n]])
        total = np.empty_like(local)
        self.comm.Allreduce(local, total, op=MPI.SUM)
        m = dF.shape[1]
        gram, rhs = total[: m * m].reshape(m, m), total[m * m:]
        # least squares through the Gram matrix: its eigenvalues are the squared singular
        # values of ΔF, so the cut is rcond² there
        vals, vecs = np.linalg.eigh(gram)
        keep = vals > (self.rcond ** 2) * max(vals[-1], 0.0)
        if not np.any(keep):
            return f.copy()
        gamma = vecs[:, keep] @ ((vecs[:, keep].T @ rhs) / vals[keep])
        return f - (np.column_stack(self._dz) + dF) @ gamma
