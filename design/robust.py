"""Robust pole placement: one state feedback and one Lyapunov function for the whole box of
uncertain stability derivatives, by LMI on the scaled discrete design model (``design.scaled``).

Uncertainty.  The aerodynamic entries of A, the columns of u, v, w, p, q, r in the rows of u, v,
w, p, q, r (not the kinematic or gravity entries, which are exact), and optionally the control
effectiveness B, are each off by up to +-20%.  One delta per derivative would give 2^13
vertices for the 13 nonzero derivatives of A alone; the derivatives are grouped by the aerodynamic mechanism that makes them, each group
scaled by its own delta_i in [-0.2, 0.2], so that A(delta) = A + sum_i delta_i A_i and
B(delta) = (1 + delta_B) B are affine in delta with 2^4 = 16 vertices:

    translational damping   X_u, Y_v, Z_w (the force rows by the velocity columns): the flapping
                            counter-force, the drag of the wings' stroke-averaged airspeed change;
    rotational damping      L_p, M_q, N_r and L_r, N_p (moment rows by rate columns): the flapping
                            counter-torque; L_r and N_p are the same torques mixed by the product
                            of inertia Ixz, so they move with them;
    speed-rate coupling     M_u, L_v, N_v (moment rows by velocity columns: the counter-force
                            acting through the hinge height above the CG, the mechanism of the
                            pendulum-like instability) and X_q, Y_p (force rows by rate columns);
    control effectiveness   all of B: one blade-element force model makes every control
                            derivative, so their common error is a common factor.

Each group is one modelling error (the quasi-steady coefficients of a mechanism, or the
estimated hinge height); deltas of different groups are independent, which also covers the
case where they are correlated (the diagonal of the box).  Per block of the decoupled model
(``design.lmitools``) only the groups that act on it count: (x, u, theta, q) and the lateral
block see all four, heave (z, w) only translational damping and control effectiveness.

LMI.  Find X > 0 and W with, at every constraint point j,

    [[rho X, F_j X + G_j W], [(F_j X + G_j W)^T, rho X]] > 0,       rho = exp(-decay_rate T),

and K = -W X^-1 (the law v = -K z).  By Schur this is (F_j - G_j K)^T P (F_j - G_j K) < rho^2 P,
P = X^-1: V(z) = z^T P z falls at least by rho^2 every period for the model at point j and,
the LMI being affine in (F_j, G_j), for every convex combination of them, even if the model
jumps between them from one period to the next.  With input_limits, also
[[1, W_i], [W_i^T, X]] >= 0 and [[1, z_p^T], [z_p, X]] >= 0, as in ``design.lmi``: E = {V <= 1}
is invariant for all those models, contains the listed perturbations, and on it every virtual
control stays within its range.

The discrete family is not the polytope.  The vertices of the delta box bound the continuous
A(delta), B(delta), but F(delta) = e^{A(delta) T} (with the hold, the delay and the lag) is
not affine in delta: its curvature along each delta_i takes it outside the convex hull of the
vertex models (to second order in delta_i T |A_i|).  So the constraint points are the vertices,
the centre and the centres of the faces (delta_i = +-0.2, the others 0) of each block's box,
and afterwards the common Lyapunov function is checked on a dense random sample of delta in the
box (default 2000 points, the full model): its contraction |P^1/2 (F - G K) P^-1/2|_2, which
must stay below rho, and the spectral radius.  A sampled point that violates it is added to the
constraint points and the design repeated (up to three rounds).  What is guaranteed: the decay
rate with the common Lyapunov function at the constraint points and their convex hull (by the
LMIs, checked on the numbers); on the rest of the box it is checked at the sample points, not
proved.

Measured plant changes (``changes``: e.g. the unsteady terms' derivative change at the nominal
gains and at each corner of their declared ranges, measured on the FMU) extend the polytope: the
models A + sum delta_i A_i + sum_c lambda_c dA_c with delta in the box and lambda in the simplex
(lambda_c >= 0, sum <= 1), whose constraint points are the box's points and each of them shifted
by each change.  The changes are the measured vertices; gain values between the corners are
covered only as far as their change lies in the hull (not proved: sampled, ``design.unsteady_check``).

The margin t of the LMIs (X >= t I, X <= 1e3 I, each LMI >= t I) is maximized at the given
decay rate; ``robust_decay_rate`` finds the largest rate by bisection.  A result counts only
with solver status optimal and the certificate checked on the numbers: the LMI eigenvalues and
the spectral radius at every constraint point, the contraction and the spectral radius on the
sample, with input limits the peak command over E and the containment.  An infeasible
specification raises DesignError naming the constraint.
"""
from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from .controller import StateFeedback
from .lmi import DEFAULT_PERTURBATIONS
from .lmitools import CLARABEL_1E7, COUPLING_TOLERANCE, Block, coupling_gain, decoupled_blocks, solve, sqrtm_psd, sym
from .lqr import DesignError, bryson_weights
from .mixer import VIRTUAL
from .plant import Plant
from .scaled import ScaledModel, scaled_model, to_state_feedback

