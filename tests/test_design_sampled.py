"""The designs on the flapping hover sampled once per wingbeat (the default design model): an
undisturbed hover stays on the orbit (the averaged model's drift kept as a regression), the
H-infinity LMI design's gamma at its optimum (an independent norm and an independent
infeasibility check), reproducible, and hinfsyn's own stability and anti-windup."""
import json
import math
import subprocess
import sys

import cvxpy as cp
import numpy as np
import pytest

from design.hinf import PERFORMANCE, hinf
from design.hinfsyn import hinfsyn
from design.lmitools import decoupled_blocks
from design.lqr import bryson_weights, disturbance_scale, lqr
from design.mixer import VIRTUAL
from design.plant import DiscretePlant
from design.scaled import scaled_model
from design.verify import controller_reference, simulate_closed_loop, with_orbit_reference
from pyfmu import analysis

DELAY = 5e-3


@pytest.fixture(scope="module")
def bound():
    return analysis.disturbance_bound("drosophila")


@pytest.fixture(scope="module")
def hinf_sampled(sampled_plant, bound):
    return hinf(sampled_plant, sampled_plant.sample_time, delay=DELAY, disturbance_bound=bound)


@pytest.fixture(scope="module")
def hinfsyn_sampled(sampled_plant, bound):
    return hinfsyn(sampled_plant, sampled_plant.sample_time, delay=DELAY, disturbance_bound=bound)


@pytest.mark.parametrize("which", ["lqr", "hinf", "hinfsyn"])
def test_an_undisturbed_hover_stays_on_the_orbit(which, sampled_plant, hinf_sampled, hinfsyn_sampled):
    ctrl = {"lqr": lambda: lqr(sampled_plant, sampled_plant.sample_time, delay=DELAY),
            "hinf": lambda: hinf_sampled, "hinfsyn": lambda: hinfsyn_sampled}[which]()
    fmu = analysis.analysis("drosophila").fmu
    run = simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), {}, wingbeats=40)
    assert abs(run.states["w"][-1]) < 1e-4 and np.max(np.abs(run.states["w"])) < 1e-4
    assert abs(run.states["z"][-1]) < 1e-5                                   # m: no climb


def test_the_averaged_design_drifts_off_its_orbit_regression(plant, period):
    """The averaged model's trim is not a hover of the flapping FMU: its orbit climbs at about
    12.7 mm/s, and the averaged LQR, pulled back to station, ends about 12 mm/s off in w."""
    a = analysis.analysis("drosophila")
    ctrl = with_orbit_reference(lqr(plant, period, delay=DELAY), a.fmu, a.species.wing_length)
    assert ctrl.trim_states["w"] == pytest.approx(-0.0127, abs=0.001)       # the orbit at the averaged trim climbs
    run = simulate_closed_loop(ctrl, a.fmu, controller_reference(ctrl), {}, wingbeats=40)
    assert 0.008 < abs(run.states["w"][-1]) < 0.016


def _scaled(plant, bound):
    x_scale, v_scale = bryson_weights(plant.states, VIRTUAL)
    sm = scaled_model(plant, plant.sample_time if hasattr(plant, "Phi") else 1 / plant.trim_inputs["frequency"],
                      DELAY, x_scale, v_scale, disturbance_scale(plant, bound, "test"))
    return sm, x_scale, v_scale


