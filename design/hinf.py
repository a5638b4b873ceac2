"""H-infinity state feedback by LMI (bounded real lemma), discrete time, on the same exact
model as the LQR (zero-order hold, the delay and the input lag as internal states).

The neglected unsteady aerodynamics enter as the disturbance force and torque channels Bw,
scaled by a bound; the performance outputs are the position, velocity and attitude (scaled by
their tolerances) and the control effort (scaled by the control ranges).  Minimize gamma with

    [[ X,          F X + G W,  Gw,     0         ],
     [ (FX+GW)^T,  X,          0,      (CX+DW)^T ],
     [ Gw^T,       0,          gamma I, 0        ],
     [ 0,          CX + DW,    0,      gamma I   ]]  >= eps I,   X >= eps I,   K = W X^-1,

(||T_zw||_inf < gamma for the closed loop F + G K, C + D K).  The model falls into decoupled
blocks (``design.lmitools.decoupled_blocks``: longitudinal and lateral, and on the averaged
model heave apart); the closed loop of a block-diagonal gain is block-diagonal, its norm the
largest of the blocks', so each block is solved alone (Clarabel's cost grows steeply with the
LMI's size).  First each block's least gamma with X <= X_CAP I, by one interior-point solve
(gamma enters the LMI linearly, so no bisection is needed); the optimum of the whole is the largest.  Then, at
gamma = (1 + GAMMA_MARGIN) times it, each block's solution with the largest margin (an
inaccurate end with a positive margin counts).  A result counts only with the certificate
checked afterwards: the
eigenvalues of each block's LMI, and on the whole model (with the coupling entries the blocks
dropped) the closed-loop spectral radius and the H-infinity norm by a frequency sweep.
"""
from __future__ import annotations

import time

import numpy as np

from .controller import StateFeedback
from .lmitools import CLARABEL_1E7, decoupled_blocks, solve, spectral_radius
from .lqr import DesignError, bryson_weights, disturbance_scale
from .mixer import VIRTUAL
from .plant import Plant
from .scaled import scaled_model, to_state_feedback

PERFORMANCE = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi")


def peak_gain(response, grid) -> float:
    """max over a frequency grid of sigma_max(response(f)), refined three times around the five
    largest local maxima by a denser grid between their neighbours."""
    grid = np.unique(grid)
    gains = np.array([np.linalg.svd(response(f), compute_uv=False)[0] for f in grid])
    for _ in range(3):
        peaks = [i for i in range(len(grid)) if (i == 0 or gains[i] >= gains[i - 1])
                 and (i == len(grid) - 1 or gains[i] >= gains[i + 1])]
        peaks = sorted(peaks, key=lambda i: -gains[i])[:5]
        extra = np.concatenate([np.linspace(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)], 41) for i in peaks])
        extra_gains = np.array([np.linalg.svd(response(f), compute_uv=False)[0] for f in extra])
        grid, order = np.unique(np.concatenate([grid, extra]), return_index=True)
        gains = np.concatenate([gains, extra_gains])[order]
    return float(gains.max())


def hinf_norm_discrete(F, Gw, C, D=None, points: int = 4000) -> float:
    """max over the unit circle of sigma_max(C (zI - F)^-1 Gw + D), z = e^{j theta}, theta
    log-spaced from 1e-6 to pi (near z = 1, where slow modes peak) and 0, refined at the peaks."""
    n = F.shape[0]
    D = np.zeros((C.shape[0], Gw.shape[1])) if D is None else D
    grid = np.concatenate([[0.0], np.logspace(-6, np.log10(np.pi), points)])
    return peak_gain(lambda th: C @ np.linalg.solve(np.exp(1j * th) * np.eye(n) - F, Gw) + D, grid)


def default_disturbance_bound(mass: float, gravity: float, wing_length: float, fraction: float = 0.1) -> dict:
    """An assumed bound on the neglected unsteady aerodynamics: a fraction of the weight for the
    forces and of weight x wing length for the torques (until the unsteady terms are in the FMU
    and measure it)."""
    weight = mass * gravity
    return {**{f"dist_force_{k}": fraction * weight for k in "xyz"},
            **{f"dist_torque_{k}": fraction * weight * wing_length for k in "xyz"}}


