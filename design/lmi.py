"""LMI state feedback: regional pole placement with the kinematic input limits enforced.

On the scaled discrete design model (``design.scaled``), find X = P^-1 > 0 and W = K X with

    [[rho X, F X + G W], [(F X + G W)^T, rho X]] > 0     every closed-loop eigenvalue |z| < rho,
                                                          rho = exp(-decay_rate T)
    [[1, W_i], [W_i^T, X]] >= 0                           |v_i| <= its range on the ellipsoid
                                                          E = {z : z^T X^-1 z <= 1}
    [[1, z_p^T], [z_p, X]] >= 0                           E contains each listed perturbation z_p

Because z^T X^-1 z falls by rho^2 every period, E is invariant: from any initial deviation in
E (so from every listed perturbation) the linear closed loop decays at the rate, and the
commands never reach the kinematic limits.  The margin of the LMIs is maximized; the result
counts only with solver status optimal and the certificate checked on the numbers (LMI
eigenvalues, spectral radius, the peak command over E).  An infeasible specification raises
DesignError naming the constraint that makes it so.
"""
from __future__ import annotations

import math

import numpy as np

from .controller import StateFeedback
from .lmitools import CLARABEL_1E7, decoupled_blocks, solve, sym
from .lqr import DesignError, bryson_weights
from .mixer import VIRTUAL
from .plant import Plant
from .scaled import scaled_model, to_state_feedback

# The input-limit and containment LMIs, which the margin maximization leaves active (eigenvalue
# 0 at the optimum), are asked to hold by this much, so that the solver's roundoff (about 1e-7)
# cannot take them below the certificate's -1e-7.
HARD_MARGIN = 1e-6

DEFAULT_PERTURBATIONS = ({"theta": math.radians(20)}, {"phi": math.radians(20)}, {"psi": math.radians(20)})


