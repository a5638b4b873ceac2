"""Robust state feedback over a polytope of one-period maps with a norm-bounded remainder, at
several sensing-to-wing delays: one gain for every plant of the family, and a Lyapunov function
per vertex map (by default) or one for all.

The plants are given as their sampled maps (``design.plant.DiscretePlant``; for the flapping
FMU ``pyfmu.polytope.map_family`` builds them at the vertices of the declared parameter box and
at several delays).  They are put on one state, padded to the longest delay,

    z = (x, f, c_L, ..., c_1),   c_i = v[k-i] the virtual command i periods ago,

scaled as ``design.scaled`` scales (x by the state tolerances, the lag states f and the
commands by the control ranges).  A plant whose delay takes l <= L whole periods reads c_l and
c_(l-1) (c_0 = v[k]); the older commands are in its state and act on nothing.  The controller
is v[k] = -K_x x[k] - K_c c[k]: it keeps its past commands (a shift register, exact whatever the
delay) but not the command filter's state f, which it cannot know without knowing the delay; so
K has no f columns (X = P^-1 block-diagonal between f and the rest, W zero in the f columns).

LMIs.  Per decoupled block (``design.lmitools``), find X > 0, W, eps > 0 with, at every vertex j,

    [[rho X - eps I, M_j,           0    ],
     [M_j^T,         rho X,    delta Z^T ],   > 0,    M_j = F_j X + G_j W,   Z = [X; W],
     [0,             delta Z,    eps I   ]]

and K = -W X^-1.  By Petersen's lemma this holds iff, for every [dF, dG] of spectral norm at
most delta, [[rho X, (F_j + dF) X + (G_j + dG) W], [.., rho X]] > 0, i.e. V(z) = z^T X^-1 z
falls at least by rho^2 every period on F_j + dF - (G_j + dG) K; the LMI is affine in (F_j, G_j),
so it also holds on every convex combination of the vertices, even if the plant jumps between
them from one period to the next.  delta is the block's *remainder*: the largest spectral norm of
[F_r - F_int, G_r - G_int] over the remainder plants r, F_int the convex combination of the
vertices given with r (its interpolant).  With input limits, also [[1, W_i], [W_i^T, X]] >= 0 and
[[1, z_p^T], [z_p, X]] >= 0 (``design.lmi``): on E = {V <= 1}, invariant for the whole family,
every virtual command stays within its range, and E holds the listed perturbations.

The remainder, by default (``remainder_as="points"``), is not a ball: its distances are large
next to the maps' own size (Drosophila: about a third of the longitudinal and half of the
lateral block's norm), far beyond what one Lyapunov function holds as unstructured
uncertainty.  Instead the design is solved at the vertices, every remainder plant is checked,
and those where V does not decay fast enough are added as constraint points (up to
CUTTING_ROUNDS rounds, as ``design.robust`` adds sampled deltas).  The decay rate, unless
given, is RATE_FRACTION of the largest at which the vertex LMIs hold (bisection per block).

A Lyapunov function per vertex (``lyapunov="vertex"``, the default; ``_Block``): X_j at each
point and a common slack G in place of X in M_j = F_j G + G_j L (de Oliveira, Bernussou &
Geromel 1999, Systems & Control Letters 37:261-265), K = -L G^-1.  Affine in (F_j, G_j, X_j), the
LMIs hold on the convex hull with X(a) = sum a_j X_j: each plant of the hull that does not change
with time (the parameters and the delay are constants of a plant) decays at the rate in its own
ellipsoid, where its commands stay within their ranges and the perturbations are inside.  Far
less conservative than one X: for Drosophila's default vertices the longitudinal block, which has
no common Lyapunov function at all within the input limits, holds 12.5/s (docs/design.md).  The
remainder plants are checked in the ellipsoid of their interpolant's X(w) and added as points
where they do not decay at the rate in it.

What is proved and what is measured.  Proved (checked on the numbers after the solve, on the
full model with the entries that couple the blocks): V decays at the rate at every map of the
family -- the vertices and the remainder plants -- and so on their convex hull, the contraction
|P^1/2 A P^-1/2| being convex in the closed-loop map A.  Measured, not proved: that the plants
of the declared box lie in that hull: the vertices span only the dominant parameters and the
delay nodes, the other parameters reach it through the remainder plants only; the maps are
linearizations of the FMU at each plant's own trim.  What happens beyond the linearization (large
perturbations, saturation, the trim offsets between the plants) is for the campaign.
"""
from __future__ import annotations

