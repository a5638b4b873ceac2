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
uncertainty.  Instead the design is solved at the vertices and every remainder plant is
checked: under the gain, it must have a Lyapunov ellipsoid of its own at the rate
(``plant_ellipsoid``: an LMI in X alone, with the commands within their ranges on it and the
perturbations inside).  A plant without one is added to the block's constraint points (the
CUTTING_PLANTS with the least margin per round, up to CUTTING_ROUNDS rounds, per block: a plant
that only the lateral block misses does not enlarge the longitudinal one).  The decay rate, unless
given, starts at RATE_FRACTION of DEFAULT_DECAY_RATE and is halved until every block holds it
with all its remainder plants, the cheapest block first.  (The vertices' own ellipsoids, or
their interpolant's, are no certificate for most remainder plants of Drosophila's family, even
next to the nominal: the map is not linear in the roll inertia between the two ends of its
range; and the unsteady terms, the low hinge and the drawn plants lie far outside the vertices'
hull, so the design holds a slow decay, docs/design.md.)

A Lyapunov function per vertex (``lyapunov="vertex"``, the default; ``_Block``): X_j at each
point and a common slack G in place of X in M_j = F_j G + G_j L (de Oliveira, Bernussou &
Geromel 1999, Systems & Control Letters 37:261-265), K = -L G^-1.  Affine in (F_j, G_j, X_j), the
LMIs hold on the convex hull with X(a) = sum a_j X_j: each plant of the hull that does not change
with time (the parameters and the delay are constants of a plant) decays at the rate in its own
ellipsoid, where its commands stay within their ranges and the perturbations are inside.  Far
less conservative than one X: for Drosophila's default vertices the longitudinal block, which has
no common Lyapunov function at all within the input limits, held 12.5/s in the earlier
bisection's measurement (docs/design.md).

What is proved and what is measured.  Proved (checked on the numbers after the solve, on the
full model with the entries that couple the blocks): V decays at the rate on the vertices'
convex hull, each plant of it in its own ellipsoid (one Lyapunov function: the contraction
|P^1/2 A P^-1/2| is convex in the closed-loop map A); each remainder plant not among a block's
constraint points decays at the rate in a Lyapunov ellipsoid of its own, at that plant alone.  Measured, not proved: that the plants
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
from .lmitools import CLARABEL_1E7, decoupled_blocks, solve, spectral_radius, sqrtm_psd, sym
from .lqr import DesignError, bryson_weights
from .mixer import VIRTUAL, mixer_matrix
from .plant import DiscretePlant
from .scaled import scaled_discrete_model

DEFAULT_DECAY_RATE = 20.0  # [1/s] the most the bisection asks for
RATE_FRACTION = 0.9        # the first rate tried: this fraction of DEFAULT_DECAY_RATE
LEAST_DECAY_RATE = 0.05    # [1/s] the halving of the rate stops below this (DesignError)
CUTTING_ROUNDS = 2         # rounds of remainder plants added as constraint points, per block and rate
CUTTING_PLANTS = 4         # plants added per round: those with the least margin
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
            # X >= t I follows from the pole LMI's first block (rho X >= t I); a cap on the trace
            # (a linear row, not another PSD cone) keeps the margin maximization bounded
            return [cp.trace(X) <= MARGIN_CAP * nb]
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
            self.contain = [sym(cp.bmat([[np.ones((1, 1)), z[None, :]], [z[:, None], self.Xs[0]]]))
                            >> t * np.eye(nb + 1) for z in contain]
        else:
            # one cone per point for all the inputs: [[U, W], [W^T, S + S^T - X_j]] >= 0 with
            # diag(U) <= 1 holds iff every row r has W_r (S + S^T - X_j)^-1 W_r^T <= 1; and
            # [[1, z^T], [z, X]] >= 0 iff X - z z^T >= 0.  Fewer and smaller cones: Clarabel's cost
            # is in the dense KKT blocks of the cones (Drosophila's blocks: 2.5x and 1.9x faster)
            self.limits = []
            if limits:
                for X in self.Xs:
                    U = cp.Variable((mb, mb), symmetric=True)
                    self.limits += [sym(cp.bmat([[U, W], [W.T, S + S.T - X]])) >> t * np.eye(nb + mb),
                                    cp.diag(U) <= 1.0]
            self.contain = [sym(X - np.outer(z, z)) >> t * I for X in self.Xs for z in contain]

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