# group name -> ((row states, column states), ...): the entries of A it scales
DERIVATIVE_GROUPS = {
    "translational damping": ((("u", "v", "w"), ("u", "v", "w")),),
    "rotational damping": ((("p", "q", "r"), ("p", "q", "r")),),
    "speed-rate coupling": ((("p", "q", "r"), ("u", "v", "w")), (("u", "v", "w"), ("p", "q", "r"))),
}
CONTROL_GROUP = "control effectiveness"
DEFAULT_UNCERTAINTY = 0.2
DEFAULT_DECAY_RATE = 20.0
MARGIN_CAP = 1e3          # X <= MARGIN_CAP I (scaled units)
FEASIBLE_MARGIN = 1e-6    # a margin t below this counts as infeasible
CUTTING_ROUNDS = 3
SOLVER_OPTIONS = CLARABEL_1E7          # the certificate is checked on the numbers anyway


@dataclasses.dataclass
class _Setup:
    plant: Plant
    sample_time: float
    delay: float
    x_scale: np.ndarray
    v_scale: np.ndarray
    names: list[str]
    directions: list[tuple[np.ndarray, np.ndarray]]   # (dA, dB) per group, SI
    uncertainty: float
    nominal: ScaledModel
    blocks: list[Block]
    relevant: list[list[int]]                          # per block: the groups acting on it
    n_box: int = 0                                     # directions 0..n_box-1: the box; the rest: measured changes
    cache: dict = dataclasses.field(default_factory=dict)

    def model(self, delta) -> ScaledModel:
        key = tuple(np.round(np.asarray(delta, float), 15))
        if key not in self.cache:
            A = self.plant.A + sum(d * dA for d, (dA, _) in zip(key, self.directions))
            B = self.plant.B + sum(d * dB for d, (_, dB) in zip(key, self.directions))
            self.cache[key] = scaled_model(dataclasses.replace(self.plant, A=A, B=B), self.sample_time,
                                           self.delay, self.x_scale, self.v_scale)
        return self.cache[key]

    def block_label(self, b: int) -> str:
        groups = ", ".join(self.names[i] for i in self.relevant[b]) or "none"
        return f"block {self.blocks[b].label(self.plant.states)} (groups: {groups})"


def uncertainty_directions(plant: Plant, groups=None, control: bool = True):
    """[(name, dA, dB)]: A(delta) = A + sum delta_i dA_i, B(delta) = B + sum delta_i dB_i, the
    groups' entries of A (their nominal values), and all of B for control effectiveness."""
    groups = DERIVATIVE_GROUPS if groups is None else groups
    out, used = [], np.zeros_like(plant.A, bool)
    for name, blocks in groups.items():
        dA = np.zeros_like(plant.A)
        for rows, cols in blocks:
            unknown = [s for s in (*rows, *cols) if s not in plant.states]
            if unknown:
                raise DesignError(f"robust: group '{name}' names {', '.join(unknown)}, not plant states")
            idx = np.ix_(plant.index(rows), plant.index(cols))
            if np.any(used[idx]):
                raise DesignError(f"robust: group '{name}' scales entries of A that another group scales too")
            used[idx] = True
            dA[idx] = plant.A[idx]
        out.append((name, dA, np.zeros_like(plant.B)))
    if control:
        out.append((CONTROL_GROUP, np.zeros_like(plant.A), plant.B.copy()))
    if not out:
        raise DesignError("robust: no uncertainty groups")
    return out


