"""design.hull on closed loops whose hull is known on paper: the proved rate can neither exceed
what a sampled convex combination decays at (soundness) nor fall short of a Lyapunov function
written down by hand (the bisection reaches it).  The controllers on the FMU's maps are in
tests/test_robust_maps.py, beside the robust design they are compared with."""
import math

import numpy as np
import pytest

from design.hull import HullError, delay_segments, hull_decay_rate, hull_rate_of_groups, hull_rate_of_loops, lmi_min_eigenvalue
from design.hull import RATE_TOLERANCE

T = 1.0


def _sampled_rate(loops, points=201):
    """The slowest decay rate over convex combinations of two loops (sampled)."""
    return min(-math.log(max(abs(np.linalg.eigvals(a * loops[0] + (1 - a) * loops[1]))))
               for a in np.linspace(0, 1, points))


def test_commuting_diagonal_loops_are_proved_at_the_slowest_entry():
    """diag(0.9, 0.5) and diag(0.5, 0.8): every convex combination is diagonal with entries at most
    0.9, V = |x|^2 falls by 0.9^2, and 0.9 is an endpoint's radius: the hull's rate is -ln 0.9."""
    rate, least, _, _ = hull_rate_of_loops([np.diag([0.9, 0.5]), np.diag([0.5, 0.8])], T)
    exact = -math.log(0.9)
    assert exact * (1 - RATE_TOLERANCE) <= rate <= exact and least > 0


def test_a_hull_with_an_unstable_midpoint_is_not_proved():
    """[[0.5, 2], [0, 0.5]] and its transpose each have radius 0.5; their midpoint [[0.5, 1], [1, 0.5]]
    has 1.5: no Lyapunov function of any kind holds on that hull, and none is claimed."""
    loops = [np.array([[0.5, 2.0], [0.0, 0.5]]), np.array([[0.5, 0.0], [2.0, 0.5]])]
    assert _sampled_rate(loops) < 0
    rate, _, solves, _ = hull_rate_of_loops(loops, T)
    assert rate is None
    # the bisection halves from the loops' own rate down to RATE_TOLERANCE of it, then asks rate 0
    assert solves <= math.ceil(math.log2(1 / RATE_TOLERANCE)) + 1


def test_hulls_of_adjacent_corners_are_proved_where_the_hull_of_all_is_not():
    """U = [[0.5, 2], [0, 0.5]], 0.5 I and U^T (a path of three nodes, as the delay nodes are):
    every combination of U and 0.5 I is upper triangular with both eigenvalues 0.5, and so of
    0.5 I and U^T, but the midpoint of U and U^T has radius 1.5.  The two segments' hulls are
    proved, never beyond their sampled rate; the hull of all three is not; a first hull that
    fails ends it."""
    U = np.array([[0.5, 2.0], [0.0, 0.5]])
    loops = [U, 0.5 * np.eye(2), U.T]
    assert hull_rate_of_loops(loops, T)[0] is None
    rate, least, _, _, per_hull = hull_rate_of_groups(loops, T, [[0, 1], [1, 2]])
    own = -math.log(0.5) / T
    assert rate is not None and least > 0 and rate == min(per_hull)
    for g, r in zip(([0, 1], [1, 2]), per_hull):
        assert own * (1 - RATE_TOLERANCE) <= r <= _sampled_rate([loops[i] for i in g]) + 1e-9
    rate, _, _, _, per_hull = hull_rate_of_groups(loops, T, [[0, 2], [1, 2]])
    assert rate is None and per_hull == [None, None]


def test_delay_segments_pair_adjacent_delay_nodes():
    from types import SimpleNamespace as P
    plants = [P(delay=d) for d in (5e-3, 9e-3, 12e-3, 5e-3, 9e-3, 12e-3)]
    assert delay_segments(plants) == [[0, 1, 3, 4], [1, 2, 4, 5]]
    assert delay_segments(plants[:1] + plants[3:4]) == [[0, 1]]


def test_contractions_are_proved_at_their_norm_and_never_beyond_a_sampled_combination():
    """0.7 Q_1 and 0.7 Q_2 (Q orthogonal, 4 x 4): every combination has spectral norm at most 0.7,
    so V = |x|^2 proves -ln 0.7 on the hull; and no combination may decay slower than proved."""
    rng = np.random.default_rng(3)
    loops = [0.7 * np.linalg.qr(rng.standard_normal((4, 4)))[0] for _ in range(2)]
    rate, _, _, _ = hull_rate_of_loops(loops, T)
    assert rate >= -math.log(0.7) * (1 - RATE_TOLERANCE)
    assert rate <= _sampled_rate(loops) + 1e-9


def test_a_proved_rate_is_below_every_sampled_combination_of_random_loops():
    """Random stable 5 x 5 pairs (radius 0.8 each): whatever the LMIs prove, a sampled convex
    combination must not decay slower (the test fails on an unsound certificate)."""
    rng = np.random.default_rng(11)
    proved = 0
    for _ in range(4):
        loops = []
        for _ in range(2):
            A = rng.standard_normal((5, 5))
            loops.append(0.8 * A / max(abs(np.linalg.eigvals(A))))
        rate, least, _, _ = hull_rate_of_loops(loops, T)
        if rate is not None:
            proved += 1
            assert least > 0 and rate <= _sampled_rate(loops) + 1e-9
    assert proved >= 1


def test_decoupled_blocks_are_proved_apart_at_the_slower_one():
    """Two blocks with no coupling: the rate is the slower block's, each block's own closed form."""
    a = [np.diag([0.9, 0.5]), np.diag([0.5, 0.8])]
    b = [np.array([[0.6, 0.1], [0.0, 0.6]]), np.array([[0.6, 0.0], [0.1, 0.6]])]
    loops = [np.block([[x, np.zeros((2, 2))], [np.zeros((2, 2)), y]]) for x, y in zip(a, b)]
    rate, least, _, sizes = hull_rate_of_loops(loops, T)
    assert -math.log(0.9) * (1 - RATE_TOLERANCE) <= rate <= -math.log(0.9) and least > 0
    assert sorted(sizes) == [1, 1, 2]       # the diagonal block's two states are apart too


def test_an_unstable_vertex_is_reported_without_a_solve():
    rate, least, solves, _ = hull_rate_of_loops([np.diag([1.1, 0.5]), np.diag([0.5, 0.5])], T)
    assert rate is None and solves == 0


def test_lmi_min_eigenvalue_by_hand():
    """A = a I, X = S = I: [[rho, a], [a, rho]] has least eigenvalue rho - |a|."""
    assert lmi_min_eigenvalue(0.3 * np.eye(2), np.eye(2), np.eye(2), 0.5) == pytest.approx(0.2, rel=1e-12)


def test_no_vertices_is_refused():
    with pytest.raises(HullError, match="no vertex maps"):
        hull_decay_rate(object(), [])
