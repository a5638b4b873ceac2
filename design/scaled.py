"""The scaled discrete design model shared by the designs, and the way back to SI gains.

States are divided by their tolerances and virtual controls by their ranges (Bryson), the
disturbances by their bounds; the plant's input lag and the delay become internal states
(``design.discrete``), and, for integral action, the integrals of chosen state deviations
(``with_integrators``).  Gains found on this model map back to SI controllers, and any
discrete controller can be closed around it (``closed_loop_on_delayed_model``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controller import StateFeedback
from .discrete import delayed_layout, discretize
from .mixer import VIRTUAL, mixer_matrix
from .plant import DiscretePlant, Plant


def augment_lag(A, B, tau):
    """Add a first-order input lag d(x_f)/dt = (v - x_f) / tau: states (x, x_f), input v."""
    n, m = B.shape
    if tau <= 0:
        return A, B
    Aa = np.zeros((n + m, n + m))
    Aa[:n, :n], Aa[:n, n:], Aa[n:, n:] = A, B, -np.eye(m) / tau
    Ba = np.vstack([np.zeros((n, m)), np.eye(m) / tau])
    return Aa, Ba


@dataclass
class ScaledModel:
    F: np.ndarray            # N x N, z = (x, lag states, delayed commands), all scaled
    G: np.ndarray            # N x m, the virtual controls
    Gw: np.ndarray | None    # N x q, the disturbances held over a period (None: not asked for)
    x_scale: np.ndarray
    v_scale: np.ndarray
    mixer: np.ndarray
    n: int
    m: int
    internal_scale: np.ndarray | None = None   # scales of z[n:] when not all are commands (integrators)

    @property
    def N(self) -> int:
        return self.F.shape[0]

    @property
    def w_scale(self) -> np.ndarray:
        if self.internal_scale is not None:
            return self.internal_scale
        return np.tile(self.v_scale, (self.N - self.n) // self.m)


def scaled_model(plant: Plant | DiscretePlant, sample_time: float, delay: float, x_scale, v_scale,
                 d_scale=None) -> ScaledModel:
    """The scaled discrete model z = (x, lag states, delayed commands) of a continuous plant
    (exact zero-order hold, ``design.discrete``) or of a plant given as its sampled map
    (``DiscretePlant``, which must be at this sample time and delay)."""
    if isinstance(plant, DiscretePlant):
        return scaled_discrete_model(plant, sample_time, delay, x_scale, v_scale, d_scale)
    M = mixer_matrix(plant.inputs)
    n, m = len(plant.states), len(VIRTUAL)
    Sx = np.diag(x_scale)
    A_s = np.linalg.solve(Sx, plant.A @ Sx)
    B_s = np.linalg.solve(Sx, plant.B @ M @ np.diag(v_scale))
    A_l, B_l = augment_lag(A_s, B_s, plant.input_time_constant)
    dd = discretize(A_l, B_l, sample_time, delay)
    Gw = None
    if d_scale is not None:  # disturbances act on the body states, held, undelayed
        Bw_s = np.linalg.solve(Sx, plant.Bw @ np.diag(d_scale))
        Bw_l = np.vstack([Bw_s, np.zeros((A_l.shape[0] - n, Bw_s.shape[1]))])
        dw = discretize(A_l, Bw_l, sample_time, 0.0)
        Gw = np.vstack([dw.G, np.zeros((dd.F.shape[0] - A_l.shape[0], Bw_s.shape[1]))])
    return ScaledModel(F=dd.F, G=dd.G, Gw=Gw, x_scale=np.asarray(x_scale), v_scale=np.asarray(v_scale),
                       mixer=M, n=n, m=m)


def scaled_discrete_model(plant: DiscretePlant, sample_time: float, delay: float, x_scale, v_scale,
                          d_scale=None) -> ScaledModel:
    """The scaled model of a plant given as its sampled map, in the layout of ``scaled_model``
    (body states, lag states in virtual controls, l delayed commands).  The lag states are
    f = M lambda: exact when the lag keeps the range of the mixer M (a lag alike on every
    input, as the FMU's filter), which is checked."""
    T = plant.sample_time
    if abs(sample_time - T) > 1e-9 * T or abs(delay - plant.delay) > 1e-9 * T:
        raise ValueError(f"the sampled plant is for sample_time {T} s and delay {plant.delay} s, not "
                         f"{sample_time} s and {delay} s")
    M = mixer_matrix(plant.inputs)
    Mp = np.linalg.pinv(M)
    n, m = len(plant.states), len(VIRTUAL)
    Sx, Sv = np.diag(x_scale), np.diag(v_scale)
    for name in ("Lag", "Lag_first", "Lag_second"):
        L = getattr(plant, name) @ M
        leak = np.max(np.abs(L - M @ (Mp @ L))) if L.size else 0.0
        if leak > 1e-9 * max(1.0, np.max(np.abs(L))):
            raise ValueError(f"sampled plant: {name} leaves the range of the mixer (by {leak:.2e}): the lag is not "
                             "alike on the inputs")

    def body(Mx):               # body rows, virtual-control columns, scaled
        return np.linalg.solve(Sx, Mx @ M @ Sv)

    def lag(Ml):
        return np.linalg.solve(Sv, Mp @ Ml @ M @ Sv)
    # the plant state of ``design.discrete`` is (x, lag)
    F0 = np.block([[np.linalg.solve(Sx, plant.Phi @ Sx), body(plant.Phi_lag)], [np.zeros((m, n)), lag(plant.Lag)]])
    first = np.vstack([body(plant.Gamma_first), lag(plant.Lag_first)])
    second = np.vstack([body(plant.Gamma_second), lag(plant.Lag_second)])
    # l = 0: u[k] over the whole period (split 0: Gamma_first acts for no time)
    F, G = delayed_layout(F0, first, second, plant.whole_periods)
    N = F.shape[0]
    Gw = None
    if d_scale is not None:
        Gw = np.zeros((N, len(plant.disturbances)))
        Gw[:n] = np.linalg.solve(Sx, plant.Gamma_w @ np.diag(d_scale))
    return ScaledModel(F=F, G=G, Gw=Gw, x_scale=np.asarray(x_scale), v_scale=np.asarray(v_scale),
                       mixer=M, n=n, m=m)


def unholdable_integrators(sm: ScaledModel, states, names) -> list[str]:
    """The named states whose integrators the virtual controls cannot hold at once (empty if
    they can).  Integral action drives the integrated deviations C z to zero in steady state;
    a steady state (z, v) with z = F z + G v and C z = 0 exists and is unique in v for every
    constant disturbance only if [[F - I, G], [C, 0]] has full row rank N + k (the classical
    condition: as many independent integrated outputs as the controls can set, none of them
    a transmission zero at 1).  Deficient: the states whose removal restores the rank (each is
    tied to the others through the plant's own balance, e.g. the roll angle by the side force:
    its integrator fights the one on y and the lateral controls cannot set both)."""
    states = list(states)
    idx = [states.index(s) for s in names]

    def rank_ok(sel):
        k = len(sel)
        C = np.zeros((k, sm.N))
        C[np.arange(k), sel] = 1.0
        S = np.block([[sm.F - np.eye(sm.N), sm.G], [C, np.zeros((k, sm.m))]])
        sv = np.linalg.svd(S, compute_uv=False)
        return S.shape[0] <= S.shape[1] and sv[S.shape[0] - 1] > 1e-9 * sv[0]
    if rank_ok(idx):
        return []
    culprits = [names[j] for j in range(len(idx)) if rank_ok(idx[:j] + idx[j + 1:])]
    return culprits or list(names)


def with_integrators(sm: ScaledModel, states, names, sample_time: float, integral_time: float) -> ScaledModel:
    """The model with integrator states appended: xi[k+1] = xi[k] + T (x_i[k] - x_i,trim) for
    each named state [SI unit of the state x s], scaled by tolerance x integral_time (Bryson:
    a deviation of one tolerance held for integral_time counts as much as one tolerance of any
    state).  The integrators see the plant state, not the commands: in the controller they are
    propagated from the measured state (``StateFeedback.H_internal``)."""
    states = list(states)
    unknown = [s for s in names if s not in states]
    if unknown:
        raise ValueError(f"integral: {', '.join(unknown)} not among the plant states ({', '.join(states)})")
    if len(set(names)) != len(names):
        raise ValueError(f"integral: states named twice in {list(names)}")
    if not (np.isfinite(integral_time) and integral_time > 0):
        raise ValueError(f"integral_time = {integral_time} s must be positive")
    idx = [states.index(s) for s in names]
    N, k = sm.N, len(idx)
    F = np.zeros((N + k, N + k))
    F[:N, :N], F[N:, N:] = sm.F, np.eye(k)
    F[N + np.arange(k), idx] = sample_time / integral_time   # scaled: xi_s += (T / T_i) x_s
    G = np.vstack([sm.G, np.zeros((k, sm.m))])
    Gw = None if sm.Gw is None else np.vstack([sm.Gw, np.zeros((k, sm.Gw.shape[1]))])
    return ScaledModel(F=F, G=G, Gw=Gw, x_scale=sm.x_scale, v_scale=sm.v_scale, mixer=sm.mixer, n=sm.n, m=sm.m,
                       internal_scale=np.concatenate([sm.w_scale, sm.x_scale[idx] * integral_time]))


def to_state_feedback(sm: ScaledModel, K_s: np.ndarray, plant: Plant, design: str, sample_time: float,
                      delay: float, certificate: dict, limit_commands: bool = False) -> StateFeedback:
    """The SI controller of the scaled law v_s = -K_s z_s.  The internal states z[n:] are
    propagated by the controller from its commands (lag, delayed commands) and from the
    measured state where they depend on it (integrators): H_internal.  limit_commands: the
    controller keeps each virtual control within its range (sm.v_scale) at run time."""
    n = sm.n
    Dw = np.diag(sm.w_scale)
    K = np.diag(sm.v_scale) @ K_s @ np.diag(1 / np.concatenate([sm.x_scale, sm.w_scale]))
    internal = sm.N > n
    certificate = {**certificate, "design_model": getattr(plant, "source", "") or
                   "stroke-averaged linear model, exact zero-order hold with the input lag and the delay"}
    H_s = sm.F[n:, :n].copy()   # the lag and delay rows are zero but for the exponential's roundoff
    H_s[np.abs(H_s) <= 1e-12 * np.max(np.abs(sm.F))] = 0.0
    return StateFeedback(design=design, states=plant.states, virtual=VIRTUAL, inputs=plant.inputs, mixer=sm.mixer,
                         K=K, F_internal=Dw @ sm.F[n:, n:] @ np.linalg.inv(Dw) if internal else np.zeros((0, 0)),
                         G_internal=Dw @ sm.G[n:, :] @ np.diag(1 / sm.v_scale) if internal else np.zeros((0, sm.m)),
                         H_internal=Dw @ H_s @ np.diag(1 / sm.x_scale) if internal else np.zeros((0, n)),
                         sample_time=sample_time, delay=delay, trim_inputs=dict(plant.trim_inputs),
                         trim_states=dict(plant.trim_states), certificate=certificate,
                         virtual_limits=sm.v_scale.copy() if limit_commands else None)


def closed_loop_on_delayed_model(controller, plant: Plant, x_scale=None, v_scale=None,
                                 input_gain: float = 1.0) -> np.ndarray:
    """The closed-loop matrix of a discrete controller (anything with ``linear_form``, ``states``,
    ``sample_time`` and ``delay``: StateFeedback, OutputFeedback) on the exact model of the plant
    sampled at its period with its delay (zero-order hold, the input lag, the delay as states;
    Bryson-scaled for conditioning, which leaves the eigenvalues as they are).  State
    (z, w): the plant model's and the controller's; spectral radius < 1 is closed-loop stability.
    input_gain: the plant's commands act input_gain times as strongly as the model says (all
    inputs at once, after the controller: the gain margin's factor, ``design.margins``)."""
    if not controller.sample_time:
        raise ValueError("closed_loop_on_delayed_model: the controller has no sample_time (a continuous design)")
    if tuple(controller.inputs) != tuple(plant.inputs) or tuple(controller.virtual) != VIRTUAL:
        raise ValueError("closed_loop_on_delayed_model: the controller's inputs or virtual controls differ from the plant's")
    if x_scale is None or v_scale is None:
        from .lqr import bryson_weights
        x_scale, v_scale = bryson_weights(plant.states)
    unknown = [s for s in controller.states if s not in plant.states]
    if unknown:
        raise ValueError(f"closed_loop_on_delayed_model: the controller measures {', '.join(unknown)}, not plant states")
    sm = scaled_model(plant, controller.sample_time, controller.delay, x_scale, v_scale)
    idx = [plant.states.index(s) for s in controller.states]
    Cy = np.zeros((len(idx), sm.N))                  # y (SI) from the scaled model state
    Cy[np.arange(len(idx)), idx] = np.asarray(x_scale)[idx]
    A, B, C, D = controller.linear_form()
    # the model's input is v / range, scaled by the plant's input gain
    Gv = float(input_gain) * sm.G @ np.diag(1 / np.asarray(v_scale))
    return np.block([[sm.F + Gv @ D @ Cy, Gv @ C], [B @ Cy, A]])