def test_hinf_gamma_is_within_one_percent_of_the_optimum(sampled_plant, hinf_sampled, bound):
    import control
    cert = hinf_sampled.certificate
    assert cert["gamma"] <= 1.01 * cert["gamma_optimal"]
    assert cert["achieved_hinf_norm"] >= 0.99 * cert["gamma"]
    # the controller's own norm, by SLICOT's AB13DD (python-control), independent of the sweep
    sm, x_scale, v_scale = _scaled(sampled_plant, bound)
    N, m = sm.F.shape[0], len(VIRTUAL)
    K_s = np.diag(1 / v_scale) @ hinf_sampled.K @ np.diag(np.concatenate([x_scale, sm.w_scale]))
    perf = [sampled_plant.states.index(s) for s in PERFORMANCE]
    C = np.vstack([np.eye(N)[perf], -math.sqrt(cert["effort"]) * K_s])
    sys_cl = control.ss(sm.F - sm.G @ K_s, sm.Gw, C, 0, sampled_plant.sample_time)
    norm = float(control.norm(sys_cl, p="inf"))
    assert norm == pytest.approx(cert["achieved_hinf_norm"], rel=2e-3)
    assert norm <= cert["gamma"] * (1 + 1e-4)
    # below the optimum the bounded-real LMI (written out here) has no solution: 0.99 gamma_opt on
    # the block that sets it (a solution of the whole restricted to a block solves the block)
    D = np.vstack([np.zeros((len(perf), m)), math.sqrt(cert["effort"]) * np.eye(m)])
    C0 = np.vstack([np.eye(N)[perf], np.zeros((m, N))])
    worst = max(cert["blocks"], key=lambda b: b["gamma_optimal"])
    block = next(b for b in decoupled_blocks(sm.F, sm.G, sm.Gw) if b.label(sampled_plant.states) == worst["states"])
    s, i, d = block.states, block.inputs, block.disturbances
    rows = np.nonzero(np.any(C0[:, s] != 0, axis=1) | np.any(D[:, i] != 0, axis=1))[0]
    F, G, Gw, Cb, Db = sm.F[np.ix_(s, s)], sm.G[np.ix_(s, i)], sm.Gw[np.ix_(s, d)], C0[np.ix_(rows, s)], D[np.ix_(rows, i)]

    def margin(gamma):
        X, W, t = cp.Variable((len(s), len(s)), symmetric=True), cp.Variable((len(i), len(s))), cp.Variable()
        Z = np.zeros
        M = cp.bmat([[X, F @ X + G @ W, Gw, Z((len(s), len(rows)))],
                     [(F @ X + G @ W).T, X, Z((len(s), len(d))), (Cb @ X + Db @ W).T],
                     [Gw.T, Z((len(d), len(s))), gamma * np.eye(len(d)), Z((len(d), len(rows)))],
                     [Z((len(rows), len(s))), Cb @ X + Db @ W, Z((len(rows), len(d))), gamma * np.eye(len(rows))]])
        prob = cp.Problem(cp.Maximize(t), [0.5 * (M + M.T) >> t * np.eye(M.shape[0]), X >> t * np.eye(len(s)),
                                           X << 1e3 * np.eye(len(s)), t <= 1])
        prob.solve(solver="CLARABEL")
        return t.value
    assert margin(0.99 * cert["gamma_optimal"]) < 0
    assert margin(1.01 * cert["gamma_optimal"]) > 0


def test_hinf_gamma_is_reproducible(plant, period, bound):
    """The same gamma to three digits when the problem changes by roundoff (the earlier design's
    rough first solve moved it from 1.81 to 1.88 for a 1e-14 change of the bound)."""
    a = hinf(plant, period, delay=DELAY, disturbance_bound=bound).certificate["gamma"]
    b = hinf(plant, period, delay=DELAY, disturbance_bound={k: v * (1 + 1e-12) for k, v in bound.items()}).certificate["gamma"]
    assert round(a, 3 - int(math.floor(math.log10(a))) - 1) == round(b, 3 - int(math.floor(math.log10(b))) - 1)
    # the least gamma is approached as X tends to singular, so the interior point stops within
    # its tolerance of it at a place that roundoff moves: measured 2e-5 apart, far inside 1e-3
    assert a == pytest.approx(b, rel=1e-4)


