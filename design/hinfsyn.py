"""H-infinity dynamic output feedback from a realistic sensor set, by the Glover-Doyle
synthesis of ``control.hinfsyn`` (SLICOT SB10AD), delivered as a discrete controller that runs
once per controller period with the sensing-plus-actuation delay.

The weighted plant, Bryson-scaled (states / tolerance, virtual controls / range):

    inputs   d / bound        the FMU's disturbance force and torque channels over their bound
             n                sensor noise, one per measurement, y_i = x_i + sigma_i n_i
             v / range        the five virtual controls
    outputs  x_i / tol_i      performance: position, velocity, attitude (PERFORMANCE)
             sqrt(effort) v / range   every virtual control (D12 has full column rank)
             y_i / tol_i      the measurements (D21 = [0, diag(sigma_i / tol_i)]: full row rank)

Sensors (``SENSOR_NOISE``): the angular rates from the halteres, low noise; attitude, velocity
and position from vision (the horizon, optic flow, visual fixation of landmarks), noisier.  The
levels are assumptions (see the table); their ratio sets how fast the controller's estimate
trusts vision over the integrated rates: for a scalar angle with a rate sensor the Kalman
crossover is sigma_rate / sigma_angle [1/s], 57/s with these values.

Two ways to the discrete controller (``method``):

* "bilinear" (default, exact): the weighted plant is the exact discrete model at the controller
  period (zero-order hold, the FMU's 1 ms input lag, the delay as delayed-command states; the
  disturbance held over a period, the noise one value per sample: ``design.scaled``).  It is
  mapped to the w-plane, z = (1 + wT/2) / (1 - wT/2), which maps the unit circle onto the
  imaginary axis: the H-infinity norm and stability are the same on both sides.  hinfsyn's
  synthesis on the w-plane plant, mapped back by Tustin (the same substitution), is a discrete
  H-infinity controller for the exact delayed model: nothing is approximated, no Pade.
* "emulation": the continuous plant with the 1 ms input lag and a first-order lag of time
  constant delay + T/2 standing for the delay and the hold's half-period lag; the continuous
  controller is discretized by Tustin (it maps the controller's stable poles to stable ones and
  its frequency response onto the unit circle without aliasing; zero-order hold would assume
  the measurements held, which they are not).  The delay lag is only in the design: the check
  is on the exact discrete delayed model, and a controller that fails it is refused.

``control.hinfsyn`` starts its bisection at gamma = 1e100 (about 330 halvings, 10-20 s here)
and returns the optimal controller, whose poles run off to 1e10 rad/s (unusable after
discretization).  We call the routine it wraps, ``slycot.sb10ad``: the optimal gamma by
bisection from a finite admissible gamma, then the central controller at gamma_factor times
it.  The certificate is checked on the numbers before a controller is returned: the weighted
loop (w-plane or continuous) is stable and its H-infinity norm, by a refined frequency sweep,
is at most gamma (1e-4 relative); the closed loop on the exact discrete delayed model has
spectral radius < 1 (``design.scaled.closed_loop_on_delayed_model``); for the bilinear method
the discrete weighted loop's norm, by a sweep of the unit circle, is also at most gamma.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .controller import OutputFeedback
from .hinf import PERFORMANCE, hinf_norm_discrete, peak_gain
from .lmitools import spectral_radius
from .lqr import DesignError, bryson_weights, disturbance_scale
from .mixer import VIRTUAL, mixer_matrix
from .plant import Plant
from .scaled import augment_lag, closed_loop_on_delayed_model, scaled_model


# Standard deviation of each measurement (SI), per sample.  All assumed: no measured noise
# figures for these senses are at hand.  Rates: halteres (Coriolis sensing at the wingbeat),
# the low-noise sense; vision: attitude from the horizon, about a fifth of Drosophila's ~5 deg
# ommatidial spacing (Buchner 1976, cited by Sherman & Dickinson 2004), as many ommatidia see
# the horizon; velocity from optic flow, a fifth of the velocity tolerance; position from
# visual fixation, 2 mm (the station keeping the design asks for needs it: without a position
# sensor the position is not detectable).  Flies rely on vision for slow and on the halteres
# for fast rotations (Sherman & Dickinson 2003); the rate/attitude ratio puts the crossover at
# 57/s (9 Hz).
SENSOR_NOISE = {"p": 1.0, "q": 1.0, "r": 1.0,
                "phi": math.radians(1), "theta": math.radians(1), "psi": math.radians(1),
                "u": 0.02, "v": 0.02, "w": 0.02,
                "x": 2e-3, "y": 2e-3, "z": 2e-3}

# Effort weight in the performance output (sqrt(effort) v / range); its recovery times on the
# flapping FMU are in docs/design.md (generated).
DEFAULT_EFFORT = 1.0
# The delivered controller is the central one at this multiple of the optimal gamma: at the
# optimum the controller's poles go to infinity; 1.2 keeps them finite at little cost.
DEFAULT_GAMMA_FACTOR = 1.2
METHODS = ("bilinear", "emulation")


# ---- state-space helpers (plain matrices) ----------------------------------------------------

def discrete_to_w_plane(F, B, C, D, sample_time):
    """The continuous system whose transfer function at w equals the discrete one's at
    z = (1 + wT/2) / (1 - wT/2) (inverse Tustin); F must have no eigenvalue at -1."""
    T = sample_time
    E = np.linalg.inv(F + np.eye(F.shape[0]))
    return ((2 / T) * E @ (F - np.eye(F.shape[0])), (2 / math.sqrt(T)) * E @ B,
            (2 / math.sqrt(T)) * C @ E, D - C @ E @ B)


def tustin(A, B, C, D, sample_time):
    """The discrete system with transfer function C (wI - A)^-1 B + D at w = (2/T)(z-1)/(z+1)."""
    T = sample_time
    n = A.shape[0]
    Minv = np.linalg.inv(np.eye(n) - A * T / 2)
    return (Minv @ (np.eye(n) + A * T / 2), math.sqrt(T) * Minv @ B, math.sqrt(T) * C @ Minv,
            D + C @ Minv @ B * (T / 2))


def lft(plant, controller, n_meas: int, n_con: int):
    """The closed loop of a plant (A, B, C, D) with inputs (w, u) and outputs (z, y) and a
    controller (Ak, Bk, Ck, Dk) from y to u; D22 need not be zero.  Continuous or discrete
    alike.  Returns (A, B, C, D) from w to z, state (plant, controller)."""
    A, B, C, D = plant
    Ak, Bk, Ck, Dk = controller
    nw, nz = B.shape[1] - n_con, C.shape[0] - n_meas
    B1, B2 = B[:, :nw], B[:, nw:]
    C1, C2 = C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    S = np.linalg.inv(np.eye(n_con) - Dk @ D22)          # u = S (Ck xk + Dk C2 x + Dk D21 w)
    Ux, Uk, Uw = S @ Dk @ C2, S @ Ck, S @ Dk @ D21
    Yx, Yk, Yw = C2 + D22 @ Ux, D22 @ Uk, D21 + D22 @ Uw  # y
    Acl = np.block([[A + B2 @ Ux, B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([B1 + B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([C1 + D12 @ Ux, D12 @ Uk])
    Dcl = D11 + D12 @ Uw
    return Acl, Bcl, Ccl, Dcl


def hinf_norm_continuous(A, B, C, D, points_per_decade: int = 60) -> float:
    """sup over w >= 0 of sigma_max(C (jwI - A)^-1 B + D) by a log sweep from 1e-3 of the
    slowest to 1e3 of the fastest pole (and w = 0 and the limit D), refined at the peaks."""
    mags = np.abs(np.linalg.eigvals(A))
    mags = mags[mags > 0]
    lo = math.log10(max(mags.min(), 1e-12)) - 3 if mags.size else -3
    hi = math.log10(mags.max()) + 3 if mags.size else 3
    grid = np.concatenate([[0.0], np.logspace(lo, hi, int((hi - lo) * points_per_decade) + 1)])
    n = A.shape[0]
    peak = peak_gain(lambda w: C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D, grid)
    return max(peak, float(np.linalg.svd(D, compute_uv=False)[0]) if D.size else 0.0)


def _min_singular(M) -> float:
    return float(np.linalg.svd(M, compute_uv=False).min()) if M.size else 0.0


# ---- the synthesis ---------------------------------------------------------------------------

def _sb10ad(A, B, C, D, n_meas, n_con, gamma, job):
    from slycot import sb10ad
    from slycot.exceptions import SlycotArithmeticError
    try:
        out = sb10ad(A.shape[0], B.shape[1], C.shape[0], n_con, n_meas, gamma, A, B, C, D, job=job)
    except SlycotArithmeticError as exc:
        info = getattr(exc, "info", None)
        rank = {1: "[A - jwI, B2; C1, D12] loses column rank on the imaginary axis (a performance output must see "
                   "every integrator)",
                2: "[A - jwI, B1; C2, D21] loses row rank on the imaginary axis",
                3: "D12 has no full column rank (every virtual control must be penalized)",
                4: "D21 has no full row rank (every measurement needs noise)"}
        if info in rank:
            raise DesignError(f"hinfsyn: {rank[info]}") from None
        return None, info
    return out, 0


def synthesize(A, B, C, D, n_meas: int, n_con: int, gamma_factor: float = DEFAULT_GAMMA_FACTOR):
    """(gamma_optimal, gamma, (Ak, Bk, Ck, Dk), rcond): the optimal gamma of the continuous
    H-infinity problem by SB10AD's bisection, started from the first admissible gamma of
    1, 4, 16, ... (so tens, not hundreds, of halvings), then the central controller at
    gamma_factor times it (SB10AD job 4)."""
    if not gamma_factor > 1:
        raise DesignError(f"hinfsyn: gamma_factor = {gamma_factor} must be > 1 (at the optimum the controller "
                          "has poles at infinity)")
    start = 1.0
    while True:
        out, info = _sb10ad(A, B, C, D, n_meas, n_con, start, job=4)
        if out is not None:
            break
        start *= 4.0
        if start > 1e12:
            raise DesignError(f"hinfsyn: no admissible controller up to gamma = 1e12 (SB10AD info {info})")
    out, info = _sb10ad(A, B, C, D, n_meas, n_con, start, job=1)
    if out is None:
        raise DesignError(f"hinfsyn: the gamma bisection failed (SB10AD info {info})")
    gamma_opt = float(out[0])
    gamma = gamma_factor * gamma_opt
    out, info = _sb10ad(A, B, C, D, n_meas, n_con, gamma, job=4)
    if out is None:
        raise DesignError(f"hinfsyn: no controller at gamma = {gamma:.4g} (SB10AD info {info})")
    return gamma_opt, gamma, tuple(out[1:5]), [float(r) for r in out[9]]


def _measured_plant(plant: Plant, measured) -> Plant:
    """The plant without the states that are not measured, which must drive no other state
    (positions, heading: pure integrators): then dropping them is exact for the rest."""
    kept = [s for s in plant.states if s in measured]
    dropped = [s for s in plant.states if s not in measured]
    if dropped and not hasattr(plant, "A"):
        raise DesignError(f"hinfsyn on a one-period map measures every state (sensor_noise lacks {', '.join(dropped)})")
    if dropped:
        i_k, i_d = plant.index(kept), plant.index(dropped)
        if np.any(plant.A[np.ix_(i_k, i_d)] != 0):
            drivers = [dropped[j] for j in range(len(i_d)) if np.any(plant.A[i_k, i_d[j]] != 0)]
            raise DesignError(f"hinfsyn: unmeasured states {', '.join(drivers)} drive measured ones: measure them "
                              "(add them to sensor_noise)")
        return plant.reduced(kept)
    return plant


@dataclass
class WeightedPlant:
    """The weighted, scaled plant of the synthesis.  inputs (d / bound, n, v / range), outputs
    (performance, y / tol); ``continuous`` = (A, B, C, D) handed to SB10AD (the w-plane image of
    ``discrete`` for the bilinear method, the continuous plant for emulation)."""
    continuous: tuple
    discrete: tuple | None          # (F, B, C, D) on the exact delayed model (bilinear only)
    design_plant: Plant             # the plant without unmeasured states
    measured: tuple[str, ...]
    performance: tuple[str, ...]
    x_scale: np.ndarray
    v_scale: np.ndarray
    d_scale: np.ndarray
    noise: dict
    n_meas: int
    n_con: int
    delay_model: dict

    @property
    def n_performance(self) -> int:
        return self.continuous[2].shape[0] - self.n_meas

    def blocks(self, which: str = "continuous") -> dict:
        """D11, D12, D21, D22 of the continuous (synthesis) or the discrete plant."""
        A, B, C, D = getattr(self, which)
        nz, nw = self.n_performance, B.shape[1] - self.n_con
        return {"D11": D[:nz, :nw], "D12": D[:nz, nw:], "D21": D[nz:, :nw], "D22": D[nz:, nw:]}


def _check_specification(plant, sample_time, delay, disturbance_bound, sensor_noise, effort, method) -> dict:
    if method not in METHODS:
        raise DesignError(f"hinfsyn: method {method!r} is not one of {', '.join(METHODS)}")
    if not (sample_time and sample_time > 0):
        raise DesignError(f"hinfsyn: sample_time = {sample_time} s must be positive (the delivered design is discrete)")
    if not delay >= 0:
        raise DesignError(f"hinfsyn: delay = {delay} s must be >= 0")
    if not effort > 0:
        raise DesignError(f"hinfsyn: effort = {effort} must be positive (D12 needs full column rank)")
    disturbance_scale(plant, disturbance_bound, "hinfsyn")
    noise = dict(SENSOR_NOISE if sensor_noise is None else sensor_noise)
    unknown = [s for s in noise if s not in plant.states]
    if unknown:
        raise DesignError(f"hinfsyn: sensor_noise names {', '.join(unknown)}, not plant states")
    bad = [k for k, s in noise.items() if not (math.isfinite(s) and s > 0)]
    if bad:
        raise DesignError(f"hinfsyn: sensor_noise of {', '.join(bad)} must be positive (D21 needs full row rank)")
    return noise


def weighted_plant(plant: Plant, sample_time: float, delay: float = 0.0, disturbance_bound=None, sensor_noise=None,
                   tolerance=None, ranges=None, effort: float = DEFAULT_EFFORT, method: str = "bilinear") -> WeightedPlant:
    """The weighted plant of ``hinfsyn`` (same arguments), Bryson-scaled."""
    noise = _check_specification(plant, sample_time, delay, disturbance_bound, sensor_noise, effort, method)
    design_plant = _measured_plant(plant, noise)
    states = design_plant.states
    x_scale, v_scale = bryson_weights(states, VIRTUAL, tolerance, ranges)
    d_scale = disturbance_scale(plant, disturbance_bound, "hinfsyn")
    n, m, q = len(states), len(VIRTUAL), len(d_scale)
    p = n                                                   # every kept state is measured
    perf = [states.index(s) for s in PERFORMANCE if s in states]
    noise_scaled = np.array([noise[s] for s in states]) / x_scale     # sigma_i / tol_i
    T = sample_time

    def assemble(N, Bd, Bv):
        """(B, C, D) with inputs (d, n, v) and outputs (performance, y) on N states whose first
        n are the scaled body states; Bd, Bv: where the disturbance and the controls enter."""
        C1 = np.vstack([np.eye(N)[perf], np.zeros((m, N))])
        D12 = np.vstack([np.zeros((len(perf), m)), math.sqrt(effort) * np.eye(m)])
        C2 = np.eye(N)[:n]
        D21 = np.hstack([np.zeros((p, q)), np.diag(noise_scaled)])
        nz = C1.shape[0]
        return (np.hstack([Bd, np.zeros((N, p)), Bv]), np.vstack([C1, C2]),
                np.block([[np.zeros((nz, q + p)), D12], [D21, np.zeros((p, m))]]))

    if method == "bilinear":
        sm = scaled_model(design_plant, T, delay, x_scale, v_scale, d_scale)
        discrete = (sm.F, *assemble(sm.N, sm.Gw, sm.G))
        continuous = discrete_to_w_plane(*discrete, T)
        delay_model = {"model": "exact: zero-order hold, input lag and delay as states, mapped to the w-plane"}
    else:
        Sx = np.diag(x_scale)
        A_s = np.linalg.solve(Sx, design_plant.A @ Sx)
        B_s = np.linalg.solve(Sx, design_plant.B @ mixer_matrix(design_plant.inputs) @ np.diag(v_scale))
        Bw_s = np.linalg.solve(Sx, design_plant.Bw @ np.diag(d_scale))
        A_l, B_l = augment_lag(A_s, B_s, design_plant.input_time_constant)      # the FMU's 1 ms lag
        delay_lag = delay + T / 2                                                # delay + hold
        A_d, B_d = augment_lag(A_l, B_l, delay_lag)                              # the delay as a lag
        N = A_d.shape[0]
        discrete = None
        continuous = (A_d, *assemble(N, np.vstack([Bw_s, np.zeros((N - n, q))]), B_d))
        delay_model = {"model": "first-order lag of delay + T/2 in the design plant, Tustin; checked on the exact "
                                "discrete delayed model", "lag_time_constant": delay_lag}
    return WeightedPlant(continuous=continuous, discrete=discrete, design_plant=design_plant, measured=tuple(states),
                         performance=tuple(states[i] for i in perf), x_scale=x_scale, v_scale=v_scale, d_scale=d_scale,
                         noise={s: float(noise[s]) for s in states}, n_meas=p, n_con=m,
                         delay_model=delay_model)


def anti_windup_gain(Ac: np.ndarray, Cc_s: np.ndarray, v_scale: np.ndarray, mixer: np.ndarray):
    """The observer-form anti-windup of a controller w+ = Ac w + Bc y, v = diag(v_scale) (Cc_s w
    + Dc_s y) (Astrom & Rundqwist 1989): w+ += L diag(1/v_scale) mixer^+ (u_applied - u_commanded),
    with L the dual discrete LQR gain of (Ac, Cc_s), so that Ac - L Cc_s is Schur.  While no
    command is clipped the term is zero (the certified linear controller, unchanged); under
    clipping the controller's own dynamics are Ac - L Cc_s, stable even when Ac is not
    (hinfsyn's central controller usually has modes outside the unit circle).  Returns
    (the gain nc x len(inputs), the spectral radius of Ac - L Cc_s)."""
    from scipy.linalg import solve_discrete_are
    nc, m = Ac.shape[0], Cc_s.shape[0]
    if not nc:
        return np.zeros((0, mixer.shape[0])), 0.0
    P = solve_discrete_are(Ac.T, Cc_s.T, np.eye(nc), np.eye(m))
    L = Ac @ P @ Cc_s.T @ np.linalg.inv(np.eye(m) + Cc_s @ P @ Cc_s.T)
    rho = spectral_radius(Ac - L @ Cc_s)
    if not rho < 1:
        raise DesignError(f"hinfsyn: no stable anti-windup (spectral radius of Ac - L Cc {rho:.4f})")
    return L @ np.diag(1 / v_scale) @ np.linalg.pinv(mixer), rho


def hinfsyn(plant: Plant, sample_time: float, delay: float = 0.0, disturbance_bound=None, sensor_noise=None,
            tolerance=None, ranges=None, effort: float = DEFAULT_EFFORT,
            gamma_factor: float = DEFAULT_GAMMA_FACTOR, method: str = "bilinear") -> OutputFeedback:
    """Discrete H-infinity output feedback (module docstring) at sample_time [s] with delay [s].

    disturbance_bound  {disturbance input: bound [N or N m]}, required (``design.hinf``,
                       ``pyfmu.analysis.disturbance_bound``)
    sensor_noise       {state: standard deviation per sample, SI}; its keys are the measured
                       states (default SENSOR_NOISE: all twelve).  Unmeasured states must not
                       drive the others (they are dropped, with their performance outputs).
    tolerance, ranges  Bryson scalings (``design.lqr.bryson_weights``)
    effort             weight of the virtual controls in the performance output
    gamma_factor       the controller is the central one at this multiple of the optimal gamma
    method             "bilinear" (exact discrete design) or "emulation" (module docstring)"""
    started = time.perf_counter()
    wp = weighted_plant(plant, sample_time, delay, disturbance_bound, sensor_noise, tolerance, ranges, effort, method)
    T, p, m = sample_time, wp.n_meas, wp.n_con
    gamma_opt, gamma, Kw, rcond = synthesize(*wp.continuous, p, m, gamma_factor)
    Kd = tustin(*Kw, T)                                   # scaled y -> scaled v, discrete

    # ---- certificate, on the numbers ----
    Acl, Bcl, Ccl, Dcl = lft(wp.continuous, Kw, p, m)
    weighted_max_re = float(np.linalg.eigvals(Acl).real.max())
    achieved = hinf_norm_continuous(Acl, Bcl, Ccl, Dcl)
    ctrl = OutputFeedback(
        design=f"hinfsyn ({method})", states=wp.measured, virtual=VIRTUAL, inputs=plant.inputs,
        mixer=mixer_matrix(plant.inputs), Ac=Kd[0], Bc=Kd[1] @ np.diag(1 / wp.x_scale),
        Cc=np.diag(wp.v_scale) @ Kd[2], Dc=np.diag(wp.v_scale) @ Kd[3] @ np.diag(1 / wp.x_scale),
        sample_time=T, delay=delay, trim_inputs=dict(plant.trim_inputs),
        trim_states=dict(plant.trim_states))
    aw, aw_rho = anti_windup_gain(Kd[0], Kd[2], wp.v_scale, ctrl.mixer)
    ctrl.anti_windup = aw
    closed = np.linalg.eigvals(closed_loop_on_delayed_model(ctrl, wp.design_plant, wp.x_scale, wp.v_scale))
    rho = float(np.max(np.abs(closed)))
    achieved_discrete = None if wp.discrete is None else hinf_norm_discrete(*lft(wp.discrete, Kd, p, m))
    failures = []
    if not weighted_max_re < 0:
        failures.append(f"weighted closed loop not stable (max Re {weighted_max_re:.3g})")
    if not achieved <= gamma * (1 + 1e-4):
        failures.append(f"achieved norm {achieved:.5g} above gamma {gamma:.5g}")
    if achieved_discrete is not None and not achieved_discrete <= gamma * (1 + 1e-4):
        failures.append(f"discrete achieved norm {achieved_discrete:.5g} above gamma {gamma:.5g}")
    if not rho < 1:
        failures.append(f"closed loop on the exact discrete delayed model not stable (spectral radius {rho:.4f})"
                        + ("; the bilinear method designs on that model exactly, or raise the effort"
                           if method == "emulation" else ""))
    if failures:
        raise DesignError(f"hinfsyn ({method}): certificate fails: " + "; ".join(failures))
    blocks = wp.blocks()
    ctrl.certificate = {
        "design_model": getattr(plant, "source", "") or "stroke-averaged linear model",
        "method": method, "gamma_optimal": gamma_opt, "gamma": gamma, "gamma_factor": gamma_factor,
        "achieved_hinf_norm": achieved, "achieved_hinf_norm_discrete": achieved_discrete,
        "weighted_closed_loop_max_real_part": weighted_max_re,
        "closed_loop": "spectral radius", "value": rho,
        "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in closed],
        "controller_order": int(Kd[0].shape[0]),
        "controller_spectral_radius": spectral_radius(Kd[0]),
        "controller_stable": spectral_radius(Kd[0]) < 1,
        "anti_windup": "observer form (Astrom & Rundqwist 1989): w += anti_windup (u_applied - u_commanded); "
                       "under saturation the controller runs as Ac - L Cc (L from the dual Riccati equation)",
        "anti_windup_spectral_radius": aw_rho,
        "D12_min_singular_value": _min_singular(blocks["D12"]), "D21_min_singular_value": _min_singular(blocks["D21"]),
        "rcond": rcond, "effort": effort, "input_time_constant": plant.input_time_constant,
        "delay_model": wp.delay_model, "sensor_noise": wp.noise,
        "disturbance_bound": dict(zip(plant.disturbances, wp.d_scale.tolist())),
        "performance_outputs": list(wp.performance) + [f"effort {v}" for v in VIRTUAL],
        "synthesis_time_s": time.perf_counter() - started,
        "units": "controller state scaled; inputs SI deviations of the listed states; outputs virtual controls [rad]",
    }
    return ctrl