def _setup(plant, sample_time, delay, uncertainty, groups, control, tolerance, ranges, changes=()) -> _Setup:
    if not 0.0 < uncertainty < 1.0:
        raise DesignError(f"robust: uncertainty = {uncertainty} must be in (0, 1) (a fraction, 0.2 for +-20%)")
    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL, tolerance, ranges)
    dirs = uncertainty_directions(plant, groups, control)
    n_box = len(dirs)
    for label, dA, dB in changes:
        dA, dB = np.asarray(dA, float), np.asarray(dB, float)
        if dA.shape != plant.A.shape or dB.shape != plant.B.shape or not (np.all(np.isfinite(dA))
                                                                           and np.all(np.isfinite(dB))):
            raise DesignError(f"robust: the plant change '{label}' must be finite, of the shapes of A and B")
        dirs.append((f"change {label}", dA, dB))
    nominal = scaled_model(plant, sample_time, delay, x_scale, v_scale)
    blocks = decoupled_blocks(nominal.F, nominal.G)
    Sx, Sx_inv, Sv = np.diag(x_scale), np.diag(1 / x_scale), np.diag(v_scale)
    big = max(np.max(np.abs(Sx_inv @ plant.A @ Sx)), np.max(np.abs(Sx_inv @ plant.B @ nominal.mixer @ Sv)))
    relevant = []
    for b in blocks:     # the groups acting on a block, in scaled units and at the blocks' threshold
        body = [i for i in b.states if i < nominal.n]
        rel = []
        for k, (_, dA, dB) in enumerate(dirs):
            here = max(np.max(np.abs((Sx_inv @ dA @ Sx)[np.ix_(body, body)]), initial=0.0),
                       np.max(np.abs((Sx_inv @ dB @ nominal.mixer @ Sv)[np.ix_(body, b.inputs)]), initial=0.0))
            if here > COUPLING_TOLERANCE * big:
                rel.append(k)
        relevant.append(rel)
    return _Setup(plant=plant, sample_time=sample_time, delay=delay, x_scale=x_scale, v_scale=v_scale,
                  names=[d[0] for d in dirs], directions=[(d[1], d[2]) for d in dirs], uncertainty=uncertainty,
                  nominal=nominal, blocks=blocks, relevant=relevant, n_box=n_box)


def _points(setup: _Setup, b: int) -> list[np.ndarray]:
    """Vertices, centre and face centres of the block's box (its groups; the others at 0), and
    with measured plant changes each of those shifted by each change (its coordinate 1)."""
    k, u = len(setup.directions), setup.uncertainty
    rel = [i for i in setup.relevant[b] if i < setup.n_box]
    changes = [i for i in setup.relevant[b] if i >= setup.n_box]
    pts = []
    for signs in itertools.product((-u, u), repeat=len(rel)):
        d = np.zeros(k)
        d[rel] = signs
        pts.append(d)
    pts.append(np.zeros(k))
    for i in rel:
        for s in (-u, u):
            d = np.zeros(k)
            d[i] = s
            pts.append(d)
    shifted = []
    for c in changes:
        for d in pts:
            e = d.copy()
            e[c] = 1.0
            shifted.append(e)
    return pts + shifted


