"""LQR over a range of sensing-to-wing delays: one gain for the one-wingbeat maps at several delays.

The discrete LQR of ``design.lqr`` is made for one delay: its internal states (the command
filter's state and the delayed commands, as that delay lays them out) predict the plant for that
delay, and the optimal gain leans on the prediction.  Made at 5 ms, the Drosophila LQR is
unstable on its own map from 7 ms on; made at 9 ms, at 8 and 10 ms (docs/campaign.md).  The
flies' delay spans 5-12 ms.

Here the controller has the structure of ``design.lqr``'s, made for one internal delay (the
middle of the range by default), with its integrators, and one gain K is chosen for the sampled
maps P_i at several delays (the delay nodes), minimizing the sum of their LQR costs

    J(K) = sum_i tr(S_i Sigma0),   S_i = A_i^T S_i A_i + Q + C^T K^T R K C,   A_i = F_i - G_i K C,

A_i the closed loop of the map P_i (its own delay laid out as states, ``design.scaled``) with
the controller (its internal states propagated from its commands and, for the integrators, from
the measured state), y = C xi = (x, w) what the law reads.  Q and R are those of ``design.lqr``
(Bryson-scaled, Q = I on the body states and the integrators, R = effort I); Sigma0 = I on the
body states (the cost of a unit initial deviation of each, scaled).  A static output feedback
over several plants: non-convex, minimized by L-BFGS with the exact gradient
2 sum_i (R K C - G_i^T S_i A_i) Y_i C^T (Y_i = A_i Y_i A_i^T + Sigma0; Levine & Athans 1970),
started from a single-delay LQR (``design.lqr``, at the internal delay) with the effort raised
until it stabilizes every node (else, or from a warm start, the nodes the start leaves unstable
are discounted, gamma_i A_i with gamma_i < 1, and the discounts raised step by step to one);
the cost is infinite where any discounted closed loop is unstable, so every iterate stabilizes
every (discounted) node.  The gain is kept on the maps' blocks (``gain_mask``): each virtual
input reads only the states of its own decoupled block, for the symmetric fly the longitudinal
or the lateral one, so that the law is left-right symmetric as the plant is.

A peak penalty (``peak_scenarios``), optional: the LQR cost weighs small initial deviations and
says nothing of how far a large disturbance throws the body or whether the commands it asks fit
the kinematic limits.  For each scenario (a step or sine disturbance torque held over each
period, or a large initial deviation) and each map, the linear loop is simulated over
``horizon`` periods, and the cost gets

    P(K) = peak_weight sum_maps sum_scenarios sum_k [ sum_angles relu(|angle_k| / angle_limit - 1)^2
                                                      + sum_inputs relu(u_k / margin - 1)^2 ],

u_k = mixer v_k the FMU input deviations and margin the distance from the trim to the input's
kinematic limit on the side u_k goes (so a command beyond a limit costs, one within none).  Its
gradient is exact (the adjoint of the simulation).  The penalty is a design objective, not a
certificate: it shapes the gain on the linear maps; the campaign judges the nonlinear runs.

Certificate (checked on the numbers): the closed-loop spectral radius at every node and at every
check map (other delays between the nodes), all below one.  Proved: stability of the linear
sampled loop at those maps only (not between them, not on the nonlinear FMU); the campaign
samples the rest (docs/campaign.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.optimize import minimize

from pyfmu import polytope

from .controller import StateFeedback
from .lmitools import decoupled_blocks, spectral_radius
from .lqr import DEFAULT_EFFORT, DEFAULT_INTEGRAL_TIME, DesignError, bryson_weights, lqr
from .mixer import VIRTUAL, limits_of
from .plant import DiscretePlant
from .robust_maps import BLOCK_TOLERANCE
from .scaled import scaled_model, to_state_feedback, with_integrators

START_EFFORTS = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)   # the starting LQR's effort, tried in turn
ITERATIONS = 400
DISCOUNT_STEPS = 30       # steps of the discount towards the decay rate at most
RESTARTS = 60             # BFGS restarts at most
GAIN = 1e-4               # stop when a restart lowers the cost by less than this fraction
OUTSIDE = 1e30            # the cost outside the stabilizing set (the line search steps back)
STABLE_MARGIN = 0.98      # a node the start leaves unstable is discounted to this spectral radius
DEFAULT_PEAK_WEIGHT = 100.0                 # the peak penalty beside the LQR cost (about 1e4 over the maps)
DEFAULT_ANGLE_LIMIT = math.radians(45)      # [rad] angle deviation the peak penalty starts at
DEFAULT_HORIZON = 40                        # [periods] of the peak penalty's simulations


@dataclass(frozen=True)
class PeakScenario:
    """A scenario of the peak penalty: initial body-state deviations {state: SI} and disturbances
    {dist_* input: ("step", amplitude) or ("sine", amplitude, Hz)} [N, N m] from t = 0 (each held
    over a period at its value mid-period)."""
    name: str
    initial: dict = field(default_factory=dict)
    disturbance: dict = field(default_factory=dict)

    def disturbance_sequence(self, names, T: float, steps: int) -> np.ndarray:
        """steps x len(names): the disturbance of each period [SI]."""
        d = np.zeros((steps, len(names)))
        mid = (np.arange(steps) + 0.5) * T
        for name, (kind, amplitude, *rest) in self.disturbance.items():
            if name not in names:
                raise DesignError(f"peak scenario {self.name}: {name} is not a disturbance of the maps ({', '.join(names)})")
            if kind == "step":
                d[:, names.index(name)] = amplitude
            elif kind == "sine":
                d[:, names.index(name)] = amplitude * np.sin(2 * math.pi * rest[0] * mid)
            else:
                raise DesignError(f"peak scenario {self.name}: {kind!r} is not step or sine")
        return d


ANGLES = ("phi", "theta", "psi")


def gain_mask(loops, m: int) -> np.ndarray:
    """(m x len(y)) 1 where the gain may be nonzero: the virtual input and the quantity read
    (y = C xi) in one decoupled block of the open loops (F, G, C, .) taken together, 0 elsewhere.
    On the maps of a left-right symmetric body the blocks are the longitudinal and the lateral
    ones, exactly (their coupling entries are zero); a gain kept on them treats a roll to the left
    as the mirror image of a roll to the right.  Without the mask the descent broke that symmetry
    although the summed cost is mirror-symmetric and the start decoupled (the roundoff in the
    coupling entries grew over the iterations, to a coupled gain 0.12% cheaper, docs/design.md),
    and the coupled closed loop is one block too large for ``design.hull``."""
    ny = loops[0][2].shape[0]
    mask = np.zeros((m, ny))
    for F, G, C, _ in loops:
        reads = np.argmax(np.abs(C), axis=1)                # the xi index each entry of y reads
        for b in decoupled_blocks(F, G, tolerance=BLOCK_TOLERANCE):
            rows = np.asarray(b.inputs, int)
            cols = np.nonzero(np.isin(reads, b.states))[0]
            mask[np.ix_(rows, cols)] = 1.0
    return mask


def gain_blocks(mask: np.ndarray, states) -> list[dict]:
    """The gain's blocks (``gain_mask``) for the file's certificate: the virtual inputs of each,
    the body states it reads and how many of the controller's internal states."""
    n, out, seen = len(states), [], set()
    for r in range(mask.shape[0]):
        rows = tuple(np.nonzero((mask == mask[r]).all(axis=1))[0])
        if rows in seen or not mask[r].any():
            continue
        seen.add(rows)
        cols = np.nonzero(mask[r])[0]
        out.append({"virtual_inputs": [VIRTUAL[i] for i in rows], "states": [states[j] for j in cols if j < n],
                    "internal_states": int(np.sum(cols >= n))})
    return out