def lmi_pole_placement(plant: Plant, sample_time: float, delay: float = 0.0, decay_rate: float = 10.0,
                       perturbations=DEFAULT_PERTURBATIONS, tolerance=None, ranges=None,
                       solver: str | None = None, damping_ratio: float | None = None) -> StateFeedback:
    """decay_rate [1/s]: every closed-loop mode decays at least this fast; perturbations: state
    deviations (SI) the invariant ellipsoid must contain (no command saturation from them).

    damping_ratio: if given, every mode also has at least this damping ratio.  Near z = 1 the
    damping cone of the s-plane maps to the sector with apex 1 and half-angle arccos(zeta)
    (z = e^{sT} ~ 1 + sT), an LMI region (Chilali & Gahinet 1996) imposed with the same X:

        [[sin(a) (M + M^T), cos(a) (M - M^T)], [cos(a) (M^T - M), sin(a) (M + M^T)]] < 0,
        M = (F X + G W) - X.

    Further from z = 1 the cone's image (a log spiral) curves inside the sector, so the damping
    of the closed-loop eigenvalues, s = ln(z)/T, is checked afterwards; if a mode falls short the
    sector is narrowed (a -> 0.85 a) and the design repeated, up to five times."""
    import cvxpy as cp

    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL, tolerance, ranges)
    sm = scaled_model(plant, sample_time, delay, x_scale, v_scale)
    F, G, N, m = sm.F, sm.G, sm.N, sm.m
    rho = math.exp(-decay_rate * sample_time)
    points = []
    for p in perturbations:
        z = np.zeros(N)
        for name, value in p.items():
            i = plant.states.index(name)
            z[i] = value / x_scale[i]
        points.append((p, z))

    # The LMIs are solved per decoupled block (design.lmitools): with X and W block-diagonal each
    # of them splits into the blocks' (the perturbations are single states, each inside one
    # block), and a solution of the whole restricted to a block solves the block's problem.
    blocks = decoupled_blocks(F, G)
    # a virtual control that acts on no state (none of its block) keeps a zero gain
    for p, z in points:
        if not any(np.array_equal(np.nonzero(z)[0], np.intersect1d(np.nonzero(z)[0], b.states)) for b in blocks):
            raise DesignError(f"lmi: the perturbation {p} spans several decoupled blocks")

    def hard(lmis):
        """The input-limit and containment LMIs with the margin the design holds them at (the
        diagnostics below test the same constraints the design failed on)."""
        return [L >> HARD_MARGIN * np.eye(L.shape[0]) for L in lmis]

    class _Block:
        """The cvxpy problem of one block; ``feasible(which)`` with a subset of its constraints."""
        def __init__(self, b):
            nb, mb = len(b.states), len(b.inputs)
            self.b = b
            self.X = cp.Variable((nb, nb), symmetric=True)
            self.W = cp.Variable((mb, nb))
            self.t = cp.Variable()
            Fb, Gb = F[np.ix_(b.states, b.states)], G[np.ix_(b.states, b.inputs)]
            X, W, t = self.X, self.W, self.t
            FX = Fb @ X + Gb @ W
            self.pole = sym(cp.bmat([[rho * X, FX], [FX.T, rho * X]]))
            self.limits = [sym(cp.bmat([[np.ones((1, 1)), W[i:i + 1, :]], [W[i:i + 1, :].T, X]])) for i in range(mb)]
            self.points = [(p, z[b.states]) for p, z in points if np.any(z[b.states])]
            self.contain = [sym(cp.bmat([[np.ones((1, 1)), zb[None, :]], [zb[:, None], X]])) for _, zb in self.points]
            self.base = [X >> t * np.eye(nb), X << 1e3 * np.eye(nb), t <= 1.0, self.pole >> t * np.eye(2 * nb)]
            self.cone = None
            if damping_ratio is not None:
                self.sin_a, self.cos_a = cp.Parameter(value=0.0), cp.Parameter(value=0.0)
                M0 = FX - X
                self.cone = -sym(cp.bmat([[self.sin_a * (M0 + M0.T), self.cos_a * (M0 - M0.T)],
                                          [self.cos_a * (M0.T - M0), self.sin_a * (M0 + M0.T)]]))
                self.base.append(self.cone >> t * np.eye(2 * nb))

        def set_angle(self, a):
            if self.cone is not None:
                self.sin_a.value, self.cos_a.value = math.sin(a), math.cos(a)

        def feasible(self, constraints):
            used = solve(cp.Problem(cp.Maximize(self.t), constraints), solver, options=CLARABEL_1E7)
            return used if used is not None and self.t.value is not None and self.t.value > 0 else None

        def full(self):
            return self.feasible(self.base + hard(self.limits + self.contain))

        def gain(self):
            return -self.W.value @ np.linalg.inv(self.X.value)

    def assemble(problems):
        K = np.zeros((m, N))
        for pb in problems:
            K[np.ix_(pb.b.inputs, pb.b.states)] = pb.gain()
        return K

    def damping_of(K_s):
        """The least damping ratio of the closed-loop modes (z = 0: infinitely damped)."""
        eigs = np.linalg.eigvals(F - G @ K_s)
        s_plane = np.log(eigs[np.abs(eigs) > 1e-12].astype(complex)) / sample_time
        return float(np.min(-s_plane.real / np.abs(s_plane))) if s_plane.size else 1.0

    problems = [_Block(b) for b in blocks]
    solvers = []
    for pb in problems:
        used = pb.full() if damping_ratio is None else None
        if damping_ratio is not None:
            angle = math.acos(damping_ratio)
            for _ in range(6):
                pb.set_angle(angle)
                used = pb.full()
                if used is None:
                    break
                Fb = F[np.ix_(pb.b.states, pb.b.states)] - G[np.ix_(pb.b.states, pb.b.inputs)] @ pb.gain()
                eigs = np.linalg.eigvals(Fb)
                s_plane = np.log(eigs[np.abs(eigs) > 1e-12].astype(complex)) / sample_time
                if not s_plane.size or float(np.min(-s_plane.real / np.abs(s_plane))) >= damping_ratio:
                    break
                angle *= 0.85
            pb.angle = angle
        if used is None:
            where = f" (block {pb.b.label(plant.states)})"
            if pb.feasible(pb.base) is None:
                raise DesignError(f"lmi: the decay rate {decay_rate:g}/s (all eigenvalues inside |z| < {rho:.4f})"
                                  + (f" with the damping ratio {damping_ratio:g}" if damping_ratio is not None else "")
                                  + " cannot be reached by state feedback" + where)
            if pb.feasible(pb.base + hard(pb.limits)) is None:
                raise DesignError(f"lmi: the decay rate {decay_rate:g}/s cannot be reached within the input limits "
                                  f"({', '.join(VIRTUAL[i] for i in pb.b.inputs)} within their ranges)" + where)
            for (p, _), C in zip(pb.points, pb.contain):
                if pb.feasible(pb.base + hard(pb.limits + [C])) is None:
                    raise DesignError(f"lmi: the perturbation {p} cannot be held without saturation at "
                                      f"decay rate {decay_rate:g}/s (input-limit LMIs with its containment)" + where)
            raise DesignError(f"lmi: the perturbations together cannot be held without saturation at decay rate "
                              f"{decay_rate:g}/s" + where)
        solvers.append(used)
    used = ", ".join(sorted(set(solvers)))
    X = np.zeros((N, N))
    for pb in problems:
        X[np.ix_(pb.b.states, pb.b.states)] = pb.X.value
    angle = min(pb.angle for pb in problems) if damping_ratio is not None else None

    Xv = X
    K_s = assemble(problems)
    closed = F - G @ K_s
    # through this module's np, not lmitools.spectral_radius: tests/test_certificate_faults.py
    # injects eigenvalues there
    radius = float(np.max(np.abs(np.linalg.eigvals(closed))))
    mins = [float(np.linalg.eigvalsh(L.value).min()) for pb in problems
            for L in [pb.pole] + ([pb.cone] if pb.cone is not None else []) + pb.limits + pb.contain]
    worst_damping = None
    if damping_ratio is not None:   # the damping of every mode, from s = ln(z) / T
        worst_damping = damping_of(K_s)
        if worst_damping < damping_ratio * (1 - 1e-6):
            raise DesignError(f"lmi: certificate fails (a closed-loop mode has damping {worst_damping:.4f} "
                              f"< {damping_ratio:g})")
    # peak command over the ellipsoid: max_i sqrt(K_i X K_i^T), scaled units (limit 1)
    peak = float(np.max(np.sqrt(np.einsum("ij,jk,ik->i", K_s, Xv, K_s))))
    if radius >= rho or min(mins) < -1e-7 or peak > 1 + 1e-6:
        raise DesignError(f"lmi: certificate fails (spectral radius {radius:.5f} vs {rho:.5f}, "
                          f"LMI min eigenvalue {min(mins):.2e}, peak command {peak:.4f} of its range)")
    return to_state_feedback(sm, K_s, plant, "lmi", sample_time, delay, limit_commands=True, certificate={
        "closed_loop": "spectral radius", "value": radius, "required_radius": rho, "decay_rate": decay_rate,
        "lmi_min_eigenvalue": min(mins), "margin": min(float(pb.t.value) for pb in problems), "solver": used,
        "blocks": [{"states": pb.b.label(plant.states), "margin": float(pb.t.value)} for pb in problems],
        "peak_command_over_ellipsoid": peak, "input_time_constant": plant.input_time_constant,
        "contained_perturbations": [dict(p) for p, _ in points],
        "damping_ratio": damping_ratio, "worst_damping_ratio": worst_damping,
        "damping_sector_half_angle_deg": math.degrees(angle) if damping_ratio is not None else None,
        "closed_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in np.linalg.eigvals(closed)]})
