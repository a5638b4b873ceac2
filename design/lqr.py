"""LQR state feedback for the hover, continuous or discrete at the controller's rate with the
sensing-plus-actuation delay, on a scaled problem (Bryson's rule), gains mapped back to SI."""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_continuous_are, solve_discrete_are

from .controller import StateFeedback
from .mixer import VIRTUAL, mixer_matrix
from .plant import DiscretePlant, Plant
from .scaled import scaled_model, to_state_feedback, unholdable_integrators, with_integrators

# Bryson's rule defaults: the deviation each state may have, the range of each virtual control
STATE_TOLERANCE = {"x": 5e-3, "y": 5e-3, "z": 5e-3, "u": 0.1, "v": 0.1, "w": 0.1,
                   "phi": math.radians(5), "theta": math.radians(5), "psi": math.radians(10),
                   "p": 20.0, "q": 20.0, "r": 20.0}
CONTROL_RANGE = {"collective_amplitude": math.radians(20), "differential_amplitude": math.radians(20),
                 "collective_offset": math.radians(15), "differential_aoa": math.radians(20),
                 "fore_aft_aoa": math.radians(10)}


class DesignError(RuntimeError):
    """A specification that cannot be met; the message says which."""


def disturbance_scale(plant: Plant, disturbance_bound, who: str) -> np.ndarray:
    """The bound of each of the plant's disturbance channels [N or N m], in its order, checked:
    every channel named, positive and finite.  who: the design, for the messages."""
    if disturbance_bound is None:
        raise DesignError(f"{who}: give disturbance_bound {{dist_*: N or N m}} (pyfmu.analysis.disturbance_bound "
                          "measures one, design.hinf.default_disturbance_bound assumes one)")
    missing = [d for d in plant.disturbances if d not in disturbance_bound]
    if missing:
        raise DesignError(f"{who}: disturbance_bound has no value for {', '.join(missing)}")
    bad = [d for d in plant.disturbances if not (np.isfinite(disturbance_bound[d]) and disturbance_bound[d] > 0)]
    if bad:
        raise DesignError(f"{who}: the disturbance bound of {', '.join(bad)} must be positive and finite")
    return np.array([float(disturbance_bound[d]) for d in plant.disturbances])


def bryson_weights(states, virtual=VIRTUAL, tolerance=None, ranges=None):
    tol = {**STATE_TOLERANCE, **(tolerance or {})}
    rng = {**CONTROL_RANGE, **(ranges or {})}
    return np.array([tol[s] for s in states]), np.array([rng[v] for v in virtual])


# The control-effort weight on the Bryson-scaled problem (1: Bryson's rule as it is); its
# recovery times on the flapping FMU are in docs/design.md (generated); smaller weights clip
# the commands more (at 0.1 pitch 40 deg tumbles).
DEFAULT_EFFORT = 1.0

# Integral action: the integral of a position deviation is scaled by tolerance x this time [s]
# (Bryson: one tolerance held for 0.1 s costs as much as one tolerance of any state).  0.1 s is
# the time constant of the slowest modes of the LQR without integrators (about 10/s), so the
# integral acts on the time scale the position loop already has: on the flapping FMU it brings
# a 10%-of-weight side force's offset back to zero within about a second, where 0.5 s leaves
# much of it (docs/design.md, generated).
DEFAULT_INTEGRAL_TIME = 0.1
POSITION = ("x", "y", "z")
# Integral action on the attitude: the pitch and yaw angles, the angles the five virtual controls
# can hold at zero whatever constant torque or force offset the plant has (the steady-state rank
# condition, ``design.scaled.unholdable_integrators``).  The roll angle cannot be held on its
# own: at hover it is set by the side-force balance (the lateral controls make roll and yaw
# torques, not side force), so its integrator is refused.  Without position integrators a
# force offset leaves a position offset, which the recovery criterion does not judge
# (design.recovery: angles and velocities), and the body is not pulled back through the
# velocity band.  Drawn plants of the campaign are not trimmed by the nominal trim commands; the
# proportional LQR then settles with the pitch off by several degrees (docs/campaign.md).
ATTITUDE = ("theta", "psi")
INTEGRAL_SETS = {"position": POSITION, "attitude": ATTITUDE}


