"""Independent simulations of a discrete controller against the continuous averaged plant
(SampledPlant) and against a plant given as its one-period map (MapPlant).

The plant dx/dt = A x + B M v_applied + Bw d with the FMU's first-order command lag, the
controller sampling every period, its command applied exactly `delay` later and held (zero-order
hold), integrated segment by segment with matrix exponentials.  Nothing here uses
design.discrete or design.scaled: it checks them.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from design.mixer import mixer_matrix


class SampledPlant:
    def __init__(self, plant, period: float):
        M = mixer_matrix(plant.inputs)
        n, m = len(plant.states), M.shape[1]
        tau = plant.input_time_constant
        A = np.zeros((n + m, n + m))
        A[:n, :n], A[:n, n:], A[n:, n:] = plant.A, plant.B @ M, -np.eye(m) / tau
        B_v = np.vstack([np.zeros((n, m)), np.eye(m) / tau])
        B_d = np.vstack([plant.Bw, np.zeros((m, plant.Bw.shape[1]))])
        self.plant, self.period, self.n, self.m = plant, period, n, m
        self.A, self.B = A, np.hstack([B_v, B_d])
        self._exp = {}

    def _advance(self, y, v, d, h):
        """y after h [s] with v and d constant."""
        key = round(h, 12)
        if key not in self._exp:
            N, k = self.A.shape[0], self.B.shape[1]
            E = expm(np.block([[self.A, self.B], [np.zeros((k, N + k))]]) * h)
            self._exp[key] = (E[:N, :N], E[:N, N:])
        Phi, Gam = self._exp[key]
        return Phi @ y + Gam @ np.concatenate([v, d])

    def run(self, controller, x0, periods: int, disturbance=None, noise=None):
        """The sampled states (periods x n, SI deviations) and virtual commands (periods x m).
        disturbance: (periods x 6) [N, N m], held over each period; noise: (periods x number of
        the controller's measured states), added to what the controller reads."""
        n, m, T = self.n, self.m, self.period
        idx = [self.plant.states.index(s) for s in controller.states]
        y = np.concatenate([np.asarray(x0, float), np.zeros(m)])
        w = np.zeros(controller.n_internal)
        queue, applied = [], np.zeros(m)
        xs, vs = [], []
        for k in range(periods):
            measured = y[:n][idx] + (0 if noise is None else noise[k])
            v, w = controller.command(measured, w)
            xs.append(y[:n].copy())
            vs.append(v)
            d = np.zeros(self.plant.Bw.shape[1]) if disturbance is None else disturbance[k]
            queue.append((k * T + controller.delay, v))
            t, end = k * T, (k + 1) * T
            while queue and queue[0][0] < end - 1e-12 * T:
                due, v_new = queue.pop(0)
                if due > t:
                    y = self._advance(y, applied, d, due - t)
                t, applied = max(t, due), v_new
            y = self._advance(y, applied, d, end - t)
        return np.array(xs), np.array(vs)


class MapPlant:
    """The controller against a ``design.plant.DiscretePlant`` in SI, per-wing inputs: its command
    u = mixer v queued with the delay, the one in effect at the start of a period for the first
    ``split`` seconds and the one that falls due inside it for the rest.  Independent of
    design.scaled (no scaling, no virtual lag states, no shift register)."""

    def __init__(self, plant):
        self.plant, self.M = plant, mixer_matrix(plant.inputs)

    def run(self, controller, x0, periods: int, disturbance=None):
        p, T = self.plant, self.plant.sample_time
        if abs(controller.delay - p.delay) > 1e-12 or abs(controller.sample_time - T) > 1e-12 * T:
            raise ValueError("MapPlant: the controller runs at another sample time or delay than the map")
        idx = [p.states.index(s) for s in controller.states]
        x, f = np.asarray(x0, float).copy(), np.zeros(len(p.inputs))
        w = np.zeros(controller.n_internal)
        queue, applied = [], np.zeros(len(p.inputs))
        xs, vs = [], []
        for k in range(periods):
            v, w = controller.command(x[idx], w)
            xs.append(x.copy())
            vs.append(v)
            queue.append((k * T + controller.delay, self.M @ v))
            while queue and queue[0][0] <= k * T + 1e-12 * T:      # due at the period's start
                applied = queue.pop(0)[1]
            first = second = applied
            while queue and queue[0][0] < (k + 1) * T - 1e-12 * T:  # due within the period
                second = queue.pop(0)[1]
            d = np.zeros(len(p.disturbances)) if disturbance is None else disturbance[k]
            x, f = (p.Phi @ x + p.Phi_lag @ f + p.Gamma_first @ first + p.Gamma_second @ second + p.Gamma_w @ d,
                    p.Lag @ f + p.Lag_first @ first + p.Lag_second @ second)
            applied = second
        return np.array(xs), np.array(vs)
