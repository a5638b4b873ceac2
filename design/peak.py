"""Invariant ellipsoid for a peak-bounded disturbance: state feedback with a guaranteed bound on
the attitude and the velocity, by LMI on the scaled discrete design model (``design.scaled``).

Model.  z[k+1] = F z[k] + G v[k] + Gw w[k], v = -K z, with w = d / bound: each disturbance
channel (the FMU's dist_force_* and dist_torque_* inputs) divided by its bound, held over each
sample period, so that the admissible disturbances are every sequence with |w_i[k]| <= 1.

Invariance (S-procedure, one multiplier per channel).  Let E = {z : z^T P z <= 1}, P = X^-1,
A = F - G K.  If for some alpha in (0, 1) and mu_i >= 0 with sum_i mu_i < alpha

    (A z + Gw w)^T P (A z + Gw w) <= (1 - alpha) z^T P z + sum_i mu_i w_i^2   for all z, w,  (1)

then z in E and |w_i| <= 1 give z[k+1]^T P z[k+1] <= (1 - alpha) + sum_i mu_i < 1: E is
invariant, and from z[0] = 0 (in E) the state stays in E for every admissible disturbance.
(1) is [A Gw]^T P [A Gw] <= diag((1 - alpha) P, diag(mu)), by a Schur complement

    [[(1 - alpha) P, 0, A^T], [0, diag(mu), Gw^T], [A, Gw, X]] >= 0,

and the congruence diag(X, I, I) with W = -K X (so A X = F X + G W) makes it linear in X, W,
mu for a fixed alpha:

    [[(1 - alpha) X, 0, (F X + G W)^T], [0, diag(mu), Gw^T], [F X + G W, Gw, X]] >= 0.

One multiplier per channel covers the box |w_i| <= 1 itself; enclosing the box in the ball
w^T w <= q (mu_i = alpha / q for all i) is the special case, so never better.  The bound: for
a performance output y_j = c_j z (phi, theta, psi, u, v, w divided by their tolerances),
max over E of |c_j z| = sqrt(c_j X c_j^T), so |y_j[k]| <= sqrt(c_j X c_j^T) at every sample,
for every admissible disturbance.  The worst of these (in tolerances) is minimized, together
with the input limits [[1, W_i], [W_i^T, X]] >= 0: on E, |v_i| <= its range, so the linear
closed loop never saturates (as in ``design.lmi``).  alpha is found by a line search (a grid,
then golden-section refinement of the best bracket), per block of the decoupled model
(``design.lmitools``): each block gets its own ellipsoid and alpha, their product is invariant,
which is tighter than one ellipsoid for all.

What is guaranteed: on the linear model, at the sample instants, for disturbances held over
each period.  Between samples, and for a disturbance that varies within the period, the bound
does not speak; nor on the nonlinear flapping model, where ``tests`` measure it.

A result counts only with status optimal and the certificate checked on the numbers, for the
delivered K (``certify_invariance``): (1) in the coordinates where E is the unit ball, its least
eigenvalue positive (the solver's alpha and mu nudged by at most 1e-3 if its tolerance needs it,
and the ellipsoid's level c ~ 1 recomputed from them), the closed-loop spectral radius, the
bounds recomputed from c X, the peak command over E, the coupling entries the blocks dropped
(``lmitools.coupling_gain``), and the exact worst-case peak of each output (the l1 norm of its
impulse response, attained by a bang-bang disturbance), which must not exceed the bound.
"""
from __future__ import annotations

import math

import numpy as np

from .controller import StateFeedback
from .lmitools import CLARABEL_1E7, coupling_gain, decoupled_blocks, solve, spectral_radius, sym
from .lqr import DesignError, bryson_weights, disturbance_scale
from .mixer import VIRTUAL
from .plant import Plant
from .scaled import scaled_model, to_state_feedback