class _BlockProblem:
    """The LMIs of one block at a list of constraint points; rho a cvxpy Parameter."""

    def __init__(self, setup: _Setup, b: int, points, limits: bool, contain: list[np.ndarray], solver):
        import cvxpy as cp
        blk = setup.blocks[b]
        s, i = blk.states, blk.inputs
        n = len(s)
        self.setup, self.b, self.points, self.solver = setup, b, list(points), solver
        self.rho = cp.Parameter(nonneg=True, value=0.9)
        self.X = cp.Variable((n, n), symmetric=True)
        self.W = cp.Variable((len(i), n))
        self.t = cp.Variable()
        X, W, t = self.X, self.W, self.t
        self.base = [X >> t * np.eye(n), X << MARGIN_CAP * np.eye(n), t <= 1.0]
        self.pole = []
        for d in self.points:
            sm = setup.model(d)
            FX = sm.F[np.ix_(s, s)] @ X + sm.G[np.ix_(s, i)] @ W
            L = sym(cp.bmat([[self.rho * X, FX], [FX.T, self.rho * X]]))
            self.pole.append(L >> t * np.eye(2 * n))
        self.limits = [sym(cp.bmat([[np.ones((1, 1)), W[r:r + 1, :]], [W[r:r + 1, :].T, X]])) >> t * np.eye(n + 1)
                       for r in range(len(i))] if limits else []
        self.contain = [sym(cp.bmat([[np.ones((1, 1)), z[None, :]], [z[:, None], X]])) >> t * np.eye(n + 1)
                        for z in contain]

    def solve(self, rho: float, which=("pole", "limits", "contain"), only_centre: bool = False):
        """(solver name, margin, X, W) or None when not feasible with margin FEASIBLE_MARGIN."""
        import cvxpy as cp
        self.rho.value = rho
        cons = list(self.base)
        if "pole" in which:
            centre = [j for j, d in enumerate(self.points) if not np.any(d)]
            cons += [self.pole[j] for j in centre] if only_centre else self.pole
        cons += self.limits if "limits" in which else []
        cons += self.contain if "contain" in which else []
        problem = cp.Problem(cp.Maximize(self.t), cons)
        used = solve(problem, self.solver, options=SOLVER_OPTIONS,
                     fallback=lambda: self.t.value is not None and self.t.value >= FEASIBLE_MARGIN)
        if used is None or self.t.value is None or self.t.value < FEASIBLE_MARGIN:
            return None
        return used, float(self.t.value), self.X.value.copy(), self.W.value.copy()


def _contained(setup: _Setup, b: int, perturbations) -> list[tuple[dict, np.ndarray]]:
    blk, out = setup.blocks[b], []
    for p in perturbations:
        z = np.zeros(setup.nominal.N)
        for name, value in p.items():
            if name not in setup.plant.states:
                raise DesignError(f"robust: perturbation {p} names {name}, not a plant state")
            z[setup.plant.states.index(name)] = value / setup.x_scale[setup.plant.states.index(name)]
        if np.any(z[blk.states]):
            out.append((p, z[blk.states]))
    return out


def robust_decay_rate(plant: Plant, sample_time: float, delay: float = 0.0, uncertainty: float = DEFAULT_UNCERTAINTY,
                      groups=None, control_uncertainty: bool = True, tolerance=None, ranges=None,
                      relative_tolerance: float = 0.02, solver: str | None = None) -> dict:
    """The largest decay rate [1/s] for which the polytope LMIs (vertices, centre, face centres;
    no input limits) are feasible with margin FEASIBLE_MARGIN, by bisection on rho per block to
    relative_tolerance: {"decay_rate": overall (the least of the blocks), "blocks": {label: rate}}.
    The rate is certified at the constraint points only; ``robust_pole_placement`` at a rate
    checks the box."""
    setup = _setup(plant, sample_time, delay, uncertainty, groups, control_uncertainty, tolerance, ranges)
    rates = {}
    for b in range(len(setup.blocks)):
        prob = _BlockProblem(setup, b, _points(setup, b), False, [], solver)
        lo, hi = 0.0, None
        sigma = DEFAULT_DECAY_RATE
        while hi is None:                       # bracket: double until infeasible
            if prob.solve(math.exp(-sigma * sample_time)) is None:
                hi = sigma
            else:
                lo, sigma = sigma, 2 * sigma
                if sigma > 1e4:
                    raise DesignError(f"robust: {setup.block_label(b)} holds decay rates beyond 1e4/s (degenerate)")
        if lo == 0.0 and prob.solve(1.0) is None:
            raise DesignError(f"robust: {setup.block_label(b)} cannot be stabilized over the "
                              f"+-{uncertainty:.0%} polytope with a common Lyapunov function")
        while hi - lo > relative_tolerance * max(lo, 1.0):
            mid = 0.5 * (lo + hi)
            if prob.solve(math.exp(-mid * sample_time)) is None:
                hi = mid
            else:
                lo = mid
        rates[setup.block_label(b)] = lo
    return {"decay_rate": min(rates.values()), "blocks": rates, "uncertainty": uncertainty,
            "groups": list(setup.names)}