import math

import numpy as np

from .controller import StateFeedback
from .lmi import DEFAULT_PERTURBATIONS
from .lmitools import CLARABEL_1E7, decoupled_blocks, solve, sqrtm_psd, sym
from .lqr import DesignError, bryson_weights
from .mixer import VIRTUAL, mixer_matrix
from .plant import DiscretePlant
from .scaled import scaled_discrete_model

DEFAULT_DECAY_RATE = 20.0  # [1/s] the most the bisection asks for
RATE_FRACTION = 0.9        # the design's rate: this fraction of the largest feasible one (a margin)
CUTTING_ROUNDS = 3
MARGIN_CAP = 1e3
FEASIBLE_MARGIN = 1e-7
# An entry links two blocks above this fraction of the largest (over the plants).  On the sampled
# maps heave stays coupled to surge and pitch (by a few percent of the largest entry: the pitch
# oscillation within the wingbeat depends on the amplitude), and the lateral block splits apart
# at a tolerance that would separate them, so the blocks are the exact ones.
BLOCK_TOLERANCE = 1e-6


def padded_model(plant: DiscretePlant, L: int, x_scale, v_scale) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) of z[k+1] = F z[k] + G v[k] on the padded state z = (x, f, c_L, ..., c_1), scaled
    (module docstring); the plant's whole periods of delay l must be <= L."""
    scaled_discrete_model(plant, plant.sample_time, plant.delay, x_scale, v_scale)   # checks the lag is alike
    M = mixer_matrix(plant.inputs)
    Mp = np.linalg.pinv(M)
    n, m, l = len(plant.states), len(VIRTUAL), plant.whole_periods
    if l > L:
        raise DesignError(f"robust: a plant with {l} whole periods of delay in a layout padded to {L}")
    Sx, Sv = np.diag(x_scale), np.diag(v_scale)

    def body(Mx):
        return np.linalg.solve(Sx, Mx @ M @ Sv)

    def lag(Ml):
        return np.linalg.solve(Sv, Mp @ Ml @ M @ Sv)
    ny = n + m
    N = ny + L * m
    F, G = np.zeros((N, N)), np.zeros((N, m))
    F[:n, :n] = np.linalg.solve(Sx, plant.Phi @ Sx)
    F[:n, n:ny] = body(plant.Phi_lag)
    F[n:ny, n:ny] = lag(plant.Lag)
    first = np.vstack([body(plant.Gamma_first), lag(plant.Lag_first)])
    second = np.vstack([body(plant.Gamma_second), lag(plant.Lag_second)])

    def command_slot(i):            # columns of c_i in z (i >= 1), None for c_0 = v[k]
        return None if i == 0 else slice(ny + (L - i) * m, ny + (L - i + 1) * m)
    if l == 0:
        G[:ny] += second
    else:
        F[:ny, command_slot(l)] += first
        if command_slot(l - 1) is None:
            G[:ny] += second
        else:
            F[:ny, command_slot(l - 1)] += second
    for i in range(L, 1, -1):       # c_i[k+1] = c_(i-1)[k]
        F[command_slot(i), command_slot(i - 1)] = np.eye(m)
    if L:
        G[command_slot(1)] = np.eye(m)
    return F, G


def state_names(states, L: int) -> list[str]:
    """The names of the padded state: body states, lag_<virtual>, <virtual>[k-i]."""
    return [*states, *(f"lag_{v}" for v in VIRTUAL), *(f"{v}[k-{i}]" for i in range(L, 0, -1) for v in VIRTUAL)]