def loop_peak_penalty(K, F, G, C, X0, E, angle_idx, angle_gain, Mv, margin_hi, margin_lo, gradient=True):
    """The peak penalty P of one closed loop xi+ = (F - G K C) xi + E[k] from the columns of X0
    (the scenarios; module docstring, without the weight), its gradient dP/dK (None unless
    gradient), and the peaks per scenario (largest |angle| as a fraction of its limit, largest
    input excursion as a fraction of its margin).  angle_idx: the rows of xi that are angles,
    angle_gain: their scale / the angle limit; Mv: FMU input deviations per (scaled) v = -K C xi;
    margin_hi, margin_lo: the distances from the trim to each input's limits (> 0)."""
    horizon = E.shape[0]
    A = F - G @ K @ C
    X = np.empty((horizon + 1, *X0.shape))
    X[0] = X0
    for k in range(horizon):
        X[k + 1] = A @ X[k] + E[k]
    r = X[:, angle_idx, :] * angle_gain[None, :, None]
    ex = np.maximum(np.abs(r) - 1.0, 0.0)
    Y = np.einsum("ij,kjs->kis", C, X)
    V = -np.einsum("ij,kjs->kis", K, Y)
    U = np.einsum("ij,kjs->kis", Mv, V)
    hi, lo = U / margin_hi[None, :, None], -U / margin_lo[None, :, None]
    ex_hi, ex_lo = np.maximum(hi - 1.0, 0.0), np.maximum(lo - 1.0, 0.0)
    P = float(np.sum(ex ** 2) + np.sum(ex_hi ** 2) + np.sum(ex_lo ** 2))
    worst = (np.max(np.abs(r), axis=(0, 1)), np.max(np.maximum(hi, lo), axis=(0, 1)))
    if not gradient:
        return P, None, worst
    g = np.zeros_like(X)
    g[:, angle_idx, :] = 2.0 * ex * np.sign(r) * angle_gain[None, :, None]
    dV = np.einsum("ji,kjs->kis", Mv, 2.0 * ex_hi / margin_hi[None, :, None] - 2.0 * ex_lo / margin_lo[None, :, None])
    g -= np.einsum("ji,kjs->kis", K @ C, dV)
    dK = -np.einsum("kis,kjs->ij", dV, Y)
    lam = g[horizon]
    for k in range(horizon - 1, -1, -1):       # adjoint: lam_k = g_k + A^T lam_{k+1}
        dK -= G.T @ lam @ Y[k].T
        lam = g[k] + A.T @ lam
    return P, dK, worst