def _solve_block(blk, points, n, m, delta, rho, input_limits, contain, solver=None, lyapunov="common"):
    """The block's LMIs at the points, solved at the radius rho: (the _Block, the solver's name or
    None when they do not hold)."""
    pb = _block_problem(blk, points, n, m, delta, rho, input_limits, contain, lyapunov)
    return pb, pb.solve(solver=solver)


def _why_not(pb, rho, what, npoints, delta, input_limits, solver, label, maps=None) -> str:
    """The message of a DesignError for the block whose LMIs do not hold: which of them fails
    (maps: the vertex maps' labels, named when the decay itself fails)."""
    if pb.solve(("pole",), solver) is None:
        return (f"robust: the decay rate (|z| < {rho:.4f}) cannot be held with {what} over the {npoints} maps "
                f"and the remainder {delta:.3g} of block {label}" + (f" (the maps: {'; '.join(maps)})" if maps else ""))
    if input_limits and pb.solve(("pole", "limits"), solver) is None:
        return f"robust: the decay rate (|z| < {rho:.4f}) over the maps cannot be held within the input limits (block {label})"
    return f"robust: the perturbations cannot be held without saturation over the maps (block {label})"


class _PlantEllipsoid:
    """The LMI of ``plant_ellipsoid`` for one block's size, compiled once (cvxpy parameters: the
    closed loop A, rho and K_r^T K_r), solved for plant after plant."""

    def __init__(self, nb: int, mb: int, contain, input_limits: bool):
        import cvxpy as cp
        # rho^2 X - A X A^T, with vec(A X A^T) = (A kron A) vec(X): an nb x nb cone, a quarter of the
        # rows of [[rho X, A X], [X A^T, rho X]] (Clarabel's time is in its cones' dense blocks)
        self.AA, self.rho2 = cp.Parameter((nb * nb, nb * nb)), cp.Parameter(nonneg=True)
        self.KK = [cp.Parameter((nb, nb), PSD=True) for _ in range(mb)] if input_limits else []
        self.X, self.t = cp.Variable((nb, nb), symmetric=True), cp.Variable()
        X, t = self.X, self.t
        AXA = cp.reshape(self.AA @ cp.vec(X, order="F"), (nb, nb), order="F")
        cons = [sym(self.rho2 * X - AXA) >> t * np.eye(nb), X >> t * np.eye(nb),   # X > 0 is no longer implied
                cp.trace(X) <= MARGIN_CAP * nb, t <= 1.0]
        cons += [cp.trace(KK @ X) <= 1.0 for KK in self.KK]          # K_r X K_r^T = <K_r^T K_r, X>
        cons += [sym(X - np.outer(z, z)) >> t * np.eye(nb) for z in contain]
        self.problem = cp.Problem(cp.Maximize(t), cons)

    def __call__(self, A, K, rho, solver=None):
        """(X or None, the margin t) for the closed loop A under the gain K at the radius rho."""
        self.AA.value, self.rho2.value = np.kron(A, A), rho * rho
        for r, KK in enumerate(self.KK):
            KK.value = np.outer(K[r], K[r])
        ok = lambda: self.t.value is not None and self.t.value >= FEASIBLE_MARGIN   # noqa: E731
        used = solve(self.problem, solver, options=CLARABEL_1E7, fallback=False, accept_inaccurate=ok)
        t = float(self.t.value) if self.t.value is not None else -math.inf
        return (sym(self.X.value) if used is not None and ok() else None), t


def plant_ellipsoid(A, K, rho, contain, input_limits, solver=None):
    """A Lyapunov ellipsoid of its own for the closed loop A = F - G K of one plant (scaled, on a
    block's states), K fixed: X > 0 with A X A^T < rho^2 X (V = z^T X^-1 z falls by rho^2 every
    period), K_r X K_r^T <= 1 for every command r (with input_limits: on the ellipsoid every
    command within its range) and X >= z z^T for the perturbations z (contained); by the margin t
    of rho^2 X - A X A^T >= t I, X >= t I and X - z z^T >= t I.  X, or None when there is none (a margin
    below FEASIBLE_MARGIN)."""
    return _PlantEllipsoid(A.shape[0], K.shape[0], contain, input_limits)(A, K, rho, solver)[0]


