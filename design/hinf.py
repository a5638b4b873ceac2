"""H-infinity state feedback by LMI (bounded real lemma), discrete time, on the same exact
model as the LQR (zero-order hold, the delay and the input lag as internal states).

The neglected unsteady aerodynamics enter as the disturbance force and torque channels Bw,
scaled by a bound; the performance outputs are the position, velocity and attitude (scaled by
their tolerances) and the control effort (scaled by the control ranges).  Minimize gamma with

    [[ X,          F X + G W,  Gw,     0         ],
     [ (FX+GW)^T,  X,          0,      (CX+DW)^T ],
     [ Gw^T,       0,          gamma I, 0        ],
     [ 0,          CX + DW,    0,      gamma I   ]]  >= eps I,   X >= eps I,   K = W X^-1,

(||T_zw||_inf < gamma for the closed loop F + G K, C + D K).  First the least gamma roughly,
then, at 1.1 times it, the solution with the largest margin (solved to status optimal).  A result
counts only with the certificate checked afterwards: the eigenvalues of the LMI, the
closed-loop spectral radius, and the H-infinity norm of the closed loop by a frequency sweep.
"""
from __future__ import annotations

import warnings

import numpy as np

from .controller import StateFeedback
from .lmitools import solve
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


def hinf(plant: Plant, sample_time: float, delay: float = 0.0, disturbance_bound=None, tolerance=None,
         ranges=None, effort: float = DEFAULT_EFFORT, eps: float = 1e-6, solver: str | None = None) -> StateFeedback:
    """Discrete H-infinity state feedback on the virtual controls (see the module docstring).

    disturbance_bound  {disturbance input name: bound [N or N m]}, required: the disturbance is
                       w = d / bound, held over each sample period
    effort             weight of the control effort in the performance output (sqrt(effort) v / range)
    """
    import cvxpy as cp

    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL, tolerance, ranges)
    m = len(VIRTUAL)
    d_scale = disturbance_scale(plant, disturbance_bound, "hinf")
    sm = scaled_model(plant, sample_time, delay, x_scale, v_scale, d_scale)
    F, G, Gw = sm.F, sm.G, sm.Gw
    N = F.shape[0]
    perf = [plant.states.index(s) for s in PERFORMANCE]
    C = np.vstack([np.eye(N)[perf], np.zeros((m, N))])
    D = np.vstack([np.zeros((len(perf), m)), np.sqrt(effort) * np.eye(m)])
    p, q = C.shape[0], Gw.shape[1]

    X = cp.Variable((N, N), symmetric=True)
    W = cp.Variable((m, N))

    def lmi_of(gamma):
        FX = F @ X + G @ W
        CX = C @ X + D @ W
        L = cp.bmat([[X, FX, Gw, np.zeros((N, p))],
                     [FX.T, X, np.zeros((N, q)), CX.T],
                     [Gw.T, np.zeros((q, N)), gamma * np.eye(q), np.zeros((q, p))],
                     [np.zeros((p, N)), CX, np.zeros((p, q)), gamma * np.eye(p)]])
        return 0.5 * (L + L.T)

    # 1. the least gamma, roughly (a fast first-order solve: within a few per cent is enough)
    gamma = cp.Variable()
    L = lmi_of(gamma)
    first = cp.Problem(cp.Minimize(gamma), [L >> eps * np.eye(L.shape[0]), X >> eps * np.eye(N)])
    with warnings.catch_warnings():  # an inaccurate first solve is expected and fine
        warnings.simplefilter("ignore")
        try:
            first.solve(solver="SCS", eps=1e-3, max_iters=3000)
        except cp.error.SolverError:
            pass
    if first.status not in ("optimal", "optimal_inaccurate") or gamma.value is None:
        raise DesignError(f"hinf: the bounded-real LMI is infeasible (status {first.status}): no state feedback "
                          "reaches a finite gamma with these scalings")
    # 2. gamma 10% above it, the solution centred (largest margin t, X bounded), solved to
    #    status optimal; if the rough gamma was too low, raise it
    g = 1.1 * float(gamma.value)
    t = cp.Variable()
    for _ in range(6):
        L = lmi_of(g)
        second = cp.Problem(cp.Maximize(t), [L >> t * np.eye(L.shape[0]), X >> t * np.eye(N),
                                             X << 1e3 * np.eye(N), t <= 1.0])
        used = solve(second, solver)
        if used is not None and t.value is not None and t.value > 0:
            break
        g *= 1.1
    else:
        raise DesignError(f"hinf: no certified solution up to gamma = {g:.4g} (status {second.status})")
    lmi = L
    Xv, Wv = X.value, W.value
    K_s = -Wv @ np.linalg.inv(Xv)          # u = K x in the LMI; our law is v = -K z
    # certificate, checked on the numbers
    lmi_val = 0.5 * (lmi.value + lmi.value.T)
    lmi_min = float(np.linalg.eigvalsh(lmi_val).min())
    closed = F - G @ K_s
    rho = float(np.max(np.abs(np.linalg.eigvals(closed))))
    achieved = hinf_norm_discrete(closed, Gw, C - D @ K_s)
    if lmi_min <= 0 or rho >= 1 or achieved > g * (1 + 1e-4):
        raise DesignError(f"hinf: certificate fails (LMI min eigenvalue {lmi_min:.2e}, spectral radius {rho:.4f}, "
                          f"achieved norm {achieved:.4g} against gamma {g:.4g})")
    return to_state_feedback(sm, K_s, plant, "hinf", sample_time, delay,
                             certificate={"gamma": g, "achieved_hinf_norm": achieved, "lmi_min_eigenvalue": lmi_min,
                                      "effort": effort, "input_time_constant": plant.input_time_constant,
                                      "closed_loop": "spectral radius", "value": rho, "solver": used,
                                      "disturbance_bound": dict(zip(plant.disturbances, d_scale.tolist())),
                                      "performance_outputs": list(PERFORMANCE) + [f"effort {v}" for v in VIRTUAL],
                                      "closed_loop_eigenvalues": [[float(e.real), float(e.imag)]
                                                                  for e in np.linalg.eigvals(closed)]})