PEAK_OUTPUTS = ("phi", "theta", "psi", "u", "v", "w")
ANGLES = ("phi", "theta", "psi")
LMI_MARGIN = 1e-6          # the invariance LMI >= this times I (scaled units)
LIMIT_MARGIN = 1e-4        # |v_i| <= sqrt(1 - LIMIT_MARGIN) of its range on E: room for the level below
LEVEL_MARGIN = 1e-6        # the certified level is (sum mu / alpha) (1 + this): E maps strictly inside
ALPHA_GRID = tuple(np.geomspace(0.005, 0.5, 7))
GOLDEN_STEPS = 8
TRACE_WEIGHT = 1e-6
SOLVER_OPTIONS = CLARABEL_1E7          # certified on the numbers afterwards (``certify_invariance``)


def certify_invariance(A: np.ndarray, Gw: np.ndarray, X: np.ndarray, alpha: float, mu: np.ndarray):
    """The invariance certificate of the ellipsoid shape X for z+ = A z + Gw w, |w_i| <= 1, on
    the numbers, free of the solver's scale and tolerance: with R = X^1/2 and M = [R^-1 A R, R^-1 Gw],

        N(a, m) = diag((1 - a) I, diag(m)) - M^T M >= 0                                  (1')

    is (1) of the module docstring in the coordinates where E is the unit ball.  The solver's
    (alpha, mu) satisfy it only to its tolerance, so a = alpha (1 - eta), m = mu (1 + eta) +
    eta alpha / q are tried for eta = 0, 1e-10, ..., 1e-3 until the least eigenvalue of N is
    positive.  Then z^T X^-1 z <= c with c = (sum m / a) (1 + LEVEL_MARGIN) is invariant
    (z+^T X^-1 z+ <= (1 - a) c + sum m < c), and the bounds are sqrt(c c_j X c_j^T).  Returns
    (c, a, m, least eigenvalue of N) or None.  With no channel (q = 0), c = 0: from z = 0 the
    state stays 0, and N >= 0 still proves the decay."""
    n, q = X.shape[0], Gw.shape[1]
    e, V = np.linalg.eigh(sym(X))
    if e.min() <= 0:
        return None
    R, Ri = (V * np.sqrt(e)) @ V.T, (V / np.sqrt(e)) @ V.T
    M = np.hstack([Ri @ A @ R, Ri @ Gw])
    Q = sym(M.T @ M)
    for eta in (0.0,) + tuple(10.0 ** k for k in range(-10, -2)):
        a = alpha * (1 - eta)
        m = mu * (1 + eta) + (eta * alpha / q if q else 0.0)
        least = float(np.linalg.eigvalsh(np.diag(np.concatenate([np.full(n, 1 - a), m])) - Q).min())
        if least > 0:
            c = float(m.sum() / a) * (1 + LEVEL_MARGIN) if q else 0.0
            return c, a, m, least
    return None