def delay_range_lqr(plants, *, internal: DiscretePlant, check=(), effort: float = DEFAULT_EFFORT, integral=(),
                    integral_time: float = DEFAULT_INTEGRAL_TIME, tolerance=None, ranges=None,
                    iterations: int = ITERATIONS, delay: float | None = None, info: dict | None = None,
                    decay_rate: float = 0.0, peak_scenarios=(), peak_weight: float = DEFAULT_PEAK_WEIGHT,
                    angle_limit: float = DEFAULT_ANGLE_LIMIT, horizon: int = DEFAULT_HORIZON,
                    start_gain: StateFeedback | None = None) -> StateFeedback:
    """One gain for the sampled maps ``plants`` (DiscretePlant, one sample time, any delays: the
    nodes; module docstring), checked also at the maps ``check``.  internal: the map whose delay
    the controller's internal states lay out, whose trim and delay the file carries.  integral,
    integral_time, effort, tolerance, ranges: as ``design.lqr``.  peak_scenarios (PeakScenario),
    peak_weight, angle_limit [rad], horizon [periods]: the peak penalty of the module docstring
    (none by default).  start_gain: a controller of this structure (same internal states, e.g.
    an earlier design's file) to start the descent from, instead of the single-delay LQR
    (a warm start; refused when it does not stabilize every node).  DesignError when no start
    stabilizes every node or the certificate fails."""
    plants, check = list(plants), list(check)
    if not plants:
        raise DesignError("lqr over delays: no maps")
    T = internal.sample_time
    for p in [*plants, *check]:
        if abs(p.sample_time - T) > 1e-9 * T or tuple(p.states) != tuple(internal.states) \
                or tuple(p.inputs) != tuple(internal.inputs):
            raise DesignError("lqr over delays: every map must have the internal map's sample time, states and inputs")
    states = tuple(internal.states)
    integral = tuple(integral or ())
    x_scale, v_scale = bryson_weights(states, VIRTUAL, tolerance, ranges)
    n, m = len(states), len(VIRTUAL)
    # the controller's internal model (scaled): lag, delayed commands at the internal delay, integrators
    sm0 = scaled_model(internal, T, internal.delay, x_scale, v_scale)
    n_commands = sm0.N - n
    if integral:
        sm0 = with_integrators(sm0, states, integral, T, integral_time)
    nw = sm0.N - n
    Fw, Gw, Hw = sm0.F[n:, n:], sm0.G[n:], sm0.F[n:, :n]

    def loop(p):
        """(F, G, C, Q) of the map p closed with the controller's internal states: xi = (z_p, w)."""
        sm = scaled_model(p, T, p.delay, x_scale, v_scale)
        Nz = sm.N
        F = np.block([[sm.F, np.zeros((Nz, nw))], [np.hstack([Hw, np.zeros((nw, Nz - n))]), Fw]])
        G = np.vstack([sm.G, Gw])
        C = np.zeros((n + nw, Nz + nw))
        C[:n, :n] = np.eye(n)
        C[n:, Nz:] = np.eye(nw)
        q = np.full(Nz + nw, 1e-6)
        q[:n] = 1.0
        q[Nz + n_commands:] = 1.0                 # the integrators
        return F, G, C, np.diag(q)

    loops = [loop(p) for p in plants]
    checks = [loop(p) for p in check]
    R = effort * np.eye(m)
    mask = gain_mask(loops, m)

    # the peak penalty's data per node map: initial states X0 (Nxi x S) and the disturbance
    # entering each period E (horizon x Nxi x S), scaled
    peak_scenarios = list(peak_scenarios or ())
    angle_idx = [states.index(a) for a in ANGLES if a in states]
    angle_gain = x_scale[angle_idx] / angle_limit            # scaled angle -> fraction of the limit
    Mv = sm0.mixer @ np.diag(v_scale)                        # scaled v -> FMU input deviations [rad]
    u_trim = np.array([internal.trim_inputs[i] for i in internal.inputs])
    lim = np.array([limits_of(i) for i in internal.inputs])
    margin_hi, margin_lo = lim[:, 1] - u_trim, u_trim - lim[:, 0]
    if np.any(margin_hi <= 0) or np.any(margin_lo <= 0):
        raise DesignError("lqr over delays: the trim sits at a kinematic limit; no margin for the peak penalty")

    def peak_data(p, F):
        Nxi = F.shape[0]
        X0 = np.zeros((Nxi, len(peak_scenarios)))
        E = np.zeros((horizon, Nxi, len(peak_scenarios)))
        Gw = scaled_model(p, T, p.delay, x_scale, v_scale, d_scale=np.ones(len(p.disturbances))).Gw
        for j, sc in enumerate(peak_scenarios):
            for name, value in sc.initial.items():
                if name not in states:
                    raise DesignError(f"peak scenario {sc.name}: {name} is not a state of the maps")
                X0[states.index(name), j] = value / x_scale[states.index(name)]
            D = sc.disturbance_sequence(list(p.disturbances), T, horizon)
            E[:, :Gw.shape[0], j] = D @ Gw.T
        return X0, E
    peaks = [peak_data(p, lp[0]) for p, lp in zip(plants, loops)] if peak_scenarios else []

    def peak_penalty(K, F, G, C, X0, E, gradient=True):
        return loop_peak_penalty(K, F, G, C, X0, E, angle_idx, angle_gain, Mv, margin_hi, margin_lo, gradient)

    def closed(K, F, G, C):
        return F - G @ K @ C

    def worst(K, which):
        return max(spectral_radius(closed(K, F, G, C)) for F, G, C, _ in which)

    def cost(k, gamma=1.0):
        """The summed cost of the discounted loops gamma_i A_i (gamma_i > 1: a decay rate asked,
        < 1: a map the current gain does not stabilize yet) and its gradient in K; gamma a number
        or one per map."""
        K = k.reshape(m, n + nw)
        J, grad = 0.0, np.zeros((m, n + nw))
        gammas = np.broadcast_to(np.asarray(gamma, float), (len(loops),))
        for (F, G, C, Q), gamma in zip(loops, gammas):
            A = closed(K, F, G, C)
            Ad = gamma * A
            if spectral_radius(Ad) >= 1.0:
                return OUTSIDE, np.zeros(k.size)
            Sigma0 = np.zeros(A.shape)
            Sigma0[:n, :n] = np.eye(n)
            S = solve_discrete_lyapunov(Ad.T, Q + C.T @ K.T @ R @ K @ C)
            Y = solve_discrete_lyapunov(Ad, Sigma0)
            J += float(np.trace(S @ Sigma0))
            grad += 2.0 * (R @ K @ C - gamma ** 2 * G.T @ S @ A) @ Y @ C.T
        for (F, G, C, _), (X0, E) in zip(loops, peaks):
            P, dK, _ = peak_penalty(K, F, G, C, X0, E)
            J += peak_weight * P
            grad += peak_weight * dK
        return J, (grad * mask).ravel()     # the descent stays on the maps' block structure

    start = None
    if start_gain is not None:
        if tuple(start_gain.states) != states or start_gain.K.shape != (m, n + nw):
            raise DesignError(f"lqr over delays: the start gain has {start_gain.K.shape[1] - n} internal states and "
                              f"states {', '.join(start_gain.states)}; this design has {nw}, {', '.join(states)}")
        K0 = mask * (np.diag(1 / v_scale) @ start_gain.K @ np.diag(np.concatenate([x_scale, sm0.w_scale])))
        if not np.all(np.isfinite(K0)):
            raise DesignError("lqr over delays: the start gain is not finite")
        start = ("warm start", K0)
    # the start: the single-delay LQR with these weights, else with Bryson's defaults (a start need
    # only stabilize; its SI gain is read in this problem's scaling); when none stabilizes every
    # node, the one with the smallest worst spectral radius, the nodes it leaves unstable discounted
    candidates = []
    for tol in ([tolerance, None] if tolerance else [None]) if start is None else []:
        for e in START_EFFORTS:
            c0 = lqr(internal, T, delay=internal.delay, effort=e, integral=integral, integral_time=integral_time,
                     tolerance=tol, ranges=ranges)
            K0 = mask * (np.diag(1 / v_scale) @ c0.K @ np.diag(np.concatenate([x_scale, sm0.w_scale])))
            candidates.append((worst(K0, loops), e, K0))
            if candidates[-1][0] < 1.0:
                start = (e, K0)
                break
        if start is not None:
            break
    if start is None:
        r0, e, K0 = min(candidates, key=lambda c: c[0])
        if not math.isfinite(r0):
            raise DesignError("lqr over delays: no finite single-delay LQR to start from")
        start = (e, K0)
    # the discount of each node: 1, or below one where the start is unstable (STABLE_MARGIN inside)
    radii0 = np.array([spectral_radius(closed(start[1], F, G, C)) for F, G, C, _ in loops])
    gamma0 = np.where(radii0 < 1.0, 1.0, STABLE_MARGIN / radii0)
    J0, _ = cost(start[1].ravel(), gamma0)
    # BFGS, restarted while it gains: its line search stops at the cliff of the stabilizing set's
    # boundary (the cost jumps to OUTSIDE) after a few steps, and a fresh start steps on
    def descend(k, J, gamma, budget):
        steps = rounds = 0
        while rounds < RESTARTS and steps < budget:
            res = minimize(cost, k, args=(gamma,), jac=True, method="BFGS", options={"maxiter": budget - steps})
            steps += int(res.nit) + 1
            rounds += 1
            gained = res.fun < J * (1 - GAIN)
            if res.fun < J:
                k, J = res.x, float(res.fun)
            if not gained:
                break
        return k, J, steps, rounds

    k, J, steps, rounds = descend(start[1].ravel(), J0, gamma0, iterations)
    # raise each map's discount gamma_i towards exp(decay_rate T) (1 without a decay rate) from the
    # current gain, each step within that map's margin (so the start of each descent is admissible)
    target, gamma, raised = math.exp(decay_rate * T), gamma0, 0
    while np.any(gamma < target):
        if raised == DISCOUNT_STEPS:
            radii_now = np.array([spectral_radius(closed(k.reshape(m, n + nw), F, G, C)) for F, G, C, _ in loops])
            raise DesignError(f"lqr over delays: the decay rate {decay_rate:g}/s is not reached over the maps "
                              f"(worst spectral radius {radii_now.max():.4f} after {raised} steps, "
                              f"asked below {1 / target:.4f})")
        radii_now = np.array([spectral_radius(closed(k.reshape(m, n + nw), F, G, C)) for F, G, C, _ in loops])
        gamma = np.minimum(target, 0.5 * (gamma + 1.0 / radii_now))
        k, _, s_, r_ = descend(k, cost(k, gamma)[0], gamma, iterations)
        steps, rounds, raised = steps + s_, rounds + r_, raised + 1
    J = cost(k)[0]
    K_s = k.reshape(m, n + nw)
    radii = [spectral_radius(closed(K_s, F, G, C)) for F, G, C, _ in loops]
    check_radii = [spectral_radius(closed(K_s, F, G, C)) for F, G, C, _ in checks]
    if max(radii) >= math.exp(-decay_rate * T) * (1 + 1e-12) or max(radii + check_radii) >= 1.0:
        raise DesignError(f"lqr over delays: certificate fails (spectral radius {max(radii):.4f} at the nodes, "
                          f"{max(check_radii, default=0.0):.4f} at the checks)")
    peak_record = None
    if peak_scenarios:
        worst_angle = np.zeros(len(peak_scenarios))
        worst_input = np.zeros(len(peak_scenarios))
        total = 0.0
        for (F, G, C, _), (X0, E) in zip(loops, peaks):
            P, _, (wa, wi) = peak_penalty(K_s, F, G, C, X0, E, gradient=False)
            total += P
            worst_angle, worst_input = np.maximum(worst_angle, wa), np.maximum(worst_input, wi)
        peak_record = {
            "weight": peak_weight, "angle_limit_deg": math.degrees(angle_limit), "horizon_periods": horizon,
            "penalty": total,
            "scenarios": {sc.name: {"peak_angle_deg": float(a * math.degrees(angle_limit)),
                                    "peak_input_fraction_of_margin": float(u)}
                          for sc, a, u in zip(peak_scenarios, worst_angle, worst_input)},
            "meaning": "the linear loops on the node maps simulated over the horizon: the largest angle deviation "
                       "and the largest FMU input excursion as a fraction of its margin to the kinematic limit "
                       "(above 1: beyond the limit), over the maps; a design objective, not a certificate"}
    certificate = {
        "closed_loop": "spectral radius, the largest over the delay nodes", "value": max(radii),
        "spectral_radius_per_node": radii, "node_delays_s": [float(p.delay) for p in plants],
        "check_spectral_radius": check_radii, "check_delays_s": [float(p.delay) for p in check],
        "internal_delay_s": float(internal.delay), "cost": float(J), "start_cost": float(J0),
        "start_effort": start[0], "iterations": steps, "restarts": rounds, "decay_rate": decay_rate,
        "required_radius_at_nodes": math.exp(-decay_rate * T), "effort": effort,
        "integral_states": list(integral), "integral_time": integral_time if integral else None,
        "input_time_constant": internal.input_time_constant,
        "gain_blocks": gain_blocks(mask, states),
        "slowest_decay_rate": -math.log(max(radii + check_radii)) / T,
        **({"maps": info} if info else {}),
        **({"peak_penalty": peak_record} if peak_record else {}),
        "proved": "stability of the linear sampled loop (spectral radius below one) at each map (delay node, "
                  "vertex, drawn plant, sampling phase) and check map, on the numbers; not between them, not on the "
                  "nonlinear FMU",
        "sampled": "other delays, the declared parameters, other sampling phases, large perturbations, saturation: "
                   "the campaign (docs/campaign.md)",
    }
    ctrl = to_state_feedback(sm0, K_s, internal, "lqr_delays", T, internal.delay if delay is None else float(delay),
                             certificate)
    ctrl.certificate["design_model"] = ("one-wingbeat maps of the FMU at the sampled trim (pyfmu.sampled) at the delay "
                                        "nodes, one gain for all (design.lqr_delays)")
    return ctrl