def robust_pole_placement(plant: Plant, sample_time: float, delay: float = 0.0,
                          decay_rate: float = DEFAULT_DECAY_RATE, uncertainty: float = DEFAULT_UNCERTAINTY,
                          groups=None, control_uncertainty: bool = True, input_limits: bool = False,
                          perturbations=DEFAULT_PERTURBATIONS, tolerance=None, ranges=None, samples: int = 2000,
                          seed: int = 0, solver: str | None = None, changes=()) -> StateFeedback:
    """State feedback with one Lyapunov function for every model in the uncertainty box (see the
    module docstring), the margin maximized at the decay rate.

    decay_rate [1/s]     every mode of every model at the constraint points decays at least this
                         fast (rho = exp(-decay_rate T)); the box is checked on the sample
    uncertainty          the +- fraction of each group (0.2: +-20%)
    groups               {name: ((row states, column states), ...)}: the entries of A each delta
                         scales (default DERIVATIVE_GROUPS); control_uncertainty adds all of B
    input_limits         also keep every virtual control within its range on the invariant
                         ellipsoid, which contains the perturbations (SI state deviations)
    samples, seed        the random check of the box (uniform, numpy default_rng(seed))
    changes              [(label, dA, dB)]: measured changes of the plant (e.g. the unsteady terms'
                         derivative change at each corner of their gains' ranges,
                         ``pyfmu.analysis.perturbed_averaged_plants``); the polytope is then the
                         box and the box shifted by each change, with their convex hull (the
                         sample draws the changes' weights uniformly from the simplex)
    """
    if not decay_rate >= 0:
        raise DesignError(f"robust: decay_rate = {decay_rate} /s must be >= 0")
    setup = _setup(plant, sample_time, delay, uncertainty, groups, control_uncertainty, tolerance, ranges, changes)
    rho = math.exp(-decay_rate * sample_time)
    N, u = setup.nominal.N, uncertainty
    k = len(setup.directions)
    rng = np.random.default_rng(seed)
    sample = rng.uniform(-u, u, size=(samples, k))
    if k > setup.n_box:     # the changes' weights: uniform on the simplex {0, change_1, ...}
        sample[:, setup.n_box:] = rng.dirichlet(np.ones(k - setup.n_box + 1), size=samples)[:, 1:]
    points = [_points(setup, b) for b in range(len(setup.blocks))]
    contain = [_contained(setup, b, perturbations) if input_limits else [] for b in range(len(setup.blocks))]
    rounds, added = 0, 0
    while True:
        Xs, Ws, margins, used = [], [], [], set()
        for b in range(len(setup.blocks)):
            prob = _BlockProblem(setup, b, points[b], input_limits, [z for _, z in contain[b]], solver)
            res = prob.solve(rho)
            if res is None:
                _diagnose(setup, b, prob, rho, decay_rate, input_limits, contain[b])
            name, t, X, W = res
            used.add(name)
            Xs.append(X)
            Ws.append(W)
            margins.append(t)
        blocks = setup.blocks
        X_full = np.zeros((N, N))
        K_s = np.zeros((setup.nominal.m, N))
        for blk, X, W in zip(blocks, Xs, Ws):
            X_full[np.ix_(blk.states, blk.states)] = X
            K_s[np.ix_(blk.inputs, blk.states)] = -W @ np.linalg.inv(X)
        half = sqrtm_psd(X_full)
        inv_half = np.linalg.inv(half)

        def contraction(sm):
            A_cl = sm.F - sm.G @ K_s
            return float(np.linalg.norm(inv_half @ A_cl @ half, 2)), float(np.max(np.abs(np.linalg.eigvals(A_cl))))

        checked = [contraction(setup.model(d)) for d in sample]
        worst = int(np.argmax([c for c, _ in checked]))
        if checked[worst][0] < rho or rounds == CUTTING_ROUNDS:
            break
        # a sampled model violates the decay of the common Lyapunov function: add the worst
        # violators to the constraint points of the blocks they violate, and design again
        order = np.argsort([-c for c, _ in checked])[:4]
        for j in order:
            if checked[j][0] < rho:
                continue
            d = sample[j]
            for b, blk in enumerate(blocks):
                A_cl = setup.model(d).F - setup.model(d).G @ K_s
                hb = sqrtm_psd(Xs[b])
                cb = np.linalg.norm(np.linalg.inv(hb) @ A_cl[np.ix_(blk.states, blk.states)] @ hb, 2)
                if cb >= rho:
                    proj = np.zeros(k)
                    proj[setup.relevant[b]] = d[setup.relevant[b]]
                    points[b].append(proj)
                    added += 1
        rounds += 1

    # the certificate, on the numbers
    if checked[worst][0] >= rho:
        raise DesignError(f"robust: the decay rate {decay_rate:g}/s holds at the constraint points but the common "
                          f"Lyapunov function does not decay fast enough at a sampled delta = "
                          f"{np.round(sample[worst], 4).tolist()} of the +-{u:.0%} box (contraction "
                          f"{checked[worst][0]:.5f} > rho {rho:.5f}) after {rounds} rounds of added points")
    lmi_min, vertex_radius, vertex_contraction = math.inf, 0.0, 0.0
    for b, blk in enumerate(blocks):
        s = blk.states
        for d in points[b]:
            sm = setup.model(d)
            A_cl = sm.F - sm.G @ K_s
            M = A_cl[np.ix_(s, s)] @ Xs[b]
            L = np.block([[rho * Xs[b], M], [M.T, rho * Xs[b]]])
            lmi_min = min(lmi_min, float(np.linalg.eigvalsh(sym(L)).min()))
            c, r = contraction(sm)
            vertex_radius, vertex_contraction = max(vertex_radius, r), max(vertex_contraction, c)
    nominal_closed = setup.nominal.F - setup.nominal.G @ K_s
    # through this module's np, not lmitools.spectral_radius: tests/test_certificate_faults.py
    # injects eigenvalues there
    nominal_radius = float(np.max(np.abs(np.linalg.eigvals(nominal_closed))))
    sample_radius = max(r for _, r in checked)
    failures = []
    if lmi_min <= 0:
        failures.append(f"LMI min eigenvalue {lmi_min:.2e}")
    if vertex_radius >= rho or vertex_contraction >= rho:
        failures.append(f"at the constraint points spectral radius {vertex_radius:.5f}, contraction "
                        f"{vertex_contraction:.5f} against rho {rho:.5f}")
    if sample_radius >= rho:
        failures.append(f"sampled spectral radius {sample_radius:.5f} against rho {rho:.5f}")
    peak, gammas, contained = None, None, []
    if input_limits:
        peak = float(max(np.sqrt(K_s[r, blk.states] @ Xs[b] @ K_s[r, blk.states])
                         for b, blk in enumerate(blocks) for r in blk.inputs))
        for b in range(len(blocks)):
            for p, z in contain[b]:
                contained.append((p, float(z @ np.linalg.solve(Xs[b], z))))
        # the product of the block ellipsoids is invariant on the full model (with the coupling
        # entries the blocks dropped) if each block's contraction plus its coupling gain <= 1
        gammas = coupling_gain(nominal_closed, None, blocks, Xs)
        if peak > 1 + 1e-6:
            failures.append(f"peak command over the ellipsoid {peak:.4f} of its range")
        if any(v > 1 + 1e-6 for _, v in contained):
            failures.append("a perturbation outside the ellipsoid")
        if any(vertex_contraction + g > 1 for g in gammas):
            failures.append(f"coupling gain {max(gammas):.2e} breaks the invariance of the ellipsoids")
    if failures:
        raise DesignError("robust: certificate fails (" + "; ".join(failures) + ")")
    group_entries = {}
    scaled = np.abs(np.diag(1 / setup.x_scale) @ plant.A @ np.diag(setup.x_scale))
    for name, (dA, dB) in zip(setup.names[:setup.n_box], setup.directions[:setup.n_box]):
        if name == CONTROL_GROUP:
            group_entries[name] = "all of B"
        else:   # the entries it scales, without those that are zero up to the linearization's noise
            big = scaled * (dA != 0)
            group_entries[name] = [f"{plant.states[r]}/{plant.states[c]}" for r, c in zip(*np.nonzero(big))
                                   if big[r, c] > 1e-8 * big.max()]
    return to_state_feedback(setup.nominal, K_s, plant, "robust", sample_time, delay, limit_commands=True, certificate={
        "closed_loop": "spectral radius", "value": nominal_radius, "required_radius": rho, "decay_rate": decay_rate,
        "uncertainty": uncertainty, "groups": group_entries,
        "plant_changes": [n[len("change "):] for n in setup.names[setup.n_box:]],
        "blocks": [{"states": [plant.states[i] for i in blk.states if i < setup.nominal.n],
                    "inputs": [VIRTUAL[i] for i in blk.inputs], "groups": [setup.names[g] for g in setup.relevant[b]],
                    "constraint_points": len(points[b]), "margin": margins[b]} for b, blk in enumerate(blocks)],
        "constraint_points": int(sum(len(p) for p in points)), "added_points": added, "cutting_rounds": rounds,
        "lmi_min_eigenvalue": lmi_min, "margin": min(margins), "solver": "/".join(sorted(used)),
        "constraint_points_max_spectral_radius": vertex_radius,
        "constraint_points_max_contraction": vertex_contraction,
        "sample": {"points": samples, "seed": seed, "distribution": "uniform in the box" + (
                       ", the changes' weights uniform on their simplex" if k > setup.n_box else ""),
                   "max_spectral_radius": sample_radius, "max_contraction": checked[worst][0],
                   "worst_delta": dict(zip(setup.names, sample[worst].tolist()))},
        "guarantee": "decay rate with a common Lyapunov function at the constraint points and their convex hull "
                     "(LMIs); on the rest of the box checked on the sample",
        "input_limits": input_limits, "peak_command_over_ellipsoid": peak,
        "contained_perturbations": [dict(p) for p in perturbations] if input_limits else [],
        "coupling_gain": gammas,
        "input_time_constant": plant.input_time_constant,
        "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in np.linalg.eigvals(nominal_closed)]})


def _diagnose(setup: _Setup, b: int, prob: _BlockProblem, rho: float, decay_rate: float, input_limits: bool,
              contain) -> None:
    """Raise the DesignError that names what makes block b infeasible."""
    u, label = setup.uncertainty, setup.block_label(b)
    if setup.n_box < len(setup.names):
        label += f"; with the {len(setup.names) - setup.n_box} measured plant changes"
    if prob.solve(rho, which=("pole",), only_centre=True) is None:
        raise DesignError(f"robust: the decay rate {decay_rate:g}/s (all eigenvalues inside |z| < {rho:.4f}) cannot "
                          f"be reached by state feedback even on the nominal model ({label})")
    if prob.solve(rho, which=("pole",)) is None:
        raise DesignError(f"robust: the decay rate {decay_rate:g}/s cannot be held over the +-{u:.0%} polytope "
                          f"with a common Lyapunov function ({label})")
    if input_limits and prob.solve(rho, which=("pole", "limits")) is None:
        raise DesignError(f"robust: the decay rate {decay_rate:g}/s cannot be held over the +-{u:.0%} polytope "
                          f"within the input limits ({label})")
    raise DesignError(f"robust: the perturbations {[p for p, _ in contain]} cannot be held without saturation at "
                      f"decay rate {decay_rate:g}/s over the +-{u:.0%} polytope ({label})")
