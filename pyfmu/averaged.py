"""The stroke-averaged right-hand side of the FMU, from Model Exchange calls at frozen states.

With the body state frozen, the FMU's derivatives are evaluated at ``n_phase`` wingbeat phases
spread evenly over one wingbeat and averaged: the right-hand side of the averaged (hover)
dynamics, gravity and rigid-body terms included, without re-implementing any physics here.
"""
from __future__ import annotations

import math
from ctypes import POINTER, c_double
from pathlib import Path
from typing import Mapping

import numpy as np
from fmpy.fmi2 import FMU2Model

from .simulate import BODY_STATES, model_description, set_value, unzipped

COMMANDS = ("frequency", "stroke_amplitude_left", "stroke_amplitude_right", "stroke_offset_left",
            "stroke_offset_right", "aoa_down_left", "aoa_down_right", "aoa_up_left", "aoa_up_right")
DISTURBANCES = ("dist_force_x", "dist_force_y", "dist_force_z",
                "dist_torque_x", "dist_torque_y", "dist_torque_z")


def attitude_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of ZYX Euler angles [rad] (frame kinematics only)."""
    cp, sp = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cs, ss = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cp * ct * cs + sp * st * ss, sp * ct * cs - cp * st * ss,
                     cp * st * cs + sp * ct * ss, cp * ct * ss - sp * st * cs])


def euler_rates(quat: np.ndarray, quat_rate: np.ndarray) -> np.ndarray:
    """d(phi, theta, psi)/dt from a quaternion and its rate (ZYX), by the chain rule."""
    w, x, y, z = quat / np.linalg.norm(quat)
    dw, dx, dy, dz = quat_rate / np.linalg.norm(quat)
    a, b = 2 * (w * x + y * z), 1 - 2 * (x * x + y * y)
    da, db = 2 * (dw * x + w * dx + dy * z + y * dz), -4 * (x * dx + y * dy)
    s = 2 * (w * y - z * x)
    ds = 2 * (dw * y + w * dy - dz * x - z * dx)
    c, d = 2 * (w * z + x * y), 1 - 2 * (y * y + z * z)
    dc, dd = 2 * (dw * z + w * dz + dx * y + x * dy), -4 * (y * dy + z * dz)
    return np.array([(b * da - a * db) / (a * a + b * b), ds / math.sqrt(1 - s * s),
                     (d * dc - c * dd) / (c * c + d * d)])


class AveragedModel:
    """One Model Exchange instance of the FMU for averaged right-hand sides.

    fmu         path of InsectHover.fmu
    parameters  FMU parameter values (SI), e.g. {"n_blade_elements": 8}
    n_phase     phases per wingbeat in the average (the error falls as 1/n_phase^2: the force
                is not smooth at stroke reversal)
    """

    def __init__(self, fmu: str | Path, parameters: Mapping[str, float] | None = None, n_phase: int = 1440):
        self.fmu_path = Path(fmu)
        self.md = model_description(fmu)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.start = {v.name: v.start for v in self.md.modelVariables}
        self.state_names = [d.variable.derivative.name for d in self.md.derivatives]
        self.n_phase = int(n_phase)
        self._index = {n: i for i, n in enumerate(self.state_names)}
        self._fmu = FMU2Model(guid=self.md.guid, unzipDirectory=unzipped(fmu),
                              modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName="averaged")
        self._fmu.instantiate()
        self._fmu.setupExperiment(startTime=0.0)
        self._fmu.enterInitializationMode()
        for name, value in (parameters or {}).items():
            self._set(name, value)
        self._fmu.exitInitializationMode()
        self._fmu.newDiscreteStates()
        self._fmu.enterContinuousTimeMode()
        self.parameters = {n: self.get(n) for n in ("mass", "gravity", "Ixx", "Iyy", "Izz", "Ixz", "wing_length")}
        self.parameters["frequency"] = self.get("frequency")

    def _set(self, name, value):
        set_value(self._fmu, self.md, name, value)

    def get(self, name: str) -> float:
        return self._fmu.getReal([self.vr[name]])[0]

    def close(self) -> None:
        if self._fmu is not None:
            self._fmu.terminate()
            self._fmu.freeInstance()
            self._fmu = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def default_commands(self) -> dict[str, float]:
        return {n: float(self.start[n]) for n in COMMANDS}

    def _state_vector(self, body, commands, disturbances=None) -> tuple[np.ndarray, np.ndarray]:
        """The FMU state vector at wing phase 0 for held body states and commands (filters
        settled), with the inputs set; and the attitude quaternion."""
        b = dict(zip(BODY_STATES, body)) if not isinstance(body, Mapping) else dict(body)
        cmd = {**self.default_commands(), **commands}
        for name in COMMANDS:
            self._fmu.setReal([self.vr[name]], [cmd[name]])
        dist = {n: 0.0 for n in DISTURBANCES}
        dist.update(disturbances or {})
        self._fmu.setReal([self.vr[n] for n in DISTURBANCES], [dist[n] for n in DISTURBANCES])
        x = np.zeros(len(self.state_names))
        for name in ("x", "y", "z", "u", "v", "w", "p", "q", "r"):
            x[self._index[name]] = b.get(name, 0.0)
        quat = attitude_quaternion(b.get("phi", 0.0), b.get("theta", 0.0), b.get("psi", 0.0))
        for k, name in enumerate(("quat_w", "quat_x", "quat_y", "quat_z")):
            x[self._index[name]] = quat[k]
        for name in COMMANDS:
            x[self._index[f"{name}_filtered"]] = cmd[name]
        return x, quat

    def outputs_at(self, phases, body: Mapping[str, float], commands: Mapping[str, float],
                   names=("aero_force_x", "aero_force_y", "aero_force_z",
                          "aero_torque_x", "aero_torque_y", "aero_torque_z")) -> np.ndarray:
        """The FMU's outputs (e.g. the instantaneous aerodynamic loads [N, N m]) at the given
        wing phases [rad] for held body states and commands: array (len(phases), len(names))."""
        x, _ = self._state_vector(body, commands)
        phase_index = self._index["wing_phase"]
        nx = len(x)
        xp = x.ctypes.data_as(POINTER(c_double))
        dx = np.zeros(nx)
        dxp = dx.ctypes.data_as(POINTER(c_double))
        vrs = [self.vr[n] for n in names]
        out = np.zeros((len(phases), len(names)))
        for k, ph in enumerate(phases):
            x[phase_index] = float(ph)
            self._fmu.setContinuousStates(xp, nx)
            self._fmu.getDerivatives(dxp, nx)   # outputs are evaluated with the derivatives
            out[k] = self._fmu.getReal(vrs)
        return out

    def _mean_derivatives(self, body, commands, disturbances=None) -> tuple[np.ndarray, np.ndarray]:
        """The FMU's state derivatives averaged over n_phase wing phases at held body states and
        commands, and the attitude quaternion."""
        x, quat = self._state_vector(body, commands, disturbances)
        phase_index = self._index["wing_phase"]
        nx = len(x)
        xp = x.ctypes.data_as(POINTER(c_double))
        dx = np.zeros(nx)
        dxp = dx.ctypes.data_as(POINTER(c_double))
        total = np.zeros(nx)
        for k in range(self.n_phase):
            x[phase_index] = 2 * math.pi * k / self.n_phase
            self._fmu.setContinuousStates(xp, nx)
            self._fmu.getDerivatives(dxp, nx)
            total += dx
        return total / self.n_phase, quat

    def aero_loads(self, body: Mapping[str, float] | np.ndarray, commands: Mapping[str, float]) -> np.ndarray:
        """Stroke-averaged aerodynamic force [N] and torque about the CG [N m], body axes, at
        held body states and commands: the means of the FMU's d(aero_impulse_*)/dt and
        d(aero_angular_impulse_*)/dt, which are the loads themselves."""
        mean, _ = self._mean_derivatives(body, commands)
        return np.array([mean[self._index[f"aero_{kind}_{a}"]] for kind in ("impulse", "angular_impulse")
                         for a in "xyz"])

    def rhs(self, body: Mapping[str, float] | np.ndarray, commands: Mapping[str, float],
            disturbances: Mapping[str, float] | None = None) -> np.ndarray:
        """Stroke-averaged d/dt of the 12 body states (x..r, Euler-angle rates) [SI].

        body          the 12 body states (dict by name or array in BODY_STATES order)
        commands      the 9 kinematic commands, held (filters settled at them)
        disturbances  dist_force_* [N], dist_torque_* [N m]
        """
        mean, quat = self._mean_derivatives(body, commands, disturbances)
        out = np.array([mean[self._index[n]] for n in ("x", "y", "z", "u", "v", "w")] + [0, 0, 0]
                       + [mean[self._index[n]] for n in ("p", "q", "r")])
        qi = [self._index[n] for n in ("quat_w", "quat_x", "quat_y", "quat_z")]
        out[6:9] = euler_rates(quat, mean[qi])
        return out