def lqr(plant: Plant | DiscretePlant, sample_time: float | None, delay: float = 0.0, tolerance=None, ranges=None,
        effort: float = DEFAULT_EFFORT, integral=(), integral_time: float = DEFAULT_INTEGRAL_TIME) -> StateFeedback:
    """LQR on the virtual controls: Q = I on the states and R = effort * I on the
    Bryson-scaled problem (x / tolerance, v / range).

    sample_time None: continuous, on the plant as it is (no delay, no input lag).  Otherwise
    discrete at that period with zero-order hold, the plant's input lag as states, and the
    delay as states of delayed commands (``design.discrete``); the controller propagates these
    internal states from its own commands.  The certificate (closed-loop eigenvalues, Riccati
    residual) is checked before the controller is returned.

    integral       names of states whose deviation is integrated (discrete design only), e.g.
                   POSITION = ("x", "y", "z"): xi[k+1] = xi[k] + T (x_i[k] - x_i,trim), weighted
                   Q = I after scaling by tolerance x integral_time [s]; a constant disturbance
                   then leaves no steady deviation of those states.  ATTITUDE = ("theta", "psi"):
                   the angles the controls can hold (the drawn plants' trim offsets).  Refused
                   (DesignError naming them) when the controls cannot hold them all at once
                   (``design.scaled.unholdable_integrators``).  Off by default."""
    M = mixer_matrix(plant.inputs)
    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL, tolerance, ranges)
    Sx, Sv = np.diag(x_scale), np.diag(v_scale)
    n, m = len(plant.states), len(VIRTUAL)
    R = effort * np.eye(m)
    integral = tuple(integral or ())
    if sample_time is None:
        if isinstance(plant, DiscretePlant):
            raise DesignError("a continuous LQR needs the continuous plant, not a sampled map")
        A_s = np.linalg.solve(Sx, plant.A @ Sx)
        B_s = np.linalg.solve(Sx, plant.B @ M @ Sv)
        if delay:
            raise DesignError("a continuous LQR takes no delay: give a sample_time for a delayed design")
        if integral:
            raise DesignError("integral action is part of the discrete design: give a sample_time")
        Q = np.eye(n)
        P = solve_continuous_are(A_s, B_s, Q, R)
        K_s = np.linalg.solve(R, B_s.T @ P)
        closed = np.linalg.eigvals(A_s - B_s @ K_s)
        residual = np.linalg.norm(A_s.T @ P + P @ A_s - P @ B_s @ K_s + Q) / np.linalg.norm(Q)
        if not np.all(closed.real < 0):
            raise DesignError(f"continuous LQR: closed loop not stable (max Re {closed.real.max():.3g})")
        stable = float(closed.real.max())
    else:
        sm = scaled_model(plant, sample_time, delay, x_scale, v_scale)
        n_commands = sm.N - n                  # lag and delayed-command states
        if integral:
            unknown = [s for s in integral if s not in plant.states]
            culprits = [] if unknown else unholdable_integrators(sm, plant.states, integral)
            if culprits:
                raise DesignError(f"lqr: the virtual controls cannot hold the integrals of {', '.join(integral)} at "
                                  f"once (steady-state rank condition); drop one of {', '.join(culprits)}"
                                  + (" (the roll angle is set by the side-force balance at hover)"
                                     if "phi" in culprits else ""))
            try:
                sm = with_integrators(sm, plant.states, integral, sample_time, integral_time)
            except ValueError as exc:
                raise DesignError(f"lqr: {exc}") from None
        N = sm.N
        Q = np.zeros((N, N))
        Q[:n, :n] = np.eye(n)
        Q[n:n + n_commands, n:n + n_commands] = 1e-6 * np.eye(n_commands)  # a little weight keeps P definite
        Q[n + n_commands:, n + n_commands:] = np.eye(N - n - n_commands)  # integrators: Bryson-scaled, Q = I
        P = solve_discrete_are(sm.F, sm.G, Q, R)
        K_s = np.linalg.solve(R + sm.G.T @ P @ sm.G, sm.G.T @ P @ sm.F)
        closed = np.linalg.eigvals(sm.F - sm.G @ K_s)
        residual = np.linalg.norm(sm.F.T @ P @ sm.F - P - sm.F.T @ P @ sm.G @ K_s + Q) / np.linalg.norm(Q)
        if not np.max(np.abs(closed)) < 1:
            raise DesignError(f"discrete LQR: closed loop not stable (spectral radius {np.max(np.abs(closed)):.4f})")
        stable = float(np.max(np.abs(closed)))
    if residual > 1e-6:
        raise DesignError(f"LQR: Riccati residual {residual:.2e} too large (ill-conditioned plant?)")
    certificate = {"closed_loop": "spectral radius" if sample_time else "max real part",
                   "value": stable, "riccati_residual": float(residual),
                   "effort": effort, "input_time_constant": plant.input_time_constant,
                   "integral_states": list(integral), "integral_time": integral_time if integral else None,
                   "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in closed]}
    if sample_time is not None:
        return to_state_feedback(sm, K_s, plant, "lqr_integral" if integral else "lqr", sample_time, delay, certificate)
    K = Sv @ K_s @ np.diag(1 / x_scale)
    return StateFeedback(design="lqr", states=plant.states, virtual=VIRTUAL, inputs=plant.inputs, mixer=M,
                         K=K, F_internal=np.zeros((0, 0)), G_internal=np.zeros((0, m)), sample_time=None, delay=0.0,
                         trim_inputs=dict(plant.trim_inputs), trim_states=dict(plant.trim_states),
                         certificate=certificate)