# the CLI's defaults (docs/campaign.md): the effort and the family the campaign was measured with.
# The effort: on drawn plants the design never sees (linear check and campaign, seeds 2 and 5,
# docs/design.md) efforts 30, 100, 300, 1000, 3000 left fewer loops unstable and recovered more
# perturbations the higher it was (wider gain margins), at slower nominal recoveries and with
# more pitch-torque-step tumbles; 1000 is the largest whose synthesis from cold was measured
DEFAULT_RANGE_EFFORT = 1000.0
# [1/s]: without a decay rate the shared gain is slow (most runs of a campaign still move faster
# than the 0.02 m/s band at the end); at 8/s a campaign recovered several times more
# (docs/campaign.md, measured and not recorded)
DEFAULT_RANGE_DECAY_RATE = 8.0
DEFAULT_DOMINANT = 2
# drawn plants, each at its drawn sampling phase: on the maps of 40 other drawn plants the design
# left 4 unstable with 12 of them at phase 0, 1 with 24 and 1 with 48 (measured by hand)
DEFAULT_REMAINDER_SAMPLES = 24
DEFAULT_SEED = 3          # not the campaign's (0, 1) nor the linear check's (2): the design does not see the test plants
NODE_SPACING = 1e-3       # [s] between the nominal plant's delay nodes
PHASE_NODE_SPACING = 1.75e-3   # [s] between the delay nodes of the maps at other sampling phases
DEFAULT_PHASES = polytope.DEFAULT_PHASES    # why these three: there


