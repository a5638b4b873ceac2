"""Exact zero-order-hold discretization of dx/dt = A x + B u(t - tau), the delay tau split
into whole and fractional sample periods (no Padé), with the delayed inputs as extra states.

For tau = l T - m, l = ceil(tau / T), 0 <= m < T, the input seen over [kT, kT + T - m) is
u[k-l] and over [kT + T - m, (k+1)T) it is u[k-l+1], so

    x[k+1] = Phi x[k] + Gamma_a u[k-l] + Gamma_b u[k-l+1],
    Phi = e^{AT},  Gamma_b = int_0^m e^{As} ds B,  Gamma_a = e^{Am} int_0^{T-m} e^{As} ds B.

The augmented state is z[k] = (x[k], u[k-l], ..., u[k-1]).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


def _integral(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Ah}, int_0^h e^{As} ds B) from one block matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * h, B * h
    E = expm(M)
    return E[:n, :n], E[:n, n:]


@dataclass
class DelayedDiscrete:
    """z[k+1] = F z[k] + G u[k]; x = z[:n]."""
    F: np.ndarray
    G: np.ndarray
    n_states: int
    n_inputs: int
    whole_periods: int          # l: how many past inputs the state carries
    sample_time: float          # T [s]
    delay: float                # tau [s]


def delay_split(sample_time: float, delay: float) -> tuple[int, float]:
    """(l, m) with delay = l T - m, l = ceil(delay / T), 0 <= m < T (m within 1e-12 T of 0 or
    of T is taken as 0: a delay that is a whole number of periods up to rounding)."""
    if not sample_time > 0:
        raise ValueError(f"sample_time = {sample_time} s must be positive")
    if not delay >= 0:
        raise ValueError(f"delay = {delay} s must be >= 0")
    T = sample_time
    l = math.ceil(delay / T - 1e-12) if delay > 0 else 0
    m = l * T - delay
    if m < 1e-12 * T or m > T * (1 - 1e-12):
        l, m = round(delay / T), 0.0
    return l, m


def discretize(A: np.ndarray, B: np.ndarray, sample_time: float, delay: float = 0.0) -> DelayedDiscrete:
    n, m = B.shape
    T = sample_time
    l, m_len = delay_split(T, delay)
    if l == 0:
        Phi, Gamma = _integral(A, B, T)
        return DelayedDiscrete(F=Phi, G=Gamma, n_states=n, n_inputs=m, whole_periods=0, sample_time=T, delay=0.0)
    Phi = expm(A * T)
    E_m, Gamma_b = _integral(A, B, m_len)         # u[k-l+1] over the last m of the period
    _, I_first = _integral(A, B, T - m_len)       # u[k-l] over the first T - m
    F, G = delayed_layout(Phi, E_m @ I_first, Gamma_b, l)
    return DelayedDiscrete(F=F, G=G, n_states=n, n_inputs=m, whole_periods=l, sample_time=T, delay=delay)


def delayed_layout(Phi: np.ndarray, Gamma_a: np.ndarray, Gamma_b: np.ndarray, l: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) of z[k+1] = F z[k] + G u[k], z = (x, u[k-l], ..., u[k-1]), from one period's
    x[k+1] = Phi x[k] + Gamma_a u[k-l] + Gamma_b u[k-l+1] (l >= 1; for l = 0, F = Phi, G = Gamma_b)."""
    n, m = Gamma_b.shape
    if l == 0:
        return Phi.copy(), Gamma_b.copy()
    N = n + l * m
    F, G = np.zeros((N, N)), np.zeros((N, m))
    F[:n, :n] = Phi
    F[:n, n:n + m] = Gamma_a                      # u[k-l]
    if l == 1:
        G[:n, :] = Gamma_b                        # u[k-l+1] = u[k]
    else:
        F[:n, n + m:n + 2 * m] = Gamma_b          # u[k-l+1]
    for i in range(l - 1):                        # shift register of past inputs
        F[n + i * m:n + (i + 1) * m, n + (i + 1) * m:n + (i + 2) * m] = np.eye(m)
    G[n + (l - 1) * m:, :] = np.eye(m)
    return F, G
