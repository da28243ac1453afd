"""Anderson acceleration of a fixed-point iteration (lmee_hpc.physics.anderson).

On a linear problem z ← z + M(b − A z), Anderson mixing with a depth of at least the dimension
is GMRES on MA: it reaches the solution in at most n + 1 steps, where the plain iteration
only contracts by the spectral radius of I − MA per step. The distributed version must give the
serial numbers on any rank count, with the entries held on every rank counted once.
"""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from lmee_hpc.physics.anderson import Anderson


def _problem(n=8, seed=0):
    rng = np.random.default_rng(seed)
    A = np.eye(n) * 4 + rng.normal(scale=0.6, size=(n, n))
    M = np.linalg.inv(A + rng.normal(scale=0.6, size=(n, n)))  # a poor approximate inverse
    b = rng.normal(size=n)
    return A, M, b


def _iterate(A, M, b, step, its):
    z = np.zeros(len(b))
    errors = []
    exact = np.linalg.solve(A, b)
    for _ in range(its):
        z = z + step(z, M @ (b - A @ z))
        errors.append(np.linalg.norm(z - exact) / np.linalg.norm(exact))
    return errors


def test_linear_problem_converges_in_n_plus_one_steps():
    A, M, b = _problem()
    rho = max(abs(np.linalg.eigvals(np.eye(len(b)) - M @ A)))
    assert 0.3 < rho < 1.0  # the plain iteration converges, slowly
    plain = _iterate(A, M, b, lambda z, f: f, len(b) + 1)
    accelerated = _iterate(A, M, b, Anderson(MPI.COMM_SELF, depth=len(b)).step, len(b) + 1)
    assert accelerated[-1] < 1e-10
    assert plain[-1] > 1e-4


def test_reset_forgets_the_history():
    A, M, b = _problem()
    aa = Anderson(MPI.COMM_SELF, depth=3)
    z = np.zeros(len(b))
    f = M @ (b - A @ z)
    aa.step(z, f)
    aa.reset()
    assert np.array_equal(aa.step(z + f, M @ (b - A @ (z + f))), M @ (b - A @ (z + f)))


@pytest.mark.mpi
def test_distributed_steps_equal_the_serial_ones():
    """The vector split over the ranks plus two entries held on every rank (like the cluster
    pressures): the steps agree with the serial ones to round-off."""
    comm = MPI.COMM_WORLD
    A, M, b = _problem(n=10)
    serial = Anderson(MPI.COMM_SELF, depth=4)
    shared = 2
    own = np.array_split(np.arange(len(b) - shared), comm.size)[comm.rank]
    local = np.concatenate([own, np.arange(len(b) - shared, len(b))])
    dist = Anderson(comm, depth=4, shared=shared)
    z = np.zeros(len(b))
    for _ in range(6):
        f = M @ (b - A @ z)
        s_serial = serial.step(z, f)
        s_local = dist.step(z[local], f[local])
        assert np.allclose(s_local, s_serial[local], rtol=1e-12, atol=1e-14)
        z = z + s_serial