@dataclass
class DeclaredMaps:
    """The one-wingbeat maps ``over_declared_uncertainty`` designs on (``plants``) and checks at
    (``check``), each labelled; ``vertex`` the indices in ``plants`` of the family's vertex maps
    (the corners of the dominant parameters' box at the family's delay nodes), ``internal`` the
    nominal map at the controller's internal delay, ``info`` what the certificate records."""
    plants: list
    labels: list[str]
    check: list
    check_labels: list[str]
    vertex: list[int]
    internal: DiscretePlant
    info: dict


def declared_maps(species: str = "drosophila", delay_range=None, *, family: bool = True,
                  dominant: int = DEFAULT_DOMINANT, remainder_samples: int = DEFAULT_REMAINDER_SAMPLES,
                  seed: int = DEFAULT_SEED, phases=DEFAULT_PHASES,
                  phase_spacing: float = PHASE_NODE_SPACING, include=None) -> DeclaredMaps:
    """The maps of the declared uncertainty (``over_declared_uncertainty``, whose arguments these
    are): the nominal plant at delay nodes NODE_SPACING apart over delay_range [s] (default the
    species' sensing_delay range), checked half-way between them; with ``family`` the vertices
    and drawn plants of ``pyfmu.polytope.map_family`` (the one-at-a-time ends as checks); with
    ``phases`` the nominal plant at those sampling phases, at delays phase_spacing [s] apart;
    include: the family's box restricted to these parameter names (``map_family``; tests)."""
    from pyfmu import analysis
    from pyfmu.species import load_species
    sp = load_species(species)
    unc = sp.uncertainty.get("sensing_delay")
    if delay_range is None:
        if unc is None:
            raise DesignError(f"lqr over delays: {species} declares no sensing_delay range; give delay_range")
        delay_range = (unc.low, unc.high)
    lo, hi = (float(x) for x in delay_range)
    if not 0 <= lo < hi:
        raise DesignError(f"lqr over delays: delay range [{lo}, {hi}] s must have 0 <= low < high")
    try:
        phases = polytope.checked_phases(phases, "lqr over delays")
    except ValueError as err:
        raise DesignError(str(err)) from None
    rep = analysis.linearize_report(species)
    T = 1.0 / rep["trim"]["inputs"]["frequency"]

    def nominal(d, phase=0.0):
        return DiscretePlant.from_dict(analysis.sampled_report(species, T, d, phase=phase),
                                       origin=f"sampled model of {species}")

    def name(d, phase=0.0):
        return f"nominal, {d * 1e3:.4g} ms" + (f", phase {phase:g}" if phase else "")
    count = max(2, int(math.ceil((hi - lo) / NODE_SPACING - 1e-9)) + 1)
    nodes = list(np.linspace(lo, hi, count))
    halves = [0.5 * (a + b) for a, b in zip(nodes[:-1], nodes[1:])]
    plants, labels = [nominal(d) for d in nodes], [name(d) for d in nodes]
    check, check_labels = [nominal(d) for d in halves], [name(d) for d in halves]
    vertex = []
    info = {"nominal_delay_nodes_s": [float(d) for d in nodes], "family": None}
    if family:
        from pyfmu.polytope import map_family
        # with phases, the drawn plants are read at the phase the campaign draws for each; the
        # nominal plant's phase maps are laid out below, at their own delay nodes
        fam = map_family(species, dominant=dominant, delay_range=(lo, hi), nominal_delay=lo,
                         remainder_samples=remainder_samples, seed=seed, phases=tuple(phases),
                         nominal_phase_maps=False, include=None if include is None else tuple(include))
        drawn = [r for r in fam.remainder if r.label.startswith("drawn")]
        ends = [r for r in fam.remainder if not r.label.startswith("drawn")]
        vertex = list(range(len(plants), len(plants) + len(fam.vertices)))
        plants += [v.plant for v in fam.vertices] + [r.plant for r in drawn]
        labels += [v.label for v in fam.vertices] + [r.label for r in drawn]
        check += [r.plant for r in ends]
        check_labels += [r.label for r in ends]
        info["family"] = {"dominant": list(fam.dominant), "vertex_delays_s": [float(d) for d in fam.delays],
                          "vertices": len(fam.vertices), "drawn_plants": len(drawn), "seed": seed,
                          "drawn_at_their_sampling_phases": bool(phases),
                          "checked_one_at_a_time_ends": len(ends),
                          **({"include": list(include)} if include is not None else {})}
    if phases:
        pcount = max(2, int(math.ceil((hi - lo) / phase_spacing - 1e-9)) + 1)
        pnodes = list(np.linspace(lo, hi, pcount))
        pchecks = [0.5 * (a + b) for a, b in zip(pnodes[:-1], pnodes[1:])]
        plants += [nominal(d, ph) for ph in phases for d in pnodes]
        labels += [name(d, ph) for ph in phases for d in pnodes]
        check += [nominal(d, ph) for ph in phases for d in pchecks]
        check_labels += [name(d, ph) for ph in phases for d in pchecks]
        info["phase_maps"] = {"phases": phases, "node_delays_s": [float(d) for d in pnodes],
                              "check_delays_s": [float(d) for d in pchecks]}
    return DeclaredMaps(plants, labels, check, check_labels, vertex, nominal(0.5 * (lo + hi)), info)