class _BlockPeak:
    """The LMIs of one block with alpha a cvxpy Parameter."""

    def __init__(self, F, G, Gw, outs, limits, solver):
        import cvxpy as cp
        n, m, q = F.shape[0], G.shape[1], Gw.shape[1]
        self.alpha = cp.Parameter(nonneg=True, value=0.1)
        self.X = X = cp.Variable((n, n), symmetric=True)
        self.W = W = cp.Variable((m, n))
        self.mu = mu = cp.Variable(q, nonneg=True) if q else None
        self.s = s = cp.Variable()
        FX = F @ X + G @ W
        rows = [[(1 - self.alpha) * X] + ([np.zeros((n, q))] if q else []) + [FX.T]]
        if q:
            rows.append([np.zeros((q, n)), cp.diag(mu), Gw.T])
        rows.append([FX] + ([Gw] if q else []) + [X])
        cons = [sym(cp.bmat(rows)) >> LMI_MARGIN * np.eye(2 * n + q), X >> LMI_MARGIN * np.eye(n)]
        if q:
            cons.append(cp.sum(mu) <= self.alpha)
        cons += [X[j, j] <= s for j in outs]
        if not outs:
            cons.append(s == 0)
        if limits:
            cons += [sym(cp.bmat([[np.full((1, 1), 1 - LIMIT_MARGIN), W[r:r + 1, :]], [W[r:r + 1, :].T, X]])) >> 0
                     for r in range(m)]
        # a trace term 1e-6 below the objective keeps the directions the bounds leave free (the
        # positions, the delayed commands) from growing along the central path: Clarabel then
        # ends at status optimal where it would stall inaccurate
        self.problem = cp.Problem(cp.Minimize(s + TRACE_WEIGHT * cp.trace(X) / n), cons)
        self.F, self.G, self.Gw, self.outs, self.solver = F, G, Gw, outs, solver
        self.fallback, self.cache, self.statuses = False, {}, []

    def at(self, alpha: float):
        """The certified solution at this alpha: (worst squared bound c max_j X_jj, solver, X, K,
        (c, a, m, least eigenvalue)), or None if not solved to status optimal or not certified
        on the numbers with the delivered K = -W X^-1."""
        key = round(float(alpha), 12)
        if key not in self.cache:
            self.alpha.value = alpha
            used = solve(self.problem, self.solver, fallback=self.fallback, options=SOLVER_OPTIONS)
            self.statuses.append(self.problem.status)
            res = None
            if used is not None:
                X = self.X.value.copy()
                K = -self.W.value @ np.linalg.inv(X)
                mu = np.zeros(0) if self.mu is None else np.clip(self.mu.value, 0.0, None)
                cert = certify_invariance(self.F - self.G @ K, self.Gw, X, alpha, mu)
                if cert is not None:
                    worst = cert[0] * max((X[j, j] for j in self.outs), default=0.0)
                    res = (worst, used, X, K, cert)
            self.cache[key] = res
        return self.cache[key]

    def line_search(self):
        """The best alpha: a log grid, then golden-section search in the bracket of its best point."""
        grid = list(ALPHA_GRID)
        vals = [self.at(a) for a in grid]
        ok = [j for j, v in enumerate(vals) if v is not None]
        # Clarabel solved none and did not find them all infeasible: again with SCS behind it
        # (a status None: the solver stopped with an error, which is no proof of infeasibility)
        if not ok and self.solver is None and any(not (st or "").startswith("infeasible") for st in self.statuses):
            self.fallback, self.cache = True, {}
            vals = [self.at(a) for a in grid]
            ok = [j for j, v in enumerate(vals) if v is not None]
        if not ok:
            return None, None
        j = min(ok, key=lambda k: vals[k][0])
        lo = grid[j - 1] if j > 0 else grid[0] / 3
        hi = grid[j + 1] if j + 1 < len(grid) else min(0.95, grid[-1] * 1.5)
        g = (math.sqrt(5) - 1) / 2
        a, b = math.log(lo), math.log(hi)
        c, d = b - g * (b - a), a + g * (b - a)

        def f(x):
            v = self.at(math.exp(x))
            return math.inf if v is None else v[0]
        fc, fd = f(c), f(d)
        for _ in range(GOLDEN_STEPS):
            if fc <= fd:
                b, d, fd = d, c, fc
                c = b - g * (b - a)
                fc = f(c)
            else:
                a, c, fc = c, d, fd
                d = a + g * (b - a)
                fd = f(d)
        best = min(self.cache, key=lambda k: math.inf if self.cache[k] is None else self.cache[k][0])
        return best, self.cache[best]


def worst_case_peak(A_cl: np.ndarray, Gw: np.ndarray, C: np.ndarray, tol: float = 1e-13, max_steps: int = 200000):
    """max over |w_i[k]| <= 1 and all k of |C z[k]| from z[0] = 0 for z+ = A_cl z + Gw w: the l1
    norm sum_k sum_i |C A_cl^k Gw|_ji of each output's impulse response (attained by the
    bang-bang disturbance w[K-1-k] = sign(C A^k Gw)), summed until the tail is below tol of it
    (the tail bound uses the decay of |A^k| over the last window)."""
    total = np.zeros(C.shape[0])
    Z = Gw.copy()
    k = 0
    while k < max_steps:
        term = np.abs(C @ Z).sum(axis=1)
        total += term
        Z = A_cl @ Z
        k += 1
        if k % 200 == 0 and np.max(np.abs(Z)) < tol * max(np.max(np.abs(Gw)), 1e-300):
            break
    else:
        raise DesignError("peak: the impulse response does not decay (closed loop not stable?)")
    return total