class _Block:
    """The LMIs of one block; its states ordered with the command filter's last, so that the law
    does not read them (W, or L, zero on them, X or the slack G block-diagonal between them and
    the rest).

    lyapunov "common": one X for every point (module docstring); "vertex": X_j per point and a
    common slack G (not symmetric), the extended LMIs of de Oliveira, Bernussou & Geromel (1999),

        [[rho X_j, F_j G + G_j L], [(.)^T, rho (G + G^T - X_j)]] > 0,   K = -L G^-1,

    which imply A_j X_j A_j^T < rho^2 X_j for A_j = F_j - G_j K (G + G^T - X <= G^T X^-1 G), and,
    being affine in (F_j, G_j, X_j), the same with X(a) = sum a_j X_j on every convex combination
    a of the points: a Lyapunov function V = z^T X(a)^-1 z of its own for every plant of the hull
    that does not change with time.  The input limits [[1, L_r], [L_r^T, G + G^T - X_j]] >= 0
    (K_r X_j K_r^T <= 1) and the contained perturbations [[1, z^T], [z, X_j]] >= 0 hold on the
    hull the same way."""

    def __init__(self, states, inputs, nfree, Fs, Gs, delta, rho, limits, contain, lyapunov="common"):
        import cvxpy as cp
        nb, mb = len(states), len(inputs)
        nf = nb - nfree
        self.states, self.inputs, self.nfree, self.lyapunov = states, inputs, nfree, lyapunov
        self.t = cp.Variable()
        t, I = self.t, np.eye(nb)
        self.base = [t <= 1.0]
        self.eps = cp.Variable(nonneg=True) if delta > 0 else None

        def diagonal(a, b):                 # [[a, 0], [0, b]] between the free and the filter states
            return cp.bmat([[a, np.zeros((nfree, nf))], [np.zeros((nf, nfree)), b]]) if nf else a

        def bounded(X):
            return [X >> t * I, X << MARGIN_CAP * I]
        self.W1 = cp.Variable((mb, nfree))
        W = cp.hstack([self.W1, np.zeros((mb, nf))]) if nf else self.W1
        if lyapunov == "common":
            self.X1 = cp.Variable((nfree, nfree), symmetric=True)
            self.Xf = cp.Variable((nf, nf), symmetric=True) if nf else None
            self.base += [self.X1 >> t * np.eye(nfree), self.X1 << MARGIN_CAP * np.eye(nfree)]
            if nf:
                self.base += [self.Xf >> t * np.eye(nf), self.Xf << MARGIN_CAP * np.eye(nf)]
            X = diagonal(self.X1, self.Xf)
            self.Xs = [X] * len(Fs)
            self.slack = X                  # G = X: the extended LMI is the common one
        else:
            self.G1 = cp.Variable((nfree, nfree))
            self.Gf = cp.Variable((nf, nf)) if nf else None
            self.slack = diagonal(self.G1, self.Gf)
            self.Xs = [cp.Variable((nb, nb), symmetric=True) for _ in Fs]
            for X in self.Xs:
                self.base += bounded(X)
        S = self.slack
        self.pole = []
        for F, G, X in zip(Fs, Gs, self.Xs):
            Mj = F @ S + G @ W
            lower = rho * X if lyapunov == "common" else rho * (S + S.T - X)
            if delta > 0:                   # common X (above): S is X
                e = self.eps
                Z = cp.vstack([X, W])
                L = cp.bmat([[rho * X - e * I, Mj, np.zeros((nb, nb + mb))],
                             [Mj.T, lower, delta * Z.T],
                             [np.zeros((nb + mb, nb)), delta * Z, e * np.eye(nb + mb)]])
            else:
                L = cp.bmat([[rho * X, Mj], [Mj.T, lower]])
            self.pole.append(sym(L) >> t * np.eye(L.shape[0]))
        if lyapunov == "common":
            self.limits = [sym(cp.bmat([[np.ones((1, 1)), self.W1[r:r + 1, :]], [self.W1[r:r + 1, :].T, self.X1]]))
                           >> t * np.eye(nfree + 1) for r in range(mb)] if limits else []
        else:
            self.limits = [sym(cp.bmat([[np.ones((1, 1)), W[r:r + 1, :]], [W[r:r + 1, :].T, S + S.T - X]]))
                           >> t * np.eye(nb + 1) for X in self.Xs for r in range(mb)] if limits else []
        self.contain = [sym(cp.bmat([[np.ones((1, 1)), z[None, :]], [z[:, None], X]])) >> t * np.eye(nb + 1)
                        for X in (self.Xs[:1] if lyapunov == "common" else self.Xs) for z in contain]

    def solve(self, which=("pole", "limits", "contain"), solver=None):
        import cvxpy as cp
        cons = list(self.base)
        cons += self.pole if "pole" in which else []
        cons += self.limits if "limits" in which else []
        cons += self.contain if "contain" in which else []
        problem = cp.Problem(cp.Maximize(self.t), cons)
        margin_ok = lambda: self.t.value is not None and self.t.value >= FEASIBLE_MARGIN   # noqa: E731
        if self.lyapunov == "vertex":
            # Clarabel ends these at optimal_inaccurate with the margin SCS finds too (checked on
            # Drosophila's blocks); the certificate is checked on the numbers after the solve
            used = solve(problem, solver, options=CLARABEL_1E7, fallback=False, accept_inaccurate=margin_ok)
        else:
            used = solve(problem, solver, options=CLARABEL_1E7, fallback=margin_ok)
        if used is None or not margin_ok():
            return None
        return used

    def gain(self) -> np.ndarray:
        """K on the block's free states, v = -K z (after a solve)."""
        if self.lyapunov == "common":
            return -self.W1.value @ np.linalg.inv(self.X1.value)
        return -self.W1.value @ np.linalg.inv(self.G1.value)