def declared_maps_of(controller) -> DeclaredMaps:
    """The maps a ``hoverfmu design lqr --delay-range`` file was made on, rebuilt from what its
    certificate records (``maps``: the delay nodes, the family's dominant parameters, drawn plants
    and seed, the sampling phases and their delay nodes); DesignError if it records no family or
    the rebuilt maps are not those it names."""
    cert = getattr(controller, "certificate", None) or {}
    maps = cert.get("maps") or {}
    fam = maps.get("family")
    nodes = maps.get("nominal_delay_nodes_s")
    if not fam or not nodes:
        raise DesignError("lqr over delays: the controller's certificate records no family of maps (maps.family); "
                          "only a file of `hoverfmu design lqr --delay-range` made with its family has one")
    pm = maps.get("phase_maps") or {}
    phases = tuple(pm.get("phases") or ())
    pnodes = pm.get("node_delays_s") or []
    spacing = (pnodes[1] - pnodes[0]) if len(pnodes) > 1 else PHASE_NODE_SPACING
    built = declared_maps(controller.species, (min(nodes), max(nodes)), dominant=len(fam["dominant"]),
                          remainder_samples=int(fam["drawn_plants"]), seed=int(fam["seed"]), phases=phases,
                          phase_spacing=spacing, include=fam.get("include"))
    got = built.info
    same = (got["family"]["dominant"] == list(fam["dominant"]) and got["family"]["vertices"] == fam["vertices"]
            and np.allclose(got["nominal_delay_nodes_s"], nodes)
            and np.allclose(got.get("phase_maps", {}).get("node_delays_s", []), pnodes))
    if not same:
        raise DesignError(f"lqr over delays: the maps rebuilt for {controller.species} are not those the certificate "
                          f"names (dominant {got['family']['dominant']} against {fam['dominant']}, "
                          f"{got['family']['vertices']} vertices against {fam['vertices']})")
    return built


