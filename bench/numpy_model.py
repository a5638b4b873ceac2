"""Plain NumPy re-implementation of the InsectHover equations (docs/model.md), with the FMU's
Co-Simulation integrator (Kutta's RK3 for the body near the stroke reversals and flip centres,
Calvo, Montijano & Randez's order 6 on the smooth stretches between them, RK4 where the body's
damping or a command's filter sets the step, the wings' clock exact, steps on a grid in the wing
phase and bounded by the body's damping), for benchmarking and cross-checking.

Written from docs/model.md (as of 2d18846: drag blend and graded steps documented; the phase
steps of "Integration" since); the C sources (fmu_src/) were read only where the document leaves
something open.  The coefficients are the definitions (atan2, sin, cos), not the FMU's table:
the agreement check then also bounds the table's error.  Everything is
vectorized over the two wings (axis 0: left, right) and the blade elements (axis 1); the
29-state vector has the order of ``FMU_STATES`` in ``fmu_src/variables.h`` (see
:data:`STATE_NAMES`).  SI units throughout: m, s, kg, rad.

Points the document leaves open, taken from the C:

1. The phase that sets a sub-step is the wing-phase state at the start of that sub-step
   (model_step in fmu_src/model.c), not the one at the start of the communication step.
2. The default steps_per_wingbeat (80) is only in variables.h / modelDescription.
3. Lift sign: docs s = sign(V_c V_n) (0 when V_c V_n = 0), C +1 for V_c V_n >= 0.  Where they
   differ alpha is 0 or 90 deg and C_L carries the factor ramp(0) = 0: same force.
4. alpha = atan(|V_n| / |V_c|) (docs) vs atan2(|V_n|, |V_c|) (C, and here): equal for V_c != 0.
5. Form only: the docs (and this model) sum dF and (h + r e_s) x dF over the elements; aero.c
   writes V(r) = a + r b and the torque as h x F + sum r (e_s x dF).  Gauss-Jacobi nodes: C by
   Newton iteration (Numerical Recipes gaujac), here scipy.special.roots_jacobi.  With
   air_density = 0 the C skips the aerodynamics, here they come out exactly zero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from scipy.special import roots_jacobi

TWO_PI = 2.0 * math.pi
DEG = math.pi / 180.0
TAPER = 5.0 * DEG     # [rad] width of the C_L ramp and the C_D blend at alpha = 0 and 90 deg
# CS phase steps (docs/model.md, "Integration"): at distance d [rad] from the nearest stroke
# reversal or flip centre the step is 2 pi / N min(0.4 + 0.6 sin d, d / 0.2), at least 0.1 of it
GRADE_BROAD, GRADE_NEAR, GRADE_MIN = 0.4, 0.2, 0.1
# beyond SMOOTH_DISTANCE [rad] of them the steps are SMOOTH_STRETCH times longer (Calvo et al.'s
# order 6), and end no closer than SMOOTH_ENTRY [rad] before the next reversal or flip centre
SMOOTH_DISTANCE, SMOOTH_STRETCH, SMOOTH_ENTRY = 0.13, 5.0, 0.06
SLIVER = 1e-3         # a rough phase nearer than this fraction of the smallest step counts as reached

#: The 29 continuous states, in the order of FMU_STATES (fmu_src/variables.h).
STATE_NAMES = (
    "x", "y", "z", "u", "v", "w",
    "quat_w", "quat_x", "quat_y", "quat_z", "p", "q", "r",
    "wing_phase", "frequency_filtered",
    "stroke_amplitude_left_filtered", "stroke_amplitude_right_filtered",
    "stroke_offset_left_filtered", "stroke_offset_right_filtered",
    "aoa_down_left_filtered", "aoa_down_right_filtered",
    "aoa_up_left_filtered", "aoa_up_right_filtered",
    "aero_impulse_x", "aero_impulse_y", "aero_impulse_z",
    "aero_angular_impulse_x", "aero_angular_impulse_y", "aero_angular_impulse_z",
)
#: The nine filtered kinematic commands (FMU inputs), in the order of their filter states.
COMMAND_NAMES = (
    "frequency",
    "stroke_amplitude_left", "stroke_amplitude_right",
    "stroke_offset_left", "stroke_offset_right",
    "aoa_down_left", "aoa_down_right",
    "aoa_up_left", "aoa_up_right",
)
#: The 12 body states as the FMU outputs them (Euler angles instead of the quaternion).
BODY_STATES = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")

# state indices
I_POS, I_VEL, I_QUAT, I_OMEGA = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)
I_PHASE, I_FILTER = 13, slice(14, 23)
I_IMPULSE, I_ANGULAR_IMPULSE = slice(23, 26), slice(26, 29)
N_STATES = len(STATE_NAMES)

SIDE = np.array([-1.0, 1.0])       # sigma: left wing -1, right wing +1 (axis 0 of wing arrays)
E_Z = np.array([0.0, 0.0, 1.0])


# ------------------------------------------------------------------ small helpers

def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (length 3), broadcasting the others."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def ramp(t):
    """C2 ramp s(t) = t - sin(2 pi t)/(2 pi) from 0 to 1 on t in [0, 1]."""
    return t - np.sin(TWO_PI * t) / TWO_PI


def rotation_matrix(quat: np.ndarray) -> np.ndarray:
    """Body-to-inertial rotation matrix R(q/|q|) of a quaternion (w, x, y, z)."""
    w, x, y, z = quat
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return np.array([
        [1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
        [s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)],
        [s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)],
    ])


def quaternion_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of ZYX Euler angles roll phi, pitch theta, yaw psi [rad]."""
    cp, sp = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cs, ss = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cp * ct * cs + sp * st * ss, sp * ct * cs - cp * st * ss,
                     cp * st * cs + sp * ct * ss, cp * ct * ss - sp * st * cs])