def peak_bound(plant: Plant, sample_time: float, delay: float = 0.0, disturbance_bound=None,
               outputs=PEAK_OUTPUTS, tolerance=None, ranges=None, input_limits: bool = True,
               solver: str | None = None) -> StateFeedback:
    """State feedback minimizing the guaranteed peak of the outputs under a peak-bounded
    disturbance (see the module docstring).

    disturbance_bound  {disturbance input name: bound [N or N m]}, required (for example
                       ``pyfmu.analysis.disturbance_bound``, measured from the unsteady terms,
                       or ``design.hinf.default_disturbance_bound``): every channel within its
                       bound, held over each sample period
    outputs            the state names bounded; each divided by its tolerance (Bryson's
                       STATE_TOLERANCE, or tolerance={...}), the worst of them minimized
    input_limits       every virtual control within its range on the invariant ellipsoid
    The certificate's "guaranteed_bound" is in SI (rad, m/s); "guaranteed_bound_display" in deg
    and m/s."""
    d_scale = disturbance_scale(plant, disturbance_bound, "peak")
    unknown = [s for s in outputs if s not in plant.states]
    if unknown:
        raise DesignError(f"peak: outputs {', '.join(unknown)} are not plant states")
    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL, tolerance, ranges)
    sm = scaled_model(plant, sample_time, delay, x_scale, v_scale, d_scale)
    F, G, Gw, N = sm.F, sm.G, sm.Gw, sm.N
    out_idx = [plant.states.index(s) for s in outputs]
    blocks = decoupled_blocks(F, G, Gw)

    Xs, Ks, levels, block_info, used = [], [], [], [], set()
    for blk in blocks:
        s, i, d = blk.states, blk.inputs, blk.disturbances
        outs = [j for j, z in enumerate(s) if z in out_idx]
        Fb, Gb, Gwb = F[np.ix_(s, s)], G[np.ix_(s, i)], Gw[np.ix_(s, d)]
        alpha, res = _BlockPeak(Fb, Gb, Gwb, outs, input_limits, solver).line_search()
        label = blk.label(plant.states)
        if res is None:
            if input_limits and _BlockPeak(Fb, Gb, Gwb, outs, False, solver).line_search()[1] is not None:
                raise DesignError(f"peak: the input limits cannot be held on an invariant ellipsoid under the "
                                  f"disturbance bound (block {label}: {', '.join(VIRTUAL[r] for r in i)} within "
                                  f"their ranges against {', '.join(plant.disturbances[c] for c in d)}): the "
                                  "bound is too large for the control ranges")
            raise DesignError(f"peak: no certified invariant ellipsoid for block {label} at any alpha in "
                              f"[{ALPHA_GRID[0]:g}, {ALPHA_GRID[-1]:g}] (no state feedback keeps it bounded)")
        _, name, X, K, (c, a, m, least) = res
        used.add(name)
        Xs.append(X)
        Ks.append(K)
        levels.append(c)
        block_info.append({"states": [plant.states[k] for k in s if k < sm.n], "inputs": [VIRTUAL[k] for k in i],
                           "disturbances": [plant.disturbances[k] for k in d], "alpha": a, "mu": m.tolist(),
                           "level": c, "invariance_min_eigenvalue": least, "solver": name,
                           "worst_bound_in_tolerances": math.sqrt(c * max((X[j, j] for j in outs), default=0.0))})

    # the certificate, on the numbers, for the delivered gain on the full model
    K_s = np.zeros((sm.m, N))
    for blk, K in zip(blocks, Ks):
        K_s[np.ix_(blk.inputs, blk.states)] = K
    A_cl = F - G @ K_s
    radius = spectral_radius(A_cl)
    failures, least_all, peak_cmd, bounds = [], math.inf, 0.0, {}
    for blk, X, info in zip(blocks, Xs, block_info):
        s, d = blk.states, blk.disturbances
        cert = certify_invariance(A_cl[np.ix_(s, s)], Gw[np.ix_(s, d)], X, info["alpha"], np.array(info["mu"]))
        if cert is None or abs(cert[0] - info["level"]) > 1e-12 * max(1.0, info["level"]):
            failures.append(f"the invariance of block {info['states']} does not hold with the delivered gain")
            continue
        least_all = min(least_all, cert[3])
        if np.max(np.abs(np.linalg.eigvals(A_cl[np.ix_(s, s)]))) >= math.sqrt(1 - info["alpha"]):
            failures.append(f"block {info['states']}: spectral radius above sqrt(1 - alpha)")
        for r_in in blk.inputs:
            peak_cmd = max(peak_cmd, float(np.sqrt(info["level"] * (K_s[r_in, s] @ X @ K_s[r_in, s]))))
        for j, z in enumerate(s):
            if z in out_idx:
                bounds[plant.states[z]] = float(math.sqrt(info["level"] * X[j, j]) * x_scale[z])
    if radius >= 1:
        failures.append(f"spectral radius {radius:.5f}")
    if input_limits and peak_cmd > 1:
        failures.append(f"peak command over the ellipsoid {peak_cmd:.6f} of its range")
    # the product of the block ellipsoids (levels c_b) is invariant on the full model with the
    # coupling entries the blocks dropped: sqrt((1 - a) c + sum m) + sum_c sqrt(c_c) gamma_bc <= sqrt(c_b)
    gammas = coupling_gain(A_cl, Gw, blocks, Xs)
    scale = math.sqrt(max(levels + [1.0]))
    for info, g in zip(block_info, gammas):
        if info["level"] > 0 and math.sqrt((1 - info["alpha"]) * info["level"] + sum(info["mu"])) + scale * g \
                > math.sqrt(info["level"]):
            failures.append(f"coupling gain {g:.2e} breaks the invariance of block {info['states']}")
    if failures:
        raise DesignError("peak: certificate fails (" + "; ".join(failures) + ")")
    C = np.eye(N)[out_idx]
    exact = worst_case_peak(A_cl, Gw, C) * x_scale[out_idx]
    for name, e in zip(outputs, exact):
        if e > bounds[name] * (1 + 1e-9):
            failures.append(f"the exact worst-case peak of {name}, {e:.4g}, exceeds its bound {bounds[name]:.4g}")
    if failures:
        raise DesignError("peak: certificate fails (" + "; ".join(failures) + ")")

    def shown(name, value):
        return math.degrees(value) if name in ANGLES else value
    units = {s: ("rad" if s in ANGLES else "m/s" if s in ("u", "v", "w") else "SI") for s in outputs}
    return to_state_feedback(sm, K_s, plant, "peak", sample_time, delay, limit_commands=True, certificate={
        "closed_loop": "spectral radius", "value": radius, "invariance_min_eigenvalue": least_all,
        "guaranteed_bound": {s: bounds[s] for s in outputs}, "guaranteed_bound_units": units,
        "guaranteed_bound_display": {s: shown(s, bounds[s]) for s in outputs},
        "display_units": {s: ("deg" if s in ANGLES else units[s]) for s in outputs},
        "worst_case_peak": dict(zip(outputs, exact.tolist())),
        "worst_case_over_bound": {s: float(e / bounds[s]) for s, e in zip(outputs, exact)},
        "disturbance_bound": dict(zip(plant.disturbances, d_scale.tolist())),
        "s_procedure": "one multiplier per channel: (Az+Gw w)'P(Az+Gw w) <= (1-alpha) z'Pz + sum mu_i w_i^2, "
                       "sum mu_i < alpha",
        "guarantee": "from z = 0, at every sample instant, for every disturbance with each channel within its "
                     "bound and held over each sample period, on the linear model",
        "blocks": block_info, "input_limits": input_limits, "peak_command_over_ellipsoid": peak_cmd,
        "coupling_gain": gammas, "input_time_constant": plant.input_time_constant,
        "solver": "/".join(sorted(used)),
        "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in np.linalg.eigvals(A_cl)]})