def over_declared_uncertainty(species: str = "drosophila", delay_range=None, *, delay: float = 5e-3,
                              family: bool = True, dominant: int = DEFAULT_DOMINANT,
                              remainder_samples: int = DEFAULT_REMAINDER_SAMPLES, seed: int = DEFAULT_SEED,
                              effort: float = DEFAULT_RANGE_EFFORT, integral=("theta", "psi"),
                              integral_time: float = DEFAULT_INTEGRAL_TIME, tolerance=None,
                              decay_rate: float = DEFAULT_RANGE_DECAY_RATE, peak=(),
                              peak_weight: float = DEFAULT_PEAK_WEIGHT, angle_limit: float = DEFAULT_ANGLE_LIMIT,
                              start_gain: StateFeedback | None = None, phases=DEFAULT_PHASES,
                              phase_spacing: float = PHASE_NODE_SPACING, include=None) -> StateFeedback:
    """``delay_range_lqr`` on the maps of the declared uncertainty (``declared_maps``): the nominal
    plant at delay nodes NODE_SPACING apart over delay_range [s] (default the species'
    sensing_delay range), checked half-way between them; with ``family``, also the vertices of the
    ``dominant`` parameters that move the map most at the family's delay nodes and
    ``remainder_samples`` plants drawn from the declared distributions
    (``pyfmu.polytope.map_family``, seeded by ``seed``).  The controller's internal delay is the
    middle of the range; the file carries ``delay`` (what verify flies).
    peak: names of verify's scenarios (``peak_scenarios``) for the peak penalty, on every node
    map, with peak_weight and angle_limit [rad]; start_gain: a warm start (``delay_range_lqr``).
    phases: other sampling phases (fractions of the wingbeat in (0, 1)) whose maps of the nominal
    plant (``pyfmu.sampled``, phase=) join the nodes at delays phase_spacing [s] apart over the
    range, and the checks half-way between them (the campaign draws the phase; the phase-0 gain
    can be unstable at another phase).  include: the family's box restricted to these parameter
    names (``declared_maps``; tests)."""
    maps = declared_maps(species, delay_range, family=family, dominant=dominant, remainder_samples=remainder_samples,
                         seed=seed, phases=phases, phase_spacing=phase_spacing, include=include)
    scenarios = peak_scenarios(species, peak) if peak else ()
    return delay_range_lqr(maps.plants, internal=maps.internal, check=maps.check, effort=effort, integral=integral,
                           integral_time=integral_time, tolerance=tolerance, delay=delay, info=maps.info,
                           decay_rate=decay_rate, peak_scenarios=scenarios, peak_weight=peak_weight,
                           angle_limit=angle_limit, start_gain=start_gain)