def euler_from_quaternion(quat: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) [rad] of a (not necessarily unit) quaternion."""
    m = rotation_matrix(quat)
    return (math.atan2(m[2, 1], m[2, 2]), -math.asin(min(1.0, max(-1.0, m[2, 0]))),
            math.atan2(m[1, 0], m[0, 0]))


# ------------------------------------------------------------------ aerodynamics

def end_taper(alpha: np.ndarray) -> np.ndarray:
    """Ramp s(alpha/5 deg) below 5 deg, s((90 deg - alpha)/5 deg) above 85 deg, 1 in between."""
    return np.where(alpha < TAPER, ramp(alpha / TAPER),
                    np.where(alpha > 0.5 * np.pi - TAPER, ramp((0.5 * np.pi - alpha) / TAPER), 1.0))


def lift_coefficient(alpha: np.ndarray) -> np.ndarray:
    """Dickinson et al. (1999) lift coefficient, alpha [rad] in [0, pi/2], ramped to 0 within
    5 deg of 0 and 90 deg."""
    return (0.225 + 1.58 * np.sin(2.13 * alpha - 7.20 * DEG)) * end_taper(alpha)


def dickinson_drag(alpha):
    """Dickinson et al. (1999) drag fit C_D = 1.92 - 1.55 cos(2.04 alpha - 9.82 deg), alpha [rad]."""
    return 1.92 - 1.55 * np.cos(2.04 * alpha - 9.82 * DEG)


def drag_coefficient(alpha: np.ndarray) -> np.ndarray:
    """Drag coefficient, alpha [rad] in [0, pi/2]: the Dickinson fit, blended towards its end
    value C_D(0) below 5 deg and C_D(90 deg) above 85 deg, C_D(end) + (C_D - C_D(end)) s(.)."""
    cd = dickinson_drag(alpha)
    low, high = dickinson_drag(0.0), dickinson_drag(0.5 * np.pi)
    return np.where(alpha < TAPER, low + (cd - low) * ramp(alpha / TAPER),
                    np.where(alpha > 0.5 * np.pi - TAPER,
                             high + (cd - high) * ramp((0.5 * np.pi - alpha) / TAPER), cd))


def beta_shape(r1_hat: float, r2_hat: float) -> tuple[float, float]:
    """Exponents (p, q) of the beta chord distribution with area moments r1_hat, r2_hat."""
    k = r1_hat * (1.0 - r1_hat) / (r2_hat ** 2 - r1_hat ** 2) - 1.0
    return r1_hat * k, (1.0 - r1_hat) * k


def blade_elements(n: int, r1_hat: float, r2_hat: float, wing_length: float,
                   wing_area: float) -> tuple[np.ndarray, np.ndarray]:
    """Spanwise positions [m] and areas [m2] of the n Gauss-Jacobi blade elements.

    Weight (1-x)^(q-1) (1+x)^(p-1) on x in (-1, 1), r_hat = (1+x)/2, weights normalized to
    sum 1 and scaled by the wing area; ascending from the hinge."""
    p, q = beta_shape(r1_hat, r2_hat)
    x, w = roots_jacobi(n, q - 1.0, p - 1.0)
    order = np.argsort(x)
    x, w = x[order], w[order]
    return 0.5 * (1.0 + x) * wing_length, w / w.sum() * wing_area


# ------------------------------------------------------------------ the model

@dataclass(frozen=True)
class Model:
    """Parameters and (constant) inputs of one InsectHover instance.

    commands      the nine kinematic commands (COMMAND_NAMES order) [Hz, rad]
    dist_force    disturbance force at the CG, body axes [N]
    dist_torque   disturbance torque, body axes [N m]
    hinge         hinge positions from the CG, (2, 3) [left, right] [m]
    radius, area  blade-element span positions [m] and areas [m2], one wing
    inertia, inertia_inverse   J [kg m2] and its inverse [1/(kg m2)]
    """
    commands: np.ndarray
    dist_force: np.ndarray
    dist_torque: np.ndarray
    mass: float
    gravity: float
    air_density: float
    hinge: np.ndarray
    radius: np.ndarray
    area: np.ndarray
    inertia: np.ndarray
    inertia_inverse: np.ndarray
    rotation_duration: float
    rotation_phase: float
    command_time_constant: float
    steps_per_wingbeat: int
    tethered: bool
    initial_body: Mapping[str, float]
    wing_length: float = 0.0

    @classmethod
    def from_values(cls, v: Mapping[str, float]) -> "Model":
        """Build from FMU variable names -> start values (every parameter and input of the
        FMU, plus the optional initial body state x_start ... r_start and wing_phase_start,
        or by the states' own names x ... r, wing_phase)."""
        ixx, iyy, izz, ixz = v["Ixx"], v["Iyy"], v["Izz"], v["Ixz"]
        inertia = np.array([[ixx, 0.0, -ixz], [0.0, iyy, 0.0], [-ixz, 0.0, izz]])
        hf, hl, hh = v["hinge_forward"], v["hinge_lateral"], v["hinge_height"]
        radius, area = blade_elements(int(v["n_blade_elements"]), v["r1_hat"], v["r2_hat"],
                                      v["wing_length"], v["wing_length"] * v["mean_chord"])
        initial = {k: float(v.get(f"{k}_start", v.get(k, 0.0))) for k in BODY_STATES + ("wing_phase",)}
        return cls(
            commands=np.array([float(v[k]) for k in COMMAND_NAMES]),
            dist_force=np.array([v.get(f"dist_force_{a}", 0.0) for a in "xyz"], float),
            dist_torque=np.array([v.get(f"dist_torque_{a}", 0.0) for a in "xyz"], float),
            mass=v["mass"], gravity=v["gravity"], air_density=v["air_density"],
            hinge=np.array([[hf, -hl, -hh], [hf, hl, -hh]]),
            radius=radius, area=area, inertia=inertia, inertia_inverse=np.linalg.inv(inertia),
            rotation_duration=v["rotation_duration"], rotation_phase=v.get("rotation_phase", 0.0),
            command_time_constant=v["command_time_constant"],
            steps_per_wingbeat=int(v["steps_per_wingbeat"]), tethered=bool(v.get("tethered", False)),
            initial_body=initial, wing_length=v["wing_length"],
        )

    def initial_state(self) -> np.ndarray:
        """The 29-state start vector: body states from the start values, quaternion from the
        Euler angles, filters at their commands, impulses zero."""
        b = self.initial_body
        x = np.zeros(N_STATES)
        x[I_POS] = b["x"], b["y"], b["z"]
        x[I_VEL] = b["u"], b["v"], b["w"]
        x[I_QUAT] = quaternion_from_euler(b["phi"], b["theta"], b["psi"])
        x[I_OMEGA] = b["p"], b["q"], b["r"]
        x[I_PHASE] = b["wing_phase"]
        x[I_FILTER] = self.commands
        return x


def wing_rotation(phase: float, aoa_down: np.ndarray, aoa_up: np.ndarray,
                  duration: float, shift: float) -> np.ndarray:
    """Chord angle eta [rad] from the forward stroke direction, both wings.

    eta = aoa_down in the downstroke, pi - aoa_up in the upstroke; flips with the C2 ramp over
    a phase window 2 pi duration wide centred on each reversal, delayed by 2 pi shift."""
    half = np.pi * duration
    eta_down, eta_up = aoa_down, np.pi - aoa_up
    ph = np.mod(phase - TWO_PI * shift, TWO_PI)
    if ph < half:
        ph += TWO_PI                                   # within the dorsal flip window
    if ph <= np.pi - half:
        return eta_down
    if ph < np.pi + half:                              # ventral reversal, supination
        return eta_down + (eta_up - eta_down) * ramp((ph - (np.pi - half)) / (2.0 * half))
    if ph <= TWO_PI - half:
        return eta_up
    return eta_up + (eta_down - eta_up) * ramp((ph - (TWO_PI - half)) / (2.0 * half))  # pronation


def wing_loads(model: Model, stroke: np.ndarray, stroke_rate: np.ndarray, eta: np.ndarray,
               velocity: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Aerodynamic force [N] and torque about the CG [N m] of both wings, body axes.

    stroke, stroke_rate, eta: (2,) stroke angle [rad], its rate [rad/s], wing rotation [rad];
    velocity [m/s], omega [rad/s]: body velocity and angular velocity, (3,)."""
    sp, cp = np.sin(stroke), np.cos(stroke)
    zero = np.zeros(2)
    e_s = np.stack((sp, SIDE * cp, zero), axis=-1)                 # (2, 3) span
    e_t = np.stack((cp, -SIDE * sp, zero), axis=-1)                # (2, 3) stroke direction
    chord = np.cos(eta)[:, None] * e_t - np.sin(eta)[:, None] * E_Z
    normal = cross(e_s, chord)

    r = model.radius[None, :, None]                                # (1, n, 1)
    arm = model.hinge[:, None, :] + r * e_s[:, None, :]            # (2, n, 3) h + r e_s
    vel = velocity + cross(omega, arm) + r * stroke_rate[:, None, None] * e_t[:, None, :]
    vc = np.einsum("wkj,wj->wk", vel, chord)                       # (2, n)
    vn = np.einsum("wkj,wj->wk", vel, normal)

    speed = np.sqrt(vc * vc + vn * vn)
    alpha = np.arctan2(np.abs(vn), np.abs(vc))
    lift = np.sign(vc * vn) * lift_coefficient(alpha)
    drag = drag_coefficient(alpha)
    k = 0.5 * model.air_density * model.area * speed              # (2, n)
    fc = k * (lift * vn - drag * vc)
    fn = k * (-lift * vc - drag * vn)
    df = fc[..., None] * chord[:, None, :] + fn[..., None] * normal[:, None, :]   # (2, n, 3)
    # per wing, then the pair (as the C does): mirrored wings then cancel exactly
    return df.sum(axis=1).sum(axis=0), cross(arm, df).sum(axis=1).sum(axis=0)


def rhs(model: Model, x: np.ndarray) -> np.ndarray:
    """Time derivative of the 29-state vector (autonomous)."""
    dx = np.empty(N_STATES)
    filt = x[I_FILTER]
    dfilt = (model.commands - filt) / model.command_time_constant
    dx[I_FILTER] = dfilt
    phase, phase_rate = x[I_PHASE], TWO_PI * filt[0]
    dx[I_PHASE] = phase_rate

    amplitude, offset = filt[1:3], filt[3:5]
    cos_ph, sin_ph = math.cos(phase), math.sin(phase)
    stroke = offset - 0.5 * amplitude * cos_ph
    stroke_rate = 0.5 * amplitude * sin_ph * phase_rate + dfilt[3:5] - 0.5 * dfilt[1:3] * cos_ph
    eta = wing_rotation(phase, filt[5:7], filt[7:9], model.rotation_duration, model.rotation_phase)

    vel, omega = x[I_VEL], x[I_OMEGA]
    force, torque = wing_loads(model, stroke, stroke_rate, eta, vel, omega)

    rot = rotation_matrix(x[I_QUAT])
    dx[I_POS] = rot @ vel
    if model.tethered:
        dx[I_VEL] = 0.0
        dx[I_OMEGA] = 0.0
    else:
        dx[I_VEL] = (force + model.dist_force) / model.mass + model.gravity * rot[2] - cross(omega, vel)
        net = torque + model.dist_torque - cross(omega, model.inertia @ omega)
        dx[I_OMEGA] = model.inertia_inverse @ net
    qw, qx, qy, qz = x[I_QUAT]
    p, q, r = omega
    dx[I_QUAT] = (-0.5 * (qx * p + qy * q + qz * r), 0.5 * (qw * p + qy * r - qz * q),
                  0.5 * (qw * q + qz * p - qx * r), 0.5 * (qw * r + qx * q - qy * p))
    dx[I_IMPULSE] = force
    dx[I_ANGULAR_IMPULSE] = torque
    return dx


# ------------------------------------------------------------------ integration

Rhs = Callable[[np.ndarray], np.ndarray]


@dataclass
class Clock:
    """The wings' clock over one sub-step: the phase and the nine filters from (phase0, filter0)
    towards the commands, exactly (docs/model.md, "The wings' clock is exact")."""
    phase0: float
    filter0: np.ndarray
    commands: np.ndarray
    tau: float

    @property
    def settled(self) -> bool:
        return bool(np.all(self.filter0 == self.commands))

    @property
    def transient(self) -> bool:
        """A command still being filtered in, beyond 1e-12 of max(1, |command|)."""
        return bool(np.any(np.abs(self.filter0 - self.commands) > 1e-12 * np.maximum(1.0, np.abs(self.commands))))

    def at(self, t: float) -> tuple[float, np.ndarray]:
        """(phase [rad], filters) at t [s] after the start."""
        f, f0 = self.commands[0], self.filter0[0]
        if self.settled:
            return self.phase0 + TWO_PI * f * t, self.commands.copy()
        decay, rise = math.exp(-t / self.tau), -math.expm1(-t / self.tau)
        return (self.phase0 + TWO_PI * (f * t + (f0 - f) * self.tau * rise),
                self.commands + (self.filter0 - self.commands) * decay)

    def time_for(self, dpsi: float) -> float:
        """Time [s] in which the phase advances by dpsi (Newton, from dpsi / (2 pi f0))."""
        f, f0, tau = self.commands[0], self.filter0[0], self.tau
        if f0 == f:
            return dpsi / (TWO_PI * f)
        t = dpsi / (TWO_PI * f0)
        for _ in range(100):
            g = TWO_PI * (f * t - (f0 - f) * tau * math.expm1(-t / tau)) - dpsi
            nxt = t - g / (TWO_PI * (f + (f0 - f) * math.exp(-t / tau)))
            if not abs(nxt - t) > 1e-15 * t:
                return nxt
            t = nxt
        return t


def with_clock(x: np.ndarray, clock: Clock, t: float) -> np.ndarray:
    """x with its phase and filter states from the clock at t."""
    y = x.copy()
    y[I_PHASE], y[I_FILTER] = clock.at(t)
    return y


def rk4_step(f: Rhs, x: np.ndarray, dt: float, clock: Clock, k1: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of dt [s] of the body states and impulses of dx/dt = f(x), the
    phase and filters exact from the clock at every stage."""
    k1 = f(x) if k1 is None else k1
    k2 = f(with_clock(x + 0.5 * dt * k1, clock, 0.5 * dt))
    k3 = f(with_clock(x + 0.5 * dt * k2, clock, 0.5 * dt))
    k4 = f(with_clock(x + dt * k3, clock, dt))
    return with_clock(x + dt * (k1 / 6.0 + k2 / 3.0 + k3 / 3.0 + k4 / 6.0), clock, dt)


def rk3_step(f: Rhs, x: np.ndarray, dt: float, clock: Clock, k1: np.ndarray | None = None) -> np.ndarray:
    """One step of Kutta's third-order method (Simpson's weights) of dt [s], the clock exact at
    every stage."""
    k1 = f(x) if k1 is None else k1
    k2 = f(with_clock(x + 0.5 * dt * k1, clock, 0.5 * dt))
    k3 = f(with_clock(x + dt * (-k1 + 2.0 * k2), clock, dt))
    return with_clock(x + dt * (k1 / 6.0 + 2.0 * k2 / 3.0 + k3 / 6.0), clock, dt)


#: Calvo, Montijano & Randez (1990), the 6th-order solution of their 6(5) pair (rationals accurate
#: to double precision): nodes c, rows a (the last row is the result's weights, at c = 1: first
#: same as last).
CMR6_C = (0.0, 2 / 15, 1 / 5, 3 / 10, 14 / 25, 19 / 25, 0.9870637639881713, 1.0, 1.0)
CMR6_A = ((), (2 / 15,), (1 / 20, 3 / 20), (3 / 40, 0.0, 9 / 40),
          (86727015 / 196851553, -60129073 / 52624712, 957436434 / 1378352377, 83886832 / 147842441),
          (-86860849 / 45628967, 111022885 / 25716487, 108046682 / 101167669, -141756746 / 36005461,
           73139862 / 60170633),
          (77759591 / 16096467, -49252809 / 6452555, -381680111 / 51572984, 879269579 / 66788831,
           -90453121 / 33722162, 111179552 / 157155827),
          (237564263 / 39280295, -100523239 / 10677940, -265574846 / 27330247, 317978411 / 18988713,
           -124494385 / 35453627, 86822444 / 100138635, -12873523 / 724232625),
          (17572349 / 289262523, 0.0, 57513011 / 201864250, 15587306 / 354501571, 71783021 / 234982865,
           29672000 / 180480167, 65567621 / 127060952, -79074570 / 210557597))


def cmr6_step(f: Rhs, x: np.ndarray, dt: float, clock: Clock, k1: np.ndarray | None = None) -> np.ndarray:
    """One step of Calvo et al.'s method (order 6) of dt [s], the clock exact at every stage; the
    result is the last stage's state."""
    ks = [f(x) if k1 is None else k1]
    for c, row in zip(CMR6_C[1:], CMR6_A[1:]):
        y = with_clock(x + dt * sum(a * k for a, k in zip(row, ks)), clock, c * dt)
        if len(ks) == len(CMR6_A) - 1:
            return y
        ks.append(f(y))
    raise AssertionError("unreachable")


def damping_step(model: "Model", x: np.ndarray, dx: np.ndarray, f: float) -> float:
    """The largest step [s] the body's aerodynamic damping allows (docs/model.md, "The body's
    damping bounds the step too"): k dt (U + A dt) <= 2."""
    if model.tethered or model.air_density <= 0.0:
        return math.inf
    hinge = float(np.linalg.norm(model.hinge[1]))
    moment = float(np.sum(model.area * (hinge + model.radius) ** 2))
    ixx, izz, ixz = model.inertia[0, 0], model.inertia[2, 2], -model.inertia[0, 2]
    i_min = min(0.5 * (ixx + izz) - math.sqrt(0.25 * (ixx - izz) ** 2 + ixz ** 2), model.inertia[1, 1])
    k = model.air_density * 4.0 * max(2.0 * model.area.sum() / model.mass, 2.0 * moment / i_min)
    arm = hinge + model.wing_length
    amplitude = max(model.commands[1], model.commands[2], x[I_FILTER][1], x[I_FILTER][2])
    speed = (np.linalg.norm(x[I_VEL]) + np.linalg.norm(x[I_OMEGA]) * arm
             + math.pi * f * amplitude * model.wing_length)
    accel = np.linalg.norm(dx[I_VEL]) + np.linalg.norm(dx[I_OMEGA]) * arm
    ku = k * speed
    return 4.0 / (ku + math.sqrt(ku * ku + 8.0 * k * accel))


def grade(distance: float) -> float:
    """Phase step as a fraction of the largest, 2 pi / N, at ``distance`` [rad] from the
    nearest stroke reversal or flip centre."""
    g = min(GRADE_BROAD + (1.0 - GRADE_BROAD) * math.sin(distance), distance / GRADE_NEAR)
    return g if g > GRADE_MIN else GRADE_MIN


def half_period_distance(p: float, centre: float) -> float:
    """Distance [rad] of phase p from the nearest of centre + k pi."""
    q = math.fmod(p - centre, math.pi)
    if q < 0.0:
        q += math.pi
    return q if q < 0.5 * math.pi else math.pi - q


def rough_phases(model: Model) -> list[float]:
    """Phases in [0, 2 pi) the steps do not cross: the stroke reversals, the flip-window edges."""
    half, shift = math.pi * model.rotation_duration, TWO_PI * model.rotation_phase
    out = []
    for e in (0.0, math.pi, shift - half, shift + half, shift + math.pi - half, shift + math.pi + half):
        p = math.fmod(e, TWO_PI)
        out.append(p + TWO_PI if p < 0.0 else p)
    return out


def phase_step(model: Model, phase: float) -> tuple[float, bool]:
    """Next phase step [rad] from ``phase``: graded, but ending at the next rough phase if it
    would reach it (within 1e-9), and half way there if it would end closer than that; and
    whether it is a smooth stretch's (order 6, SMOOTH_STRETCH times longer) or RK3's."""
    largest = TWO_PI / model.steps_per_wingbeat
    smallest = GRADE_MIN * largest
    p0 = phase - TWO_PI * math.floor(phase / TWO_PI)
    distance = min(half_period_distance(p0, 0.0), half_period_distance(p0, TWO_PI * model.rotation_phase))
    smooth = distance >= SMOOTH_DISTANCE
    step = largest * grade(distance) * (SMOOTH_STRETCH if smooth else 1.0)
    candidates = [r + turn * TWO_PI for r in rough_phases(model) for turn in (0, 1)]
    if smooth:       # no further than SMOOTH_ENTRY before the next reversal or flip centre
        candidates += [centre + half * math.pi - SMOOTH_ENTRY + turn * TWO_PI
                       for centre in (0.0, TWO_PI * model.rotation_phase) for half in (0, 1) for turn in (0, 1, 2)]
    to_rough = min(p for p in candidates if p > p0 + SLIVER * smallest) - p0
    if step >= to_rough * (1.0 - 1e-9):
        return to_rough, smooth
    return (0.5 * to_rough if step > 0.5 * to_rough else step), smooth


def grid_tolerance(model: Model) -> float:
    """A grid phase within this [rad] (SLIVER of the smallest step) counts as reached."""
    return SLIVER * GRADE_MIN * TWO_PI / model.steps_per_wingbeat


def next_grid_phase(model: Model, phase: float) -> tuple[float, bool]:
    """The grid phase the steps march to from ``phase`` (docs/model.md, "Integration"): the grid
    marches by phase_step from each rough phase; a grid phase within SLIVER of the smallest step
    counts as reached.  Returns it and whether its step is a smooth stretch's."""
    tolerance = grid_tolerance(model)
    base = TWO_PI * math.floor(phase / TWO_PI)
    p0 = phase - base
    g = base + max(r + turn * TWO_PI for r in rough_phases(model) for turn in (-1, 0)
                   if r + turn * TWO_PI <= p0 + tolerance)
    while True:
        step, smooth = phase_step(model, g)
        if g + step > phase + tolerance:
            return g + step, smooth
        g += step


def cs_step(f: Rhs, x: np.ndarray, h: float, model: Model) -> tuple[np.ndarray, int, int]:
    """Advance x by one communication step h [s] (fmi2DoStep): sub-steps of phase_step in time
    (the clock's Newton) to the next grid phase, RK3 near the reversals and flip centres, Calvo et
    al.'s order 6 on the smooth stretches; at most h_max = 1/(f N) (SMOOTH_STRETCH h_max on the smooth stretches) with
    f = max(frequency command, filtered frequency) at the start, the damping's step, tau/4 while
    a command is filtered in (RK4 where either of these sets the step); all of what is left of h
    if within 1e-9 of it, and a limited step half of it if more than half.  Returns (new state, number of sub-steps, right-hand sides evaluated)."""
    f_max = max(model.commands[0], x[I_FILTER][0])
    h_max = 1.0 / (f_max * model.steps_per_wingbeat)
    left, n, n_rhs = h, 0, 0
    tolerance = grid_tolerance(model)
    target, target_smooth = next_grid_phase(model, float(x[I_PHASE]))
    while left > 0.0:
        clock = Clock(float(x[I_PHASE]), x[I_FILTER].copy(), model.commands, model.command_time_constant)
        k1 = f(x)
        if not target - x[I_PHASE] > tolerance:      # on the grid phase: the next one
            step, target_smooth = phase_step(model, x[I_PHASE])
            target = x[I_PHASE] + step
        smooth, limited = target_smooth, False
        dt = min(clock.time_for(target - x[I_PHASE]), h_max * (SMOOTH_STRETCH if smooth else 1.0))
        dt_damping = damping_step(model, x, k1, f_max)
        if dt > dt_damping:          # the damping, not the wingbeat, sets the step: RK4
            dt, smooth, limited = dt_damping, False, True
        if clock.transient and dt > 0.25 * model.command_time_constant:
            dt, smooth, limited = 0.25 * model.command_time_constant, False, True
        if dt >= left * (1.0 - 1e-9):
            dt = left
        elif limited and dt > 0.5 * left:
            dt = 0.5 * left
        x = (cmr6_step if smooth else rk4_step if limited else rk3_step)(f, x, dt, clock, k1)
        left -= dt
        n += 1
        n_rhs += len(CMR6_A) - 1 if smooth else 4 if limited else 3
    return x, n, n_rhs


def integrate(f: Rhs, x0: np.ndarray, times: np.ndarray, model: Model) -> tuple[np.ndarray, int, int]:
    """States (len(times), 29) at the communication points ``times`` [s], starting from x0
    at times[0], the total number of sub-steps and of right-hand sides."""
    states = np.empty((len(times), len(x0)))
    states[0] = x = np.asarray(x0, float)
    total = total_rhs = 0
    for i in range(len(times) - 1):
        x, n, n_rhs = cs_step(f, x, times[i + 1] - times[i], model)
        states[i + 1] = x
        total += n
        total_rhs += n_rhs
    return states, total, total_rhs


def communication_points(stop_time: float, output_interval: float, start_time: float = 0.0) -> np.ndarray:
    """Communication points as FMPy's simulate_fmu makes them: start + k interval [s]."""
    n_out = int(round((stop_time - start_time) / output_interval))
    return start_time + np.arange(n_out + 1) * output_interval


def body_outputs(x: np.ndarray) -> np.ndarray:
    """The 12 body outputs (BODY_STATES order) of a state vector: Euler angles [rad] from the
    quaternion."""
    phi, theta, psi = euler_from_quaternion(x[I_QUAT])
    return np.concatenate((x[I_POS], x[I_VEL], (phi, theta, psi), x[I_OMEGA]))


def simulate(model: Model, stop_time: float, output_interval: float,
             start_time: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Co-Simulation run of this model as FMPy drives the FMU.

    Returns (time [s] (K,), body outputs (K, 12), full states (K, 29), sub-steps, right-hand sides)."""
    times = communication_points(stop_time, output_interval, start_time)
    states, n_steps, n_rhs = integrate(lambda x: rhs(model, x), model.initial_state(), times, model)
    return times, np.array([body_outputs(s) for s in states]), states, n_steps, n_rhs