# Effort weight of the performance output: 10 keeps the commands off the kinematic limits in
# the standard scenarios on the flapping FMU (with 1, 30 deg of roll is not recovered).
DEFAULT_EFFORT = 10.0
# The delivered gamma is this fraction above the optimal one: the centred solution there has
# well-conditioned gains, and its achieved norm lies between the optimum and gamma.
GAMMA_MARGIN = 0.005
# Bound on X (the scaled problem's, X <= X_CAP I) in both solves: the least gamma is the
# optimum over the same set the margin is then maximized on.  Unbounded, the infimum is
# approached as X grows without bound, where the solver stops at a point that moves with
# perturbations of the plant of 1e-13 (gamma 1.942 or 1.913 for Drosophila's sampled map), and
# the second solve at (1 + GAMMA_MARGIN) times it could then find no margin at all.
X_CAP = 1e3


def hinf(plant: Plant, sample_time: float, delay: float = 0.0, disturbance_bound=None, tolerance=None,
         ranges=None, effort: float = DEFAULT_EFFORT, eps: float = 1e-6, solver: str | None = None) -> StateFeedback:
    """Discrete H-infinity state feedback on the virtual controls (see the module docstring).

    disturbance_bound  {disturbance input name: bound [N or N m]}, required: the disturbance is
                       w = d / bound, held over each sample period
    effort             weight of the control effort in the performance output (sqrt(effort) v / range)
    """
    import cvxpy as cp

    started = time.perf_counter()
    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL, tolerance, ranges)
    m = len(VIRTUAL)
    d_scale = disturbance_scale(plant, disturbance_bound, "hinf")
    sm = scaled_model(plant, sample_time, delay, x_scale, v_scale, d_scale)
    F, G, Gw = sm.F, sm.G, sm.Gw
    N = F.shape[0]
    perf = [plant.states.index(s) for s in PERFORMANCE]
    C = np.vstack([np.eye(N)[perf], np.zeros((m, N))])
    D = np.vstack([np.zeros((len(perf), m)), np.sqrt(effort) * np.eye(m)])
    blocks = decoupled_blocks(F, G, Gw)
    # a virtual control that acts on no state (none of its block) keeps a zero gain

    def block_lmi(b, X, W, gamma):
        """The bounded-real LMI of block b (its states, controls, channels and the performance
        rows they drive), as a cvxpy expression, or numbers for numeric X, W."""
        Fb, Gb, Gwb = F[np.ix_(b.states, b.states)], G[np.ix_(b.states, b.inputs)], Gw[np.ix_(b.states, b.disturbances)]
        rows = np.nonzero(np.any(C[:, b.states] != 0, axis=1) | np.any(D[:, b.inputs] != 0, axis=1))[0]
        Cb, Db = C[np.ix_(rows, b.states)], D[np.ix_(rows, b.inputs)]
        nb, pb, qb = len(b.states), len(rows), len(b.disturbances)
        bmat = cp.bmat if isinstance(X, cp.Expression) else np.block
        FX, CX = Fb @ X + Gb @ W, Cb @ X + Db @ W
        L = bmat([[X, FX, Gwb, np.zeros((nb, pb))],
                  [FX.T, X, np.zeros((nb, qb)), CX.T],
                  [Gwb.T, np.zeros((qb, nb)), gamma * np.eye(qb), np.zeros((qb, pb))],
                  [np.zeros((pb, nb)), CX, np.zeros((pb, qb)), gamma * np.eye(pb)]])
        return 0.5 * (L + L.T)

    # 1. each block's least gamma, by one interior-point solve (gamma enters the LMI linearly);
    #    the whole model's is the largest (its closed loop is block-diagonal: its norm is the
    #    largest of the blocks')
    optimal, used_solvers = [], []
    for b in blocks:
        nb = len(b.states)
        X, W, gamma = cp.Variable((nb, nb), symmetric=True), cp.Variable((len(b.inputs), nb)), cp.Variable()
        L = block_lmi(b, X, W, gamma)
        first = cp.Problem(cp.Minimize(gamma), [L >> eps * np.eye(L.shape[0]), X >> eps * np.eye(nb),
                                              X << X_CAP * np.eye(nb)])
        # an inaccurate end counts: the second solve and the certificate check it on the numbers
        used = solve(first, solver, options=CLARABEL_1E7,
                     accept_inaccurate=lambda: gamma.value is not None and np.isfinite(gamma.value))
        if used is None or gamma.value is None:
            raise DesignError(f"hinf: the bounded-real LMI of block {b.label(plant.states)} is infeasible (status "
                              f"{first.status}): no state feedback reaches a finite gamma with these scalings")
        optimal.append(float(gamma.value))
        used_solvers.append(used)
    gamma_opt = max(optimal)
    # 2. gamma GAMMA_MARGIN above the optimum; each block's solution there with the largest
    #    margin t (X bounded): well-conditioned gains, and the achieved norm between the optimum
    #    and gamma (within GAMMA_MARGIN of gamma)
    g = (1 + GAMMA_MARGIN) * gamma_opt
    K_s = np.zeros((m, N))
    Xs, Ws, margins = [], [], []
    for b in blocks:
        nb = len(b.states)
        X, W, t = cp.Variable((nb, nb), symmetric=True), cp.Variable((len(b.inputs), nb)), cp.Variable()
        L = block_lmi(b, X, W, g)
        second = cp.Problem(cp.Maximize(t), [L >> t * np.eye(L.shape[0]), X >> t * np.eye(nb),
                                             X << X_CAP * np.eye(nb), t <= 1.0])
        used = solve(second, solver, options=CLARABEL_1E7,
                     accept_inaccurate=lambda: t.value is not None and t.value > 0)   # checked below
        if used is None or t.value is None or not t.value > 0:
            raise DesignError(f"hinf: no certified solution of block {b.label(plant.states)} at gamma = {g:.4g} "
                              f"(status {second.status})")
        Xs.append(X.value)
        Ws.append(W.value)
        margins.append(float(t.value))
        K_s[np.ix_(b.inputs, b.states)] = -W.value @ np.linalg.inv(X.value)   # u = K x in the LMI; our law is v = -K z
    # certificate, checked on the numbers: each block's LMI, and on the whole model (with the
    # coupling entries the blocks dropped) the spectral radius and the H-infinity norm
    lmi_min = min(float(np.linalg.eigvalsh(block_lmi(b, Xb, Wb, g)).min()) for b, Xb, Wb in zip(blocks, Xs, Ws))
    closed = F - G @ K_s
    rho = spectral_radius(closed)
    achieved = hinf_norm_discrete(closed, Gw, C - D @ K_s)
    if lmi_min <= 0 or rho >= 1 or achieved > g * (1 + 1e-4):
        raise DesignError(f"hinf: certificate fails (LMI min eigenvalue {lmi_min:.2e}, spectral radius {rho:.4f}, "
                          f"achieved norm {achieved:.4g} against gamma {g:.4g})")
    return to_state_feedback(sm, K_s, plant, "hinf", sample_time, delay,
                             certificate={"gamma": g, "gamma_optimal": gamma_opt, "gamma_margin": GAMMA_MARGIN,
                                          "achieved_hinf_norm": achieved, "lmi_min_eigenvalue": lmi_min,
                                          "blocks": [{"states": b.label(plant.states), "gamma_optimal": go,
                                                      "margin": mg} for b, go, mg in zip(blocks, optimal, margins)],
                                          "effort": effort, "input_time_constant": plant.input_time_constant,
                                          "closed_loop": "spectral radius", "value": rho,
                                          "solver": ", ".join(sorted(set(used_solvers))),
                                          "disturbance_bound": dict(zip(plant.disturbances, d_scale.tolist())),
                                          "performance_outputs": list(PERFORMANCE) + [f"effort {v}" for v in VIRTUAL],
                                          "synthesis_time_s": time.perf_counter() - started,
                                          "closed_loop_eigenvalues": [[float(e.real), float(e.imag)]
                                                                      for e in np.linalg.eigvals(closed)]})
