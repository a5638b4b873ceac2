"""A proved decay rate of any discrete controller on a family of one-wingbeat maps: on the convex
hull of its vertex maps and at each of its remainder plants.  Analysis, not synthesis: the gain
is given (any design's file), the Lyapunov functions are found.

Every map of the family is put on one padded state (``design.robust_maps.padded_model``: the body
states, the command filter's state and the commands of the last L periods, Bryson-scaled), and
the controller's law (its ``linear_form``, SI) is closed on it:

    xi = (z, w):   A_j = [[F_j + G_j' D C_y, G_j' C], [B C_y, A_c]],   G_j' = G_j diag(1 / v_scale),

C_y reading the controller's states (SI) from z, w the controller's internal states (scaled for
conditioning by a diagonal similarity, which leaves every statement below unchanged).  A_j is
affine in the map (F_j, G_j), so the closed loop of a convex combination of maps is the same
combination of the A_j.

The decay rate on the hull: the largest rate sigma (rho = exp(-sigma T)) for which there are
X_j > 0 and one slack S with, at every vertex j,

    [[rho X_j, A_j S], [S^T A_j^T, rho (S + S^T - X_j)]] > 0

(de Oliveira, Bernussou & Geromel 1999, Systems & Control Letters 37:261-265).  Since
S + S^T - X_j <= S^T X_j^-1 S, it implies A_j X_j A_j^T < rho^2 X_j; affine in (A_j, X_j), it holds
with X(a) = sum a_j X_j on every convex combination a of the vertices: each plant of the hull
(one that does not change with time) has V = xi^T X(a)^-1 xi falling by rho^2 every period.  The
rate is found by bisection between zero and the slowest vertex's own rate (no Lyapunov function
can prove more than a vertex's spectral radius allows), per decoupled block (``design.lmitools``),
and the LMIs are checked on the numbers on the full closed loops afterwards.

The remainder plants (those of the family that are not vertices) are each proved at their own
rate by their spectral radius (a plant alone that does not change with time has a quadratic
Lyapunov function at any rate slower than its radius says): at that plant alone, not between it
and the hull.

What this proves is the linear sampled loop's decay; unlike ``design.robust_maps``' own
certificate it says nothing of the commands' ranges or of large perturbations (the campaign
samples those, docs/campaign.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from .lmitools import CLARABEL_1E7, decoupled_blocks, solve, spectral_radius, sym
from .lqr import bryson_weights
from .mixer import VIRTUAL
from .robust_maps import BLOCK_TOLERANCE, padded_model

MARGIN_CAP = 1e3          # the trace cap that keeps the margin maximization bounded (as robust_maps)
FEASIBLE_MARGIN = 1e-7    # the least margin t of the LMIs that counts as holding
RATE_TOLERANCE = 0.02     # the bisection stops within this fraction of the slowest vertex's own rate


class HullError(ValueError):
    """The controller and the family do not fit together (states, inputs, sample time)."""


@dataclass(frozen=True)
class HullCertificate:
    """What ``hull_decay_rate`` proved, rates in 1/s (rho = exp(-rate T) per period)."""
    decay_rate: float | None            # on the hull and at every remainder plant; None: not proved stable
    hull_decay_rate: float | None       # on the convex hull of the vertices (the LMIs); None: not proved
    vertex_decay_rate: float            # the slowest vertex's own (spectral radius): the most the hull can have
    remainder_decay_rate: float | None  # the slowest remainder plant's own; None: no remainder plants
    slowest_remainder: str | None       # its label
    vertices: int
    remainder: int
    sample_time: float                  # [s]
    lmi_min_eigenvalue: float | None    # of the LMIs at the hull's rate, on the full closed loops
    blocks: list = field(default_factory=list)   # the decoupled blocks' sizes
    solves: int = 0
    hulls: list = field(default_factory=list)    # with several hulls: [{"vertices": [index], "decay_rate"}]

    def to_dict(self) -> dict:
        return {"decay_rate": self.decay_rate, "hull_decay_rate": self.hull_decay_rate,
                "vertex_decay_rate": self.vertex_decay_rate, "remainder_decay_rate": self.remainder_decay_rate,
                "slowest_remainder": self.slowest_remainder, "vertices": self.vertices, "remainder": self.remainder,
                "sample_time": self.sample_time, "lmi_min_eigenvalue": self.lmi_min_eigenvalue,
                "blocks": list(self.blocks), "solves": self.solves, "hulls": [dict(h) for h in self.hulls]}


def _rate(radius: float, T: float) -> float:
    """[1/s] the decay rate of a spectral radius per period (-inf for 0 is +inf: capped)."""
    return math.inf if radius <= 0 else -math.log(radius) / T


def padded_closed_loop(controller, plant, L: int, x_scale, v_scale) -> np.ndarray:
    """The closed loop xi[k+1] = A xi[k] of the controller's law on the plant's map padded to L
    whole periods of delay (module docstring), xi = (z scaled, w in SI).  The plant imposes its
    own delay (as the campaign's plant does); the controller's internal model is its own."""
    if tuple(controller.inputs) != tuple(plant.inputs):
        extra = [i for i in controller.inputs if i not in plant.inputs]
        missing = [i for i in plant.inputs if i not in controller.inputs]
        raise HullError("hull: the controller's inputs are not the maps' ("
                        + "; ".join([*([f"it also commands {', '.join(extra)}"] if extra else []),
                                     *([f"it does not command {', '.join(missing)}"] if missing else [])]
                                    or ["another order"])
                        + "): the maps are those of the flapping hover, a law made with --model sampled fits them")
    if tuple(controller.virtual) != VIRTUAL:
        raise HullError(f"hull: the controller's virtual controls {', '.join(controller.virtual)} are not "
                        f"{', '.join(VIRTUAL)}")
    unknown = [s for s in controller.states if s not in plant.states]
    if unknown:
        raise HullError(f"hull: the controller measures {', '.join(unknown)}, not states of the map")
    F, G = padded_model(plant, L, x_scale, v_scale)
    idx = [plant.states.index(s) for s in controller.states]
    Cy = np.zeros((len(idx), F.shape[0]))
    Cy[np.arange(len(idx)), idx] = np.asarray(x_scale)[idx]
    Ac, Bc, Cc, Dc = controller.linear_form()
    Gv = G @ np.diag(1 / np.asarray(v_scale))
    return np.block([[F + Gv @ Dc @ Cy, Gv @ Cc], [Bc @ Cy, Ac]])


def _internal_scaling(A, nz: int) -> np.ndarray:
    """A diagonal similarity for the controller's states (the last ones of A): the square root of
    their stationary variance under unit noise on z, when A is stable; ones otherwise.  Only for
    conditioning: the LMIs' feasibility does not change under a similarity."""
    N = A.shape[0]
    d = np.ones(N)
    if N == nz or spectral_radius(A) >= 1:
        return d
    Q = np.zeros((N, N))
    Q[:nz, :nz] = np.eye(nz)
    Y = solve_discrete_lyapunov(A, Q + 1e-9 * np.eye(N))
    s = np.sqrt(np.clip(np.diag(Y)[nz:], 0, None))
    d[nz:] = np.where(s > 1e-6 * max(s.max(), 1e-300), s, 1.0)
    return d


class _HullLMI:
    """The extended LMIs of one block at every vertex at one radius rho, maximizing their margin t
    (cvxpy; built again for each rho, a problem of constants).  At 49 states (a law mixing the
    lateral and longitudinal blocks) and six vertices one solve takes over 20 minutes and about
    10 GB on this machine (docs/design.md, "Cost")."""

    def __init__(self, loops):
        self.loops = loops
        self.t = self.S = None
        self.Xs = []

    def holds(self, rho: float, solver=None) -> bool:
        import cvxpy as cp
        nb = self.loops[0].shape[0]
        self.t, self.S = cp.Variable(), cp.Variable((nb, nb))
        self.Xs = [cp.Variable((nb, nb), symmetric=True) for _ in self.loops]
        cons = [self.t <= 1.0]
        for A, X in zip(self.loops, self.Xs):
            M = A @ self.S
            cons += [sym(cp.bmat([[rho * X, M], [M.T, rho * (self.S + self.S.T - X)]])) >> self.t * np.eye(2 * nb),
                     cp.trace(X) <= MARGIN_CAP * nb]
        problem = cp.Problem(cp.Maximize(self.t), cons)
        ok = lambda: self.t.value is not None and self.t.value >= FEASIBLE_MARGIN   # noqa: E731
        used = solve(problem, solver, options=CLARABEL_1E7, fallback=False, accept_inaccurate=ok)
        return used is not None and ok()

    def values(self):
        return [sym(X.value) for X in self.Xs], np.array(self.S.value)


def lmi_min_eigenvalue(A, X, S, rho) -> float:
    """The least eigenvalue of [[rho X, A S], [S^T A^T, rho (S + S^T - X)]] (on the numbers)."""
    M = A @ S
    return float(np.linalg.eigvalsh(sym(np.block([[rho * X, M], [M.T, rho * (S + S.T - X)]]))).min())


def hull_rate_of_loops(loops, T: float, solver=None, blocks=None) -> tuple[float | None, float | None, int, list]:
    """(rate [1/s] on the convex hull of the closed loops, the LMIs' least eigenvalue there on the
    full loops, solves, the blocks' sizes): bisection per block (``blocks``: lists of state
    indices; default the decoupled ones of sum |A_j|) between rate 0 and the slowest loop's own
    rate; the sizes are those of the blocks the result rests on (one, after the fallback).
    (None, None, n, sizes) when the LMIs do not hold even at rate 0 (the hull is not proved
    stable)."""
    loops = [np.asarray(A, float) for A in loops]
    N = loops[0].shape[0]
    if blocks is None:
        found = decoupled_blocks(sum(np.abs(A) for A in loops), np.zeros((N, 0)), tolerance=BLOCK_TOLERANCE)
        blocks = [list(b.states) for b in found]
    sizes = [len(s) for s in blocks]
    top = min(_rate(spectral_radius(A), T) for A in loops)
    if not top > 0:                          # a vertex is itself unstable: no hull around it is stable
        return None, None, 0, sizes
    solves, rates, sol = 0, [], []
    for s in blocks:
        lmi = _HullLMI([A[np.ix_(s, s)] for A in loops])
        # no block need be proved faster than the slowest loop decays as a whole
        hi = min(_rate(max(spectral_radius(A[np.ix_(s, s)]) for A in loops), T), top, 1e6)
        # fixed before the bisection: a tolerance of the shrinking hi never stops while every rate fails
        tolerance = RATE_TOLERANCE * hi
        lo, best = 0.0, None
        while hi - lo > tolerance:
            mid = 0.5 * (lo + hi)
            solves += 1
            if lmi.holds(math.exp(-mid * T), solver):
                lo, best = mid, lmi.values()
            else:
                hi = mid
        if best is None:                     # nothing above the tolerance: stability at least?
            solves += 1
            if not lmi.holds(1.0, solver):
                return None, None, solves, sizes
            best = lmi.values()
        rates.append(lo)
        sol.append(best)
    rate = min(rates)
    rho = math.exp(-rate * T)
    # on the numbers, on the full loops: X_j and S block-diagonal over the blocks
    Xf = [np.zeros((N, N)) for _ in loops]
    Sf = np.zeros((N, N))
    for s, (Xs, S) in zip(blocks, sol):
        Sf[np.ix_(s, s)] = S
        for j, X in enumerate(Xs):
            Xf[j][np.ix_(s, s)] = X
    least = min(lmi_min_eigenvalue(A, X, Sf, rho) for A, X in zip(loops, Xf))
    if least <= 0 and len(blocks) > 1:       # the blocks' coupling breaks it: the full loops as one block
        r, least, n, sizes = hull_rate_of_loops(loops, T, solver, blocks=[list(range(N))])
        return r, least, solves + n, sizes
    if least <= 0:
        return None, least, solves, sizes
    return rate, least, solves, sizes


def hull_rate_of_groups(loops, T: float, groups, solver=None):
    """(rate [1/s] on the union of the hulls, least LMI eigenvalue, solves, the last hull's block
    sizes, each hull's rate): ``hull_rate_of_loops`` on each group of loops (indices into
    loops), the union's rate the slowest hull's; the first hull not proved ends it (rate None;
    the hulls after it are not tried, None in the list)."""
    rates, least, solves, sizes = [], [], 0, []
    for g in groups:
        r, e, n, sizes = hull_rate_of_loops([loops[i] for i in g], T, solver)
        rates.append(r)
        least.append(e)
        solves += n
        if r is None:
            rates += [None] * (len(groups) - len(rates))
            return None, e, solves, sizes, rates
    return min(rates), min(least), solves, sizes, rates


def hull_decay_rate(controller, vertices, remainder=(), *, remainder_labels=None, solver=None,
                    tolerance=None, ranges=None, hulls=None) -> HullCertificate:
    """The decay rate the controller is proved to hold on the family (module docstring).
    vertices: DiscretePlants (the hull's corners); remainder: DiscretePlants, or (plant, weights)
    pairs as ``pyfmu.polytope`` gives them (the weights are not used), each proved alone.
    hulls: lists of vertex indices, each the corners of a hull of its own (their union is what is
    proved; the hull rate is the slowest one's); default one hull of every vertex."""
    vertices = list(vertices)
    if not vertices:
        raise HullError("hull: no vertex maps")
    groups = [list(range(len(vertices)))] if hulls is None else [list(h) for h in hulls]
    if not groups or any(not g for g in groups) or sorted({i for g in groups for i in g}) != list(range(len(vertices))):
        raise HullError(f"hull: the hulls {groups} must be non-empty and cover the {len(vertices)} vertices")
    rem = [r[0] if isinstance(r, tuple) else r for r in remainder]
    names = list(remainder_labels) if remainder_labels is not None else [f"remainder plant {k}" for k in range(len(rem))]
    if len(names) != len(rem):
        raise HullError(f"hull: {len(names)} remainder labels for {len(rem)} remainder plants")
    T = vertices[0].sample_time
    if not controller.sample_time or abs(controller.sample_time - T) > 1e-9 * T:
        raise HullError(f"hull: the controller's sample time {controller.sample_time} s is not the maps' {T} s")
    for p in [*vertices, *rem]:
        if abs(p.sample_time - T) > 1e-9 * T or tuple(p.states) != tuple(vertices[0].states):
            raise HullError("hull: every map must have the same sample time and states")
    x_scale, v_scale = bryson_weights(vertices[0].states, VIRTUAL, tolerance, ranges)
    L = max(p.whole_periods for p in [*vertices, *rem])
    loops = [padded_closed_loop(controller, p, L, x_scale, v_scale) for p in vertices]
    nz = loops[0].shape[0] - controller.linear_form()[0].shape[0]
    d = _internal_scaling(loops[0], nz)
    loops = [A * d[None, :] / d[:, None] for A in loops]       # D^-1 A D
    vertex_rate = min(_rate(spectral_radius(A), T) for A in loops)
    hull, least, solves, sizes, per_hull = hull_rate_of_groups(loops, T, groups, solver)
    rem_rates = [_rate(spectral_radius(padded_closed_loop(controller, p, L, x_scale, v_scale)), T) for p in rem]
    slowest = int(np.argmin(rem_rates)) if rem_rates else None
    rem_rate = rem_rates[slowest] if rem_rates else None
    if hull is None or (rem_rate is not None and not rem_rate > 0):
        total = None
    else:
        total = min(hull, rem_rate) if rem_rate is not None else hull
    return HullCertificate(decay_rate=total, hull_decay_rate=hull, vertex_decay_rate=vertex_rate,
                           remainder_decay_rate=rem_rate, slowest_remainder=names[slowest] if rem_rates else None,
                           vertices=len(vertices), remainder=len(rem), sample_time=T, lmi_min_eigenvalue=least,
                           blocks=sizes, solves=solves,
                           hulls=[] if hulls is None else [{"vertices": g, "decay_rate": r}
                                                           for g, r in zip(groups, per_hull)])


def on_family(controller, family) -> HullCertificate:
    """``hull_decay_rate`` on a ``pyfmu.polytope.MapFamily`` (its vertex maps; its remainder
    plants, labelled)."""
    return hull_decay_rate(controller, [v.plant for v in family.vertices], [r.plant for r in family.remainder],
                           remainder_labels=[r.label for r in family.remainder])


def delay_segments(plants) -> list[list[int]]:
    """The indices of the plants at each two adjacent delay nodes (the plants' own delays): the
    corners of one delay segment each; one group when they share one delay."""
    nodes = sorted({round(p.delay, 12) for p in plants})
    if len(nodes) == 1:
        return [list(range(len(plants)))]
    return [[i for i, p in enumerate(plants) if round(p.delay, 12) in (a, b)] for a, b in zip(nodes[:-1], nodes[1:])]


def on_declared_maps(controller, maps, *, per_delay_segment: bool = True) -> HullCertificate:
    """``hull_decay_rate`` on the maps a delay-range LQR was made on (``design.lqr_delays.DeclaredMaps``):
    the hulls of its vertex maps, and each of its other maps (the nominal plant's delay nodes and
    sampling phases, the drawn plants) and check maps alone.  per_delay_segment: one hull per two
    adjacent delay nodes (``delay_segments``: the parameter box's corners at both), which covers
    the maps between those nodes, not the combinations of far-apart delays the hull of every
    vertex also holds (on lqr --delay-range's own family the LMIs prove the segments and not that
    hull, docs/design.md)."""
    vertex = set(maps.vertex)
    if not vertex:
        raise HullError("hull: the design's maps have no vertex maps (made without its family)")
    rest = [(p, lab) for i, (p, lab) in enumerate(zip(maps.plants, maps.labels)) if i not in vertex]
    rest += list(zip(maps.check, (f"{lab} (check)" for lab in maps.check_labels)))
    corners = [maps.plants[i] for i in maps.vertex]
    return hull_decay_rate(controller, corners, [p for p, _ in rest], remainder_labels=[lab for _, lab in rest],
                           hulls=delay_segments(corners) if per_delay_segment else None)


def robust_family(species="drosophila"):
    """The family ``hoverfmu design robust`` is made on by default (``design.robust_maps``'
    MAPS_DOMINANT, MAPS_REMAINDER_SAMPLES, seed 0): the same maps, so that a design's proved rate
    here and the robust design's certified rate speak of the same hull."""
    from pyfmu.polytope import map_family
    from .robust_maps import MAPS_DOMINANT, MAPS_REMAINDER_SAMPLES
    return map_family(species, dominant=MAPS_DOMINANT, remainder_samples=MAPS_REMAINDER_SAMPLES, seed=0)