def _ordered(blk, n, m) -> list[int]:
    """The block's states with the command filter's (indices n..n+m-1 of z) last."""
    lag = set(range(n, n + m))
    return [j for j in blk.states if j not in lag] + [j for j in blk.states if j in lag]


def _block_problem(blk, points, n, m, delta, rho, input_limits, contain, lyapunov="common"):
    s, i = _ordered(blk, n, m), blk.inputs
    nfree = sum(1 for j in s if not n <= j < n + m)
    return _Block(s, i, nfree, [F[np.ix_(s, s)] for F, _ in points], [G[np.ix_(s, i)] for _, G in points],
                  delta, rho, input_limits, [z[s] for z in contain], lyapunov)


def largest_decay_rate(blk, points, n, m, delta, T, input_limits, contain, solver=None, high=DEFAULT_DECAY_RATE,
                       relative_tolerance=0.25, lyapunov="common") -> float:
    """The largest decay rate [1/s] (to relative_tolerance, at most ``high``) at which the block's
    LMIs are feasible at the points, by bisection; 0 if not even at rho = 1 (DesignError)."""
    def ok(rate):
        return _block_problem(blk, points, n, m, delta, math.exp(-rate * T), input_limits, contain,
                              lyapunov).solve(solver=solver) is not None
    if ok(high):
        return high
    if not ok(0.0):
        return 0.0
    lo = 0.0
    while high - lo > relative_tolerance * max(lo, 1.0):
        mid = 0.5 * (lo + high)
        lo, high = (mid, high) if ok(mid) else (lo, mid)
    return lo


def robust_lmi(points, n, m, blocks, deltas, rho, input_limits, contain, solver=None, label=str,
               lyapunov="common"):
    """Solve the block LMIs at the points; (K_s on z, [X_j on z per point] (block-diagonal over
    the blocks; the same X at every point for a common Lyapunov function), the slack S on z (X
    itself for a common one), per-block info)."""
    N = points[0][0].shape[0]
    K_s, S_full = np.zeros((m, N)), np.zeros((N, N))
    X_full = [np.zeros((N, N)) for _ in points]
    what = "one Lyapunov function" if lyapunov == "common" else "a Lyapunov function per map (common slack)"
    info = []
    for b, blk in enumerate(blocks):
        i = blk.inputs
        pb = _block_problem(blk, points, n, m, deltas[b], rho, input_limits, contain[b], lyapunov)
        used = pb.solve(solver=solver)
        if used is None:
            if pb.solve(("pole",), solver) is None:
                raise DesignError(f"robust: the decay rate (|z| < {rho:.4f}) cannot be held with {what} "
                                  f"over the {len(points)} maps and the remainder "
                                  f"{deltas[b]:.3g} of block {label(blk)}")
            if input_limits and pb.solve(("pole", "limits"), solver) is None:
                raise DesignError(f"robust: the decay rate (|z| < {rho:.4f}) over the maps cannot be held "
                                  f"within the input limits (block {label(blk)})")
            raise DesignError(f"robust: the perturbations cannot be held without saturation over the maps "
                              f"(block {label(blk)})")
        s = pb.states
        for Xj, X in zip(X_full, pb.Xs):
            Xj[np.ix_(s, s)] = X.value
        S_full[np.ix_(s, s)] = pb.slack.value
        K_s[np.ix_(i, s[:pb.nfree])] = pb.gain()
        info.append({"solver": used, "margin": float(pb.t.value),
                     "eps": float(pb.eps.value) if pb.eps is not None else 0.0})
    return K_s, X_full, S_full, info