def remainder_ellipsoids(pb, blk, remainder, rho, contain, input_limits, solver=None, skip=()) -> dict:
    """For the solved _Block pb: each remainder plant's own Lyapunov ellipsoid on the block's
    states (``plant_ellipsoid``) under the block's gain, {k: (X or None, margin)}, except the
    plants in skip.  Any ellipsoid will do for a plant alone; the vertices' X_j, or their
    interpolant's X(w), are one choice among them and for Drosophila's family fail even at plants
    next to the nominal (the map is not linear in the roll inertia between its two ends).  A plant
    whose closed loop has a spectral radius >= rho has none (Lyapunov), without a solve."""
    s, i = pb.states, blk.inputs
    K = np.zeros((len(i), len(s)))
    K[:, :pb.nfree] = pb.gain()
    check = _PlantEllipsoid(len(s), len(i), contain, input_limits)
    out = {}
    for k, ((F, G), _) in enumerate(remainder):
        if k in skip:
            continue
        A = F[np.ix_(s, s)] - G[np.ix_(s, i)] @ K
        radius = spectral_radius(A)
        out[k] = (None, rho - radius) if radius >= rho else check(A, K, rho, solver)
    return out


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
                    remainder_as: str = "points", lyapunov: str = "vertex", remainder_labels=None,
                    progress=None) -> StateFeedback:
    """State feedback with a Lyapunov function per vertex map (or one for all) over the vertex
    maps (``DiscretePlant``s at one sample time, any delays) and the remainder (module docstring).

    nominal      the plant whose trim and delay the controller file carries (the plant ``verify``
                 flies by default)
    remainder    [(DiscretePlant, {vertex index: weight})]: plants whose distance to their
                 interpolant (the weights, convex, over the vertices) sets each block's delta
    decay_rate   [1/s]: rho = exp(-decay_rate T); None: RATE_FRACTION of DEFAULT_DECAY_RATE, halved
                 until every block holds it
    input_limits keep the virtual commands within their ranges on the invariant ellipsoid,
                 which holds the perturbations (SI state deviations)
    remainder_as "points": each remainder plant must have a Lyapunov ellipsoid of its own at the
                 rate under the gain (``plant_ellipsoid``), else it joins the block's constraint
                 points (module docstring); their distance to the interpolants is reported;
                 "ball": each block's largest distance is the delta of the norm-bounded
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
    say = progress or (lambda message: None)
    remainder_names = list(remainder_labels) if remainder_labels is not None else \
        [f"remainder plant {k}" for k in range(len(remainder))]
    if len(remainder_names) != len(remainder):
        raise DesignError(f"robust: {len(remainder_names)} remainder labels for {len(remainder)} remainder plants")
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
    what = "one Lyapunov function" if lyapunov == "common" else "a Lyapunov function per map (common slack)"
    order = sorted(range(len(blocks)), key=lambda b: len(blocks[b].states))    # the cheapest first

    def design_block(b, rate):
        """Block b at this rate: its LMIs at the vertices and at the remainder plants added so far;
        a remainder plant without a Lyapunov ellipsoid of its own under the gain is added (the
        CUTTING_PLANTS with the least margin, up to CUTTING_ROUNDS rounds).  ((rate, _Block,
        solver, added, {k: (X, margin)}), None), or (None, the vertex-only _Block when its LMIs do not
        hold, else None)."""
        r_b = math.exp(-rate * T)
        added = []
        for round_ in range(CUTTING_ROUNDS + 1):
            pb, used = _solve_block(blocks[b], [*V, *(R[k][0] for k in added)], n, m, lmi_deltas[b], r_b,
                                    input_limits, contain[b], solver, lyapunov)
            say(f"block {label(blocks[b])} at {rate:.3g}/s, {len(V) + len(added)} maps: "
                + ("the LMIs hold" if used else "the LMIs do not hold"))
            if used is None:
                return None, (pb if not added else None)
            if remainder_as != "points":
                return (rate, pb, used, [], {}), None
            ells = remainder_ellipsoids(pb, blocks[b], R, r_b, [z[pb.states] for z in contain[b]], input_limits,
                                        solver, skip=added)
            missing = sorted((t, k) for k, (X, t) in ells.items() if X is None)
            say(f"  {len(ells) - len(missing)} of {len(ells)} remainder plants have an ellipsoid of their own")
            if not missing:
                return (rate, pb, used, added, ells), None
            if round_ == CUTTING_ROUNDS:
                return None, None
            added += [k for _, k in missing[:CUTTING_PLANTS]]
        return None, None

    # the rate: RATE_FRACTION of DEFAULT_DECAY_RATE, halved until every block holds it (the cheapest
    # block first; a block solved at a higher rate is solved again at the lower one)
    searched = decay_rate is None
    rate = RATE_FRACTION * DEFAULT_DECAY_RATE if searched else decay_rate
    solved, tried = [None] * len(blocks), []
    while True:
        stale = [b for b in order if solved[b] is None or solved[b][0] != rate]
        if not stale:
            break
        for b in stale:
            result, vertex_only = design_block(b, rate)
            if result is not None:
                solved[b] = result
                continue
            why = ("its LMIs at the vertices do not hold" if vertex_only is not None else
                   f"remainder plants without a Lyapunov ellipsoid of their own after {CUTTING_ROUNDS} rounds of "
                   f"{CUTTING_PLANTS} added")
            tried.append({"decay_rate": rate, "block": label(blocks[b]), "outcome": why})
            if not searched or rate / 2 < LEAST_DECAY_RATE:
                if vertex_only is not None:
                    raise DesignError(_why_not(vertex_only, math.exp(-rate * T), what, len(V), lmi_deltas[b],
                                               input_limits, solver, label(blocks[b]), labels))
                raise DesignError(f"robust: at {rate:.3g}/s block {label(blocks[b])} has {why}"
                                  + ("" if searched else " (the given decay rate)"))
            rate /= 2
            break
    decay_rate = rate
    rho = math.exp(-decay_rate * T)
    # the constraint points: the vertices and every remainder plant added to some block; in a block
    # it was not added to, a plant's X is its own ellipsoid there
    union = sorted({k for b in range(len(blocks)) for k in solved[b][3]})
    points = [*V, *(R[k][0] for k in union)]
    K_s, S = np.zeros((m, N)), np.zeros((N, N))
    Xs = [np.zeros((N, N)) for _ in points]
    lmi_pairs, info = [], []            # (point, block) where the point is one of the block's LMIs
    for b, blk in enumerate(blocks):
        _, pb, used, added, ells = solved[b]
        sb = pb.states
        for p in range(len(points)):
            if p < len(V):
                j = p
            else:
                k = union[p - len(V)]
                j = len(V) + added.index(k) if k in added else None
            Xs[p][np.ix_(sb, sb)] = pb.Xs[j].value if j is not None else ells[k][0]
            if j is not None:
                lmi_pairs.append((p, b))
        S[np.ix_(sb, sb)] = pb.slack.value
        K_s[np.ix_(blk.inputs, sb[:pb.nfree])] = pb.gain()
        info.append({"solver": used, "margin": float(pb.t.value),
                     "eps": float(pb.eps.value) if pb.eps is not None else 0.0,
                     "added_remainder_plants": [remainder_names[k] for k in added]})

    # the certificate, on the numbers
    lmi_min = min(lmi_eigenvalue(*points[p], K_s, Xs[p], S, info[b]["eps"], lmi_deltas[b], rho, blocks[b].states,
                                 blocks[b].inputs) for p, b in lmi_pairs)
    # on the full model at the vertices (an added plant's X is its own ellipsoid in the other blocks)
    lmi_full = min(lmi_eigenvalue(F, G, K_s, X, S, 0.0, 0.0, rho, list(range(N)), list(range(m)))
                   for (F, G), X in zip(V, Xs)) if remainder_as == "points" else None

    def at(F, G, X):                # (contraction in X, spectral radius) of the closed loop
        A = F - G @ K_s
        return contraction(A, X), spectral_radius(A)
    at_points = [at(F, G, X) for (F, G), X in zip(points, Xs)]
    at_vertices = at_points[:len(V)]
    # the other remainder plants: each in its own ellipsoids (block-diagonal), on the full model
    own = []
    if remainder_as == "points":
        for k in range(len(R)):
            if k in union:
                continue
            Xk = np.zeros((N, N))
            for b in range(len(blocks)):
                st = solved[b][1].states
                Xk[np.ix_(st, st)] = solved[b][4][k][0]
            own.append(Xk)
        at_remainder = [at(*R[k][0], Xk) for k, Xk in zip([k for k in range(len(R)) if k not in union], own)]
    else:
        at_remainder = [at(F, G, Xs[0]) for (F, G), _ in R]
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
    if at_remainder and max(max(c, r) for c, r in at_remainder) >= rho:
        failures.append(f"at the remainder plants (full model) contraction {max(c for c, _ in at_remainder):.5f} "
                        f"against rho {rho:.5f}")
    if np.any(K_s[:, lag]):
        failures.append("the gain reads the command filter's state")
    peak, contained = None, []
    if input_limits:
        peak = float(max(np.sqrt(K_s[r] @ X @ K_s[r]) for r in range(m) for X in [*Xs, *own]))
        for X in [*(Xs[:1] if lyapunov == "common" else Xs), *own]:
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
    point_labels = [*labels, *(remainder_names[k] for k in union)]
    if lyapunov == "common":
        lyapunov_fields = {"lyapunov_matrix": P_si[0].tolist()}
        proved = ("the decay rate with the common Lyapunov function V at every constraint point, on the full "
                  "model (the contraction |P^1/2 (F - G K) P^-1/2| < rho checked on the numbers), hence on their "
                  "convex hull (the contraction is convex in the map); per block by the LMIs at the constraint points"
                  + (", enlarged by the remainder ball (Petersen's lemma)" if remainder_as == "ball" else
                     "; every other remainder plant decays at the rate in a Lyapunov ellipsoid of its own (an LMI "
                     "with the gain fixed), at that plant alone"))
    else:
        lyapunov_fields = {"lyapunov_matrices": [P.tolist() for P in P_si], "lyapunov_points": point_labels}
        proved = ("the decay rate on the convex hull of each block's constraint points (the vertices and the "
                  "remainder plants added to that block), each plant of it with a Lyapunov function V = z^T P(a) z of "
                  "its own (P(a)^-1 = sum a_j P_j^-1): the extended LMIs with a common slack, affine in the map, "
                  "checked on the numbers at every constraint point (on the full model at the vertices)" + (", and on that plant's invariant ellipsoid every "
                                                            "command within its range and the perturbations "
                                                            "contained" if input_limits else "")
                  + "; every other remainder plant (and an added one in the blocks it was not added to) decays at "
                  "the rate in a Lyapunov ellipsoid of its own (an LMI with "
                  "the gain fixed; the contraction checked on the numbers)" + (", on which the commands stay within "
                                                                               "their ranges and the perturbations "
                                                                               "inside" if input_limits else "")
                  + ": at that plant alone, not between it and the hull")
    certificate = {
        "closed_loop": ("contraction of the common Lyapunov function" if lyapunov == "common" else
                        "the parameter-dependent Lyapunov function's LMIs") + " at every constraint point (full model)",
        "lyapunov": lyapunov, "lmi_min_eigenvalue_full_model": lmi_full,
        "constraint_points": len(points),
        # the rates tried before the design's (halved from RATE_FRACTION * DEFAULT_DECAY_RATE), and why not
        "decay_rates_refused": tried, "decay_rate_searched": searched,
        "cutting": {"rounds": CUTTING_ROUNDS, "plants_per_round": CUTTING_PLANTS},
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


MAPS_DOMINANT = 1              # the declared parameters whose ends are vertices (the most moving)
MAPS_REMAINDER_SAMPLES = 8     # plants drawn from the declared distributions, as remainder plants


def on_declared_uncertainty(species="drosophila", *, delay_range=None, nominal_delay=None,
                            dominant: int = MAPS_DOMINANT, remainder_samples: int = MAPS_REMAINDER_SAMPLES,
                            seed: int = 0, phases=None, decay_rate: float | None = None, input_limits: bool = True,
                            remainder_as: str = "points", lyapunov: str = "vertex", progress=None) -> StateFeedback:
    """``robust_polytope`` on the family of one-wingbeat maps of the FMU over the species' declared
    uncertainty (``pyfmu.polytope.map_family``: the vertices of the ``dominant`` parameters at the
    delay nodes over delay_range [s], default the species' sensing_delay range; the one-at-a-time
    ends of the other parameters, ``remainder_samples`` plants drawn with ``seed`` and the maps at
    the other sampling ``phases``, default ``pyfmu.polytope.DEFAULT_PHASES``, as remainder plants).
    What ``hoverfmu design robust`` makes by default and the demo flies; minutes for Drosophila.
    progress: callable(str) for each solve's outcome."""
    from pyfmu.polytope import map_family
    fam = map_family(species, dominant=dominant, delay_range=delay_range, nominal_delay=nominal_delay,
                     remainder_samples=remainder_samples, seed=seed,
                     **({} if phases is None else {"phases": tuple(phases)}))
    if progress:
        progress(f"{len(fam.vertices)} vertex maps and {len(fam.remainder)} remainder plants")
    return robust_polytope([v.plant for v in fam.vertices], nominal=fam.nominal.plant,
                           remainder=[(r.plant, r.weights) for r in fam.remainder], decay_rate=decay_rate,
                           input_limits=input_limits, labels=[v.label for v in fam.vertices],
                           family_info=fam.summary(), remainder_as=remainder_as, lyapunov=lyapunov,
                           remainder_labels=[r.label for r in fam.remainder], progress=progress)
