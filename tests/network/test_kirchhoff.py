"""Kirchhoff solve against hand-solved networks (exact rational answers)."""

from __future__ import annotations

import numpy as np
import pytest

from lmee_hpc.errors import LinearSolverFailed
from lmee_hpc.network.kirchhoff import solve


@pytest.mark.parametrize("method", ["direct", "amg"])
def test_series_chain_is_the_sum(method):
    # electrode –1– 0 –2– 1 –3– 2 –4– electrode: Ω = 1 + 2 + 3 + 4
    s = solve(3, np.array([[0, 1], [1, 2]]), np.array([1 / 2, 1 / 3]), np.array([0]),
              np.array([1.0]), np.array([2]), np.array([1 / 4]), method=method)
    assert s.omega == pytest.approx(10.0, rel=1e-9)
    assert s.imbalance < 1e-9
    # power shares: Ωₑ/Ω for a series chain
    assert np.sort(np.concatenate([s.link_share, s.contact_share])) == \
        pytest.approx([0.1, 0.2, 0.3, 0.4], rel=1e-8)


def test_wheatstone_bridge_by_hand():
    # nodes 0 (top), 1 (left), 2 (right), 3 (bottom); electrode at 0 (V = 1) and 3 (V = 0)
    # through ideal contacts (infinite conductance: the nodes are fixed); arms 0–1: 1, 0–2: 2, 1–3: 2, 2–3: 1,
    # bridge 1–2: 1 (Ω in 1/g). By symmetry V2 = 1 − V1; node 1: (1 − V1)/1 = V1/2 +
    # (V1 − V2)/1 → V1 = 4/7; I = (1 − V1)/1 + (1 − V2)/2 = 3/7 + 2/7 = 5/7 → Ω = 7/5.
    links = np.array([[0, 1], [0, 2], [1, 3], [2, 3], [1, 2]])
    g = 1.0 / np.array([1.0, 2.0, 2.0, 1.0, 1.0])
    s = solve(4, links, g, np.array([0]), np.array([np.inf]), np.array([3]), np.array([np.inf]),
              method="direct")
    assert s.omega == pytest.approx(7 / 5, rel=1e-9)
    assert s.potential[1] == pytest.approx(4 / 7, rel=1e-9)
    assert np.sum(s.link_share) + np.sum(s.contact_share) == pytest.approx(1.0, rel=1e-12)


def test_parallel_contacts_and_direct_equals_amg():
    rng = np.random.default_rng(3)
    n = 400  # a random connected graph: a spanning path plus random chords
    links = np.vstack([np.column_stack([np.arange(n - 1), np.arange(1, n)]),
                       np.sort(rng.integers(0, n, (800, 2)), axis=1)])
    links = links[links[:, 0] != links[:, 1]]
    g = rng.uniform(0.1, 10.0, len(links))
    lo, hi = np.arange(10), np.arange(n - 10, n)
    a = solve(n, links, g, lo, np.ones(10), hi, np.ones(10), method="direct")
    b = solve(n, links, g, lo, np.ones(10), hi, np.ones(10), method="amg", rtol=1e-12)
    assert b.omega == pytest.approx(a.omega, rel=1e-9)
    assert b.iterations > 0


def test_no_current_is_a_classified_failure():
    with pytest.raises(LinearSolverFailed):
        solve(2, np.zeros((0, 2), dtype=np.int64), np.zeros(0), np.array([0]),
              np.array([1.0]), np.array([1]), np.array([0.0]), method="direct")