def lmi_eigenvalue(F, G, K_s, X, S, eps, delta, rho, s, i) -> float:
    """The least eigenvalue of the block's robust decay LMI at (F, G) for the solved (X, S, K, eps)
    (S = X for a common Lyapunov function: the extended LMI is then the common one)."""
    Xb, Sb = X[np.ix_(s, s)], S[np.ix_(s, s)]
    Wb = -K_s[np.ix_(i, s)] @ Sb
    nb, mb = len(s), len(i)
    Mj = F[np.ix_(s, s)] @ Sb + G[np.ix_(s, i)] @ Wb
    lower = rho * (Sb + Sb.T - Xb)
    if delta > 0:
        Z = np.vstack([Xb, Wb])
        Lm = np.block([[rho * Xb - eps * np.eye(nb), Mj, np.zeros((nb, nb + mb))],
                       [Mj.T, lower, delta * Z.T], [np.zeros((nb + mb, nb)), delta * Z, eps * np.eye(nb + mb)]])
    else:
        Lm = np.block([[rho * Xb, Mj], [Mj.T, lower]])
    return float(np.linalg.eigvalsh(sym(Lm)).min())


def contraction(A, X) -> float:
    """|X^-1/2 A X^1/2|_2: the factor by which the closed loop A (scaled, on z) shrinks
    V = z^T X^-1 z at most, per period (squared)."""
    half = sqrtm_psd(X)
    return float(np.linalg.norm(np.linalg.solve(half, A @ half), 2))