def test_hinf_on_the_map_survives_the_maps_own_noise(hinf_sampled, bound):
    """The map comes from finite differences of FMU runs, so the FMU's integration error and
    roundoff move its entries (a cheaper sin and cos, 5e-13 in the states, moved the lateral
    block's least gamma from 1.942 to 1.914, and then the design found no margin at 1.005 times
    it; with the least gamma taken over the same bounded X as the margin, Clarabel still ended
    the margin solve inaccurate, with a positive margin, on one of these maps).  On maps made with
    other integration steps (which move them by about 1e-6, keeping the left-right mirror symmetry
    that decouples the blocks; over 22 step counts the least gamma spread by 3e-5 relative) the
    design must still be certified, with the same least gamma within 2e-4 relative (issue 9's
    reproducibility: three digits)."""
    from pyfmu.sampled import sampled_linear_model, sampled_trim
    a = analysis.analysis("drosophila")
    sp = a.species
    trim = sampled_trim(a.fmu, a.trim.inputs, sp.wing_length)
    base = hinf_sampled.certificate["gamma_optimal"]
    for steps in (432, 608, 688):   # the old first solve failed at 432 and 688, the margin solve at 608
        lm = sampled_linear_model(a.fmu, trim, sp.wing_length, sp.mass, sp.gravity, delay=DELAY,
                                  steps_per_wingbeat=steps)
        plant = DiscretePlant.from_dict(lm.to_dict())
        cert = hinf(plant, plant.sample_time, delay=DELAY, disturbance_bound=bound).certificate
        assert cert["gamma_optimal"] == pytest.approx(base, rel=2e-4), steps


def test_hinfsyn_on_the_map_reports_its_own_stability(hinfsyn_sampled):
    cert = hinfsyn_sampled.certificate
    rho_c = float(np.max(np.abs(np.linalg.eigvals(hinfsyn_sampled.Ac))))
    assert cert["controller_spectral_radius"] == pytest.approx(rho_c, rel=1e-9)
    assert cert["controller_stable"] == (rho_c < 1)
    assert cert["value"] < 1 and "one-period map" in cert["design_model"]


def test_hinfsyn_anti_windup_keeps_the_saturated_controller_bounded(hinfsyn_sampled):
    """With every command held at the trim (all clipped), u_applied - u_commanded = -mixer v and
    the controller runs as Ac - anti_windup mixer Cc: stable, although Ac alone is not."""
    c = hinfsyn_sampled
    saturated = c.Ac - c.anti_windup @ c.mixer @ c.Cc
    assert np.max(np.abs(np.linalg.eigvals(saturated))) == pytest.approx(c.certificate["anti_windup_spectral_radius"], rel=1e-6)
    assert np.max(np.abs(np.linalg.eigvals(saturated))) < 1
    w0 = np.ones(c.n_internal)
    w_aw, w_free = w0.copy(), w0.copy()
    u_trim = np.zeros(len(c.inputs))
    for _ in range(400):
        v, w_next = c.command(np.zeros(len(c.states)), w_aw)
        w_aw = c.conditioned(w_next, u_trim + c.mixer @ v, u_trim)
        w_free = c.Ac @ w_free
    assert np.linalg.norm(w_aw) < 1e-3 * np.linalg.norm(w0)
    if c.certificate["controller_spectral_radius"] > 1:
        assert np.linalg.norm(w_free) > np.linalg.norm(w0)
    # while nothing is clipped the term is zero: the certified linear controller
    w = np.arange(c.n_internal, dtype=float)
    assert np.array_equal(c.conditioned(w, np.ones(len(c.inputs)), np.ones(len(c.inputs))), w)


def hoverfmu(*args):
    proc = subprocess.run([sys.executable, "-m", "pyfmu.cli", *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_cli_designs_on_the_map_by_default_and_on_the_averaged_model_when_asked(tmp_path):
    d = json.loads(hoverfmu("design", "lqr", "--json"))
    assert "one-period map" in d["certificate"]["design_model"] and "frequency" not in d["inputs"]
    assert abs(d["reference"]["w"]) < 1e-3 and abs(d["reference"]["q"]) > 1.0
    av = json.loads(hoverfmu("design", "lqr", "--model", "averaged", "--json"))
    assert "averaged" in av["certificate"]["design_model"]
    assert av["reference"]["w"] == pytest.approx(-0.0127, abs=0.001)     # the orbit at the averaged trim