# verify's scenarios that tumbled nearly every drawn plant under the design without the penalty
# (docs/campaign.md), and the two large perturbations
DEFAULT_PEAK_SCENARIOS = ("roll_torque_step", "pitch_torque_step", "yaw_torque_sine", "roll100", "pitch40")


def peak_scenarios(species: str = "drosophila", names=DEFAULT_PEAK_SCENARIOS) -> list[PeakScenario]:
    """PeakScenario of verify's scenarios by name: the perturbations (``design.verify.SCENARIOS``)
    as initial deviations, the disturbances (``DISTURBANCE_SCENARIOS``) at the amplitudes verify
    flies on the species' FMU (``design.verify.disturbance_amplitudes``)."""
    from pyfmu import analysis
    from .verify import DISTURBANCE_SCENARIOS, SCENARIOS, disturbance_amplitudes
    out = []
    for name in names:
        if name in SCENARIOS:
            out.append(PeakScenario(name, initial=dict(SCENARIOS[name])))
        elif name in DISTURBANCE_SCENARIOS:
            out.append(PeakScenario(name, disturbance=disturbance_amplitudes(analysis.analysis(species).fmu,
                                                                             DISTURBANCE_SCENARIOS[name])))
        else:
            raise DesignError(f"peak scenario {name!r}: not one of verify's perturbations or disturbances "
                              f"({', '.join([*SCENARIOS, *DISTURBANCE_SCENARIOS])})")
    return out