def robust_polytope(vertices, *, nominal: DiscretePlant, remainder=(), decay_rate: float | None = None,
                    input_limits: bool = True, perturbations=DEFAULT_PERTURBATIONS, tolerance=None, ranges=None,
                    labels=None, family_info: dict | None = None, solver: str | None = None,
                    remainder_as: str = "points", lyapunov: str = "vertex") -> StateFeedback:
    """State feedback with a Lyapunov function per vertex map (or one for all) over the vertex
    maps (``DiscretePlant``s at one sample time, any delays) and the remainder (module docstring).

    nominal      the plant whose trim and delay the controller file carries (the plant ``verify``
                 flies by default)
    remainder    [(DiscretePlant, {vertex index: weight})]: plants whose distance to their
                 interpolant (the weights, convex, over the vertices) sets each block's delta
    decay_rate   [1/s]: rho = exp(-decay_rate T); None: RATE_FRACTION of the largest rate at which
                 every block's LMIs hold at the vertices (bisection, at most DEFAULT_DECAY_RATE)
    input_limits keep the virtual commands within their ranges on the invariant ellipsoid,
                 which holds the perturbations (SI state deviations)
    remainder_as "points": the remainder plants are further constraint points (the LMIs hold at
                 every map built, so on their convex hull; their distance to the interpolants is
                 reported); "ball": each block's largest distance is the delta of the norm-bounded
                 remainder in the LMIs (module docstring)
    lyapunov     "vertex": X_j per constraint point with a common slack, V = z^T X(a)^-1 z on each
                 plant a of the hull (``_Block``); "common": one X for every plant, which also holds
                 when the plant jumps between the maps from one period to the next, and is far more
                 conservative (for Drosophila's declared box it has no solution, docs/design.md)"""
    if remainder_as not in ("points", "ball"):
        raise DesignError(f"robust: remainder_as = {remainder_as!r}, not 'points' or 'ball'")
    if lyapunov not in ("vertex", "common"):
        raise DesignError(f"robust: lyapunov = {lyapunov!r}, not 'vertex' or 'common'")
    if remainder_as == "ball" and lyapunov != "common":
        raise DesignError("robust: remainder_as='ball' (Petersen's lemma) needs lyapunov='common'")
    vertices = list(vertices)
    if not vertices:
        raise DesignError("robust: no vertex maps")
    if decay_rate is not None and not decay_rate >= 0:
        raise DesignError(f"robust: decay_rate = {decay_rate} /s must be >= 0")
    T = nominal.sample_time
    for p in [*vertices, *(r for r, _ in remainder)]:
        if abs(p.sample_time - T) > 1e-9 * T or tuple(p.states) != tuple(nominal.states) \
                or tuple(p.inputs) != tuple(nominal.inputs):
            raise DesignError("robust: every map must have the nominal map's sample time, states and inputs")
    for r, w in remainder:
        if not w or min(w.values()) < 0 or abs(sum(w.values()) - 1) > 1e-9 or max(w) >= len(vertices):
            raise DesignError(f"robust: remainder weights {w} are not convex weights over the {len(vertices)} vertices")
    x_scale, v_scale = bryson_weights(nominal.states, VIRTUAL, tolerance, ranges)
    L = max(p.whole_periods for p in [*vertices, nominal, *(r for r, _ in remainder)])
    V = [padded_model(p, L, x_scale, v_scale) for p in vertices]
    R = [(padded_model(r, L, x_scale, v_scale), w) for r, w in remainder]
    n, m = len(nominal.states), len(VIRTUAL)
    N = V[0][0].shape[0]
    F_abs = sum(np.abs(F) for F, _ in V)
    G_abs = sum(np.abs(G) for _, G in V)
    blocks = decoupled_blocks(F_abs, G_abs, tolerance=BLOCK_TOLERANCE)
    names = state_names(nominal.states, L)

    def label(blk):
        return "(" + ", ".join(names[j] for j in blk.states if j < n) + ")"
    # the remainder of each block: the distance of the remainder plants to their interpolants
    deltas, worst = [], []
    for blk in blocks:
        s, i = blk.states, blk.inputs
        d_b, who = 0.0, None
        for k, ((F, G), w) in enumerate(R):
            Fi = sum(wt * V[j][0] for j, wt in w.items())
            Gi = sum(wt * V[j][1] for j, wt in w.items())
            d = float(np.linalg.norm(np.hstack([(F - Fi)[np.ix_(s, s)], (G - Gi)[np.ix_(s, i)]]), 2))
            if d > d_b:
                d_b, who = d, k
        deltas.append(d_b)
        worst.append(who)
    contain = []
    for blk in blocks:
        zs = []
        for p in (perturbations if input_limits else ()):
            z = np.zeros(N)
            for name, value in p.items():
                z[nominal.states.index(name)] = value / x_scale[nominal.states.index(name)]
            if np.any(z[blk.states]):
                zs.append(z)
        contain.append(zs)
    lmi_deltas = [0.0] * len(blocks) if remainder_as == "points" else deltas
    largest = None
    if decay_rate is None:
        largest = [largest_decay_rate(blk, V, n, m, lmi_deltas[b], T, input_limits, contain[b], solver,
                                      lyapunov=lyapunov) for b, blk in enumerate(blocks)]
        if min(largest) <= 0:
            b = int(np.argmin(largest))
            what = "common Lyapunov function" if lyapunov == "common" else "Lyapunov function per map"
            raise DesignError(f"robust: no {what} stabilizes the {len(V)} vertex maps of block "
                              f"{label(blocks[b])}" + (" within the input limits" if input_limits else ""))
        decay_rate = RATE_FRACTION * min(largest)
    rho = math.exp(-decay_rate * T)
    # the vertices, then the remainder plants the solution does not hold at (cutting rounds)
    points, added, rounds = list(V), [], 0

    def remainder_margins():
        """1 - contraction / rho of each remainder plant not added, with X(w) = sum w_j X_j, w its
        interpolation weights over the vertices: the X of its interpolant on the hull, on whose
        ellipsoid the commands stay within range and the perturbations inside (both affine in X,
        held at the vertices); > 0 where the plant decays at the rate in it."""
        return {k: 1.0 - contraction(F - G @ K_s, sum(a * Xs[j] for j, a in w.items())) / rho
                for k, ((F, G), w) in enumerate(R) if k not in added}
    while True:
        K_s, Xs, S, info = robust_lmi(points, n, m, blocks, lmi_deltas, rho, input_limits, contain, solver, label,
                                      lyapunov)
        if remainder_as != "points" or rounds == CUTTING_ROUNDS:
            break
        if lyapunov == "common":
            half = sqrtm_psd(Xs[0])
            ranked = sorted(((float(np.linalg.norm(np.linalg.solve(half, (F - G @ K_s) @ half), 2)), k)
                             for k, ((F, G), _) in enumerate(R) if k not in added), reverse=True)
            violators = [k for c, k in ranked[:4] if c >= rho * (1 - 1e-6)]
        else:                       # at the interpolant's X(w) = sum w_j X_j over the vertices
            violators = [k for c, k in sorted((c, k) for k, c in remainder_margins().items())[:4] if c <= 0]
        if not violators:
            break
        added += violators
        points += [R[k][0] for k in violators]
        rounds += 1

    # the certificate, on the numbers
    lmi_min = min(lmi_eigenvalue(F, G, K_s, X, S, info[b]["eps"], lmi_deltas[b], rho, blk.states, blk.inputs)
                  for (F, G), X in zip(points, Xs) for b, blk in enumerate(blocks))
    lmi_full = min(lmi_eigenvalue(F, G, K_s, X, S, 0.0, 0.0, rho, list(range(N)), list(range(m)))
                   for (F, G), X in zip(points, Xs)) if remainder_as == "points" else None

    def at(F, G, X):                # (contraction in X, spectral radius) of the closed loop
        A = F - G @ K_s
        return contraction(A, X), float(np.max(np.abs(np.linalg.eigvals(A))))
    at_points = [at(F, G, X) for (F, G), X in zip(points, Xs)]
    at_vertices = at_points[:len(V)]
    if lyapunov == "common":
        at_remainder = [at(F, G, Xs[0]) for (F, G), _ in R]
    else:                           # the added plants at their own X, the others at their interpolant's
        own = {k: at_points[len(V) + j] for j, k in enumerate(added)}
        at_remainder = [own[k] if k in own else at(F, G, sum(a * Xs[j] for j, a in w.items()))
                        for k, ((F, G), w) in enumerate(R)]
    vertex_contraction = max(c for c, _ in at_vertices)
    vertex_radius = max(r for _, r in at_vertices)
    lag = list(range(n, n + m))
    failures = []
    if lmi_min <= 0:
        failures.append(f"LMI min eigenvalue {lmi_min:.2e} at a constraint point")
    if lmi_full is not None and lmi_full <= 0:
        failures.append(f"LMI min eigenvalue on the full model {lmi_full:.2e} at a constraint point")
    if max(max(c, r) for c, r in at_points) >= rho:
        failures.append(f"at the constraint points (full model) contraction {max(c for c, _ in at_points):.5f}, "
                        f"spectral radius {max(r for _, r in at_points):.5f} against rho {rho:.5f}")
    if remainder_as == "points" and at_remainder and max(max(c, r) for c, r in at_remainder) >= rho:
        failures.append(f"at the remainder plants (full model) contraction {max(c for c, _ in at_remainder):.5f} "
                        f"against rho {rho:.5f} after {rounds} rounds of added plants")
    if np.any(K_s[:, lag]):
        failures.append("the gain reads the command filter's state")
    peak, contained = None, []
    if input_limits:
        peak = float(max(np.sqrt(K_s[r] @ X @ K_s[r]) for r in range(m) for X in Xs))
        for X in (Xs[:1] if lyapunov == "common" else Xs):
            for b, blk in enumerate(blocks):
                Xb = X[np.ix_(blk.states, blk.states)]
                contained += [float(z[blk.states] @ np.linalg.solve(Xb, z[blk.states])) for z in contain[b]]
        if peak > 1 + 1e-6:
            failures.append(f"peak command over the ellipsoid {peak:.4f} of its range")
        if any(c > 1 + 1e-6 for c in contained):
            failures.append("a perturbation outside the ellipsoid")
    if failures:
        raise DesignError("robust: certificate fails (" + "; ".join(failures) + ")")

    # the SI controller: v = -K_x x - K_c c, internal states c_L..c_1 (SI virtual commands)
    keep = [j for j in range(N) if j not in set(lag)]
    scale = np.concatenate([x_scale, np.tile(v_scale, L)])
    K = np.diag(v_scale) @ K_s[:, keep] @ np.diag(1 / scale)
    F_int, G_int = np.zeros((L * m, L * m)), np.zeros((L * m, m))
    for i in range(L - 1):          # c_(L-i) <- c_(L-i-1)
        F_int[i * m:(i + 1) * m, (i + 1) * m:(i + 2) * m] = np.eye(m)
    if L:
        G_int[(L - 1) * m:] = np.eye(m)
    si = np.diag(1 / np.concatenate([x_scale, v_scale, np.tile(v_scale, L)]))
    P_si = [si @ np.linalg.inv(X) @ si for X in (Xs[:1] if lyapunov == "common" else Xs)]
    labels = list(labels) if labels is not None else [f"vertex {j}" for j in range(len(V))]
    point_labels = [*labels, *(f"remainder plant {k}" for k in added)]
    if lyapunov == "common":
        lyapunov_fields = {"lyapunov_matrix": P_si[0].tolist()}
        proved = ("the decay rate with the common Lyapunov function V at every map of the family, on the full "
                  "model (the contraction |P^1/2 (F - G K) P^-1/2| < rho checked on the numbers at the vertices and "
                  "the remainder plants), hence on their convex hull (the contraction is convex in the map); per "
                  "block by the LMIs at the constraint points" + (", enlarged by the remainder ball (Petersen's "
                                                                  "lemma)" if remainder_as == "ball" else ""))
    else:
        lyapunov_fields = {"lyapunov_matrices": [P.tolist() for P in P_si], "lyapunov_points": point_labels}
        proved = ("the decay rate on the convex hull of the constraint points (the vertices and the added remainder "
                  "plants), each plant of it with a Lyapunov function V = z^T P(a) z of its own (P(a)^-1 = sum a_j "
                  "P_j^-1): the extended LMIs with a common slack, affine in the map, checked on the numbers on the "
                  "full model at every constraint point" + (", and on that plant's invariant ellipsoid every "
                                                            "command within its range and the perturbations "
                                                            "contained" if input_limits else "")
                  + "; every other remainder plant decays at the rate in the ellipsoid of its interpolant's "
                  "P(w) (w its weights over the vertices; the contraction checked on the numbers), on which the "
                  "commands stay within their ranges and the perturbations inside: at that plant alone, not "
                  "between it and the hull")
    certificate = {
        "closed_loop": ("contraction of the common Lyapunov function" if lyapunov == "common" else
                        "the parameter-dependent Lyapunov function's LMIs") + " at every constraint point (full model)",
        "lyapunov": lyapunov, "lmi_min_eigenvalue_full_model": lmi_full,
        "largest_decay_rate_per_block": largest, "constraint_points": len(points),
        "added_remainder_plants": [int(k) for k in added], "cutting_rounds": rounds,
        "value": vertex_contraction, "required_radius": rho, "decay_rate": decay_rate,
        "vertex_max_spectral_radius": vertex_radius, "vertex_max_contraction": vertex_contraction,
        "lmi_min_eigenvalue": lmi_min, "vertices": len(V), "vertex_labels": labels,
        "vertex_delays_s": [float(p.delay) for p in vertices],
        "whole_periods_padded": L,
        "remainder_as": remainder_as,
        "blocks": [{"states": [names[j] for j in blk.states], "inputs": [VIRTUAL[j] for j in blk.inputs],
                    "remainder_delta": deltas[b], "remainder_delta_in_lmi": lmi_deltas[b], "remainder_worst_plant": worst[b], **info[b]}
                   for b, blk in enumerate(blocks)],
        "remainder_plants": len(R),
        "remainder_max_contraction": max((c for c, _ in at_remainder), default=None),
        "remainder_max_spectral_radius": max((r for _, r in at_remainder), default=None),
        "input_limits": input_limits, "peak_command_over_ellipsoid": peak,
        "contained_perturbations": [dict(p) for p in perturbations] if input_limits else [],
        "lyapunov_state": names, **lyapunov_fields,
        "lyapunov_units": "V = z^T P z with z in SI: body states, lag and commands in the virtual controls' rad",
        "proved": proved,
        "measured": "that the declared box lies in that hull: the vertices span the dominant parameters and the "
                    "delay nodes only; the other parameters are covered by the remainder plants (their one-at-a-time "
                    "ends and drawn plants) as far as they reach, not for the whole box; the maps are "
                    "linearizations at each plant's own trim",
        "sampled": "large perturbations, saturation and the trim offsets between the plants: the campaign",
        "design_model": "one-wingbeat maps of the FMU at the vertices of the declared box and several delays "
                        "(pyfmu.polytope)",
        "input_time_constant": nominal.input_time_constant,
        **({"family": family_info} if family_info else {}),
    }
    return StateFeedback(design="robust", states=nominal.states, virtual=VIRTUAL, inputs=nominal.inputs,
                         mixer=mixer_matrix(nominal.inputs), K=K, F_internal=F_int, G_internal=G_int,
                         H_internal=np.zeros((L * m, n)), sample_time=T, delay=nominal.delay,
                         trim_inputs=dict(nominal.trim_inputs), trim_states=dict(nominal.trim_states),
                         certificate=certificate, virtual_limits=v_scale.copy() if input_limits else None)
