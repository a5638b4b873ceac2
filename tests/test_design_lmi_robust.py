"""The robust (polytopic) and the peak-bound LMI designs, against independent checks: the
continuous plant simulated by matrix exponentials (tests/sampled_plant.py, no design.discrete),
a scalar plant whose robust decay rate is computed here by hand, and the flapping FMU."""
import dataclasses
import itertools
import json
import math

import numpy as np
import pytest

from design.hinf import default_disturbance_bound
from design.lqr import DesignError, bryson_weights
from design.mixer import VIRTUAL
from design.peak import PEAK_OUTPUTS, peak_bound
from design.plant import DiscretePlant, Plant
from design.robust import robust_decay_rate, robust_pole_placement
from design.verify import SCENARIOS, orbit_reference, simulate_closed_loop
from pyfmu import analysis
from conftest import check_recovery
from sampled_plant import MapPlant, SampledPlant

DELAY = 5e-3
ANGLES = ("phi", "theta", "psi")


def shown(name, value):
    return f"{math.degrees(value):.3g} deg" if name in ANGLES else f"{value:.3g} m/s"


# ----------------------------------------------------------------------------------------------
# robust pole placement over the +-20% box

@pytest.fixture(scope="module")
def robust_controller(plant, period):
    return robust_pole_placement(plant, period, delay=DELAY, decay_rate=20.0, input_limits=True)


def perturbed(plant, delta):
    """The plant with the stability derivatives scaled group by group, written out here from the
    grouping the docs state: translational damping (force rows, velocity columns), rotational
    damping (moment rows, rate columns), speed-rate coupling (the two cross blocks), and all of
    B for the control effectiveness."""
    i = {s: plant.states.index(s) for s in plant.states}
    vel, rate = [i[s] for s in "uvw"], [i[s] for s in "pqr"]
    A = plant.A.copy()
    for (rows, cols), d in (((vel, vel), delta[0]), ((rate, rate), delta[1]), ((rate, vel), delta[2]),
                            ((vel, rate), delta[2])):
        A[np.ix_(rows, cols)] *= 1 + d
    return dataclasses.replace(plant, A=A, B=plant.B * (1 + delta[3]))


def test_robust_certificate(plant, period, robust_controller):
    """The nominal closed loop of the SI controller on the exact delayed model (design.discrete,
    not the design's scaled model) decays at the rate asked for, |z| < exp(-20 T); the
    certificate covers the documented uncertainty groups, and heave sees only its own."""
    from design.discrete import discretize
    from design.mixer import mixer_matrix
    from design.scaled import augment_lag
    rho = math.exp(-20.0 * period)
    A, B = augment_lag(plant.A, plant.B @ mixer_matrix(plant.inputs), plant.input_time_constant)
    dd = discretize(A, B, period, DELAY)
    assert np.max(np.abs(np.linalg.eigvals(dd.F - dd.G @ robust_controller.K))) < rho
    cert = robust_controller.certificate
    assert cert["sample"]["points"] >= 1000
    assert set(cert["groups"]) == {"translational damping", "rotational damping", "speed-rate coupling",
                                   "control effectiveness"}
    # heave has no rates: only its damping Z_w and the control effectiveness act on it
    heave = next(b for b in cert["blocks"] if "w" in b["states"])
    assert set(heave["groups"]) == {"translational damping", "control effectiveness"}


def test_robust_decay_and_limits_over_the_box_on_the_continuous_plant(plant, period, robust_controller):
    """At every vertex of the box and at fresh random points inside it, on the continuous plant
    (hold, delay, lag): from each contained perturbation the virtual commands stay within their
    ranges, and after the first 50 periods the state decays at least at the certified rate."""
    cert = robust_controller.certificate
    rho = cert["required_radius"]
    x_scale, v_scale = bryson_weights(plant.states)
    rng = np.random.default_rng(20240601)
    deltas = [np.array(v) for v in itertools.product((-0.2, 0.2), repeat=4)] + list(rng.uniform(-0.2, 0.2, (8, 4)))
    worst_command, worst_rate = 0.0, 0.0
    for delta in deltas:
        sim = SampledPlant(perturbed(plant, delta), period)
        for p in cert["contained_perturbations"]:
            x0 = np.zeros(len(plant.states))
            for k, v in p.items():
                x0[plant.states.index(k)] = v
            xs, vs = sim.run(robust_controller, x0, 200)
            worst_command = max(worst_command, float(np.max(np.abs(vs) / v_scale)))
            norms = np.linalg.norm(xs / x_scale, axis=1)
            early, late = norms[40:50].max(), norms[190:200].max()
            assert late <= rho ** 150 * early, (delta, p, late / early)
            worst_rate = max(worst_rate, (late / early) ** (1 / 150))
    assert worst_command <= 1 + 1e-9
    print(f"\nrobust on the continuous plant over the box: peak command {worst_command:.3f} of its range, "
          f"slowest decay per period {worst_rate:.4f} (rho {rho:.4f})")


def scalar_plant(a=-5.0, b=-8.0):
    """w' = a w + b (amplitude_left + amplitude_right): one state, the collective amplitude."""
    return Plant(A=np.array([[a]]), B=np.array([[b, b]]), Bw=np.array([[1.0]]), states=("w",),
                 inputs=("stroke_amplitude_left", "stroke_amplitude_right"), disturbances=("dist_force_z",),
                 trim_inputs={"stroke_amplitude_left": 2.0, "stroke_amplitude_right": 2.0}, input_time_constant=0.0)


HEAVE = {"heave damping": ((("w",), ("w",)),)}


def scalar_loop(plant, delta_a, delta_b, T):
    """(f, g): w[k+1] = f w[k] + g v[k] for the collective amplitude v [rad], ZOH, by hand."""
    a, b = plant.A[0, 0] * (1 + delta_a), 2 * plant.B[0, 0] * (1 + delta_b)
    f = math.exp(a * T)
    return f, b * (f - 1) / a


def test_robust_decay_rate_of_a_scalar_plant_by_hand():
    """For one state any X > 0 serves, so the LMIs at the 9 points of the 3 x 3 grid (vertices,
    centre, face centres) hold iff |f_j - g_j K| < rho at every point: the largest rate is
    -ln(min_K max_j |f_j - g_j K|) / T, the minimum at a crossing of two of the lines +-(f_j - g_j K)."""
    plant, T = scalar_plant(), 0.004
    pts = [scalar_loop(plant, da, db, T) for da in (-0.2, 0.0, 0.2) for db in (-0.2, 0.0, 0.2)]
    lines = [(s * f, s * g) for f, g in pts for s in (1, -1)]           # s (f - g K)
    crossings = [(f1 - f2) / (g1 - g2) for (f1, g1), (f2, g2) in itertools.combinations(lines, 2) if g1 != g2]
    r_star = min(max(abs(f - g * k) for f, g in pts) for k in crossings)
    sigma_star = -math.log(r_star) / T
    found = robust_decay_rate(plant, T, uncertainty=0.2, groups=HEAVE, relative_tolerance=0.01)
    assert sigma_star / 1.01 * (1 - 1e-6) <= found["decay_rate"] < sigma_star
    # a design at 90% of it: its gain meets the rate at the 9 points and on a random sample of the
    # box (the discretization is not affine in delta_a), checked here by hand
    c = robust_pole_placement(plant, T, decay_rate=0.9 * sigma_star, groups=HEAVE, input_limits=False, samples=500)
    k = c.K[VIRTUAL.index("collective_amplitude"), 0]
    rho = math.exp(-0.9 * sigma_star * T)
    rng = np.random.default_rng(5)
    for da, db in list(itertools.product((-0.2, 0.0, 0.2), repeat=2)) + list(rng.uniform(-0.2, 0.2, (200, 2))):
        f, g = scalar_loop(plant, da, db, T)
        assert abs(f - g * k) < rho
    with pytest.raises(DesignError, match=r"cannot be held over the \+-20% polytope"):
        robust_pole_placement(plant, T, decay_rate=1.05 * sigma_star, groups=HEAVE, input_limits=False, samples=500)


def test_robust_sample_check_catches_missing_constraint_points(monkeypatch):
    """With the nominal model as the only constraint point, a design above the robust rate of
    the scalar plant (by hand: 404.8/s) passes its LMI; the random sample of the box finds the
    models it misses, adds them as constraint points, and the design is refused."""
    import design.robust as robust
    monkeypatch.setattr(robust, "_points", lambda setup, b: [np.zeros(len(setup.directions))])
    with pytest.raises(DesignError, match=r"cannot be held over the \+-20% polytope"):
        robust.robust_pole_placement(scalar_plant(), 0.004, decay_rate=1.02 * 404.76, groups=HEAVE, samples=500)


def virtual_commands(run, controller):
    """The virtual commands that reached the FMU, from its inputs: v = M^+ (u - u_trim)."""
    u = np.array([run.commands[i] for i in controller.inputs]).T
    u_trim = np.array([controller.trim_inputs[i] for i in controller.inputs])
    return np.linalg.lstsq(controller.mixer, (u - u_trim).T, rcond=None)[0].T


@pytest.mark.parametrize("which,scenario,limit_s", [
    ("robust", "pitch40", 0.25), ("robust", "roll100", 0.35), ("robust", "roll30", 0.25),
    ("peak", "pitch40", 0.25), ("peak", "roll100", 0.5), ("peak", "roll30", 0.25)])
def test_robust_and_peak_recover_the_flapping_fmu(robust_controller, peak_controller, which, scenario, limit_s):
    """The standard pitch and roll perturbations on the flapping FMU, from the orbit at each
    design's trim: back within 2 deg and staying there in the stated time, the virtual commands
    within the control ranges the designs keep (their virtual_limits; none of the FMU inputs
    clipped).  Without those limits both designs lose 100 deg of roll (docs/design.md, "Large
    perturbations")."""
    ctrl = robust_controller if which == "robust" else peak_controller
    a = analysis.analysis("drosophila")
    ref = orbit_reference(a.fmu, ctrl.trim_inputs, a.species.wing_length)
    run = simulate_closed_loop(ctrl, a.fmu, ref, SCENARIOS[scenario], wingbeats=140, name=scenario)
    key = next(iter(SCENARIOS[scenario]))
    check_recovery(run, SCENARIOS[scenario], limit_s)
    assert run.metrics[key]["final_error"] < 1.0
    assert not run.metrics["clipped"]
    assert np.all(np.abs(virtual_commands(run, ctrl)) <= ctrl.virtual_limits * (1 + 1e-9))


def test_robust_bad_specifications_are_named():
    plant = scalar_plant()
    with pytest.raises(DesignError, match="uncertainty"):
        robust_pole_placement(plant, 0.004, uncertainty=1.5, groups=HEAVE)
    with pytest.raises(DesignError, match="names q"):
        robust_pole_placement(plant, 0.004, groups={"pitch damping": ((("q",), ("q",)),)})
    with pytest.raises(DesignError, match="another group"):
        robust_pole_placement(plant, 0.004, groups={**HEAVE, "again": ((("w",), ("w",)),)})


# ----------------------------------------------------------------------------------------------
# the invariant ellipsoid for a peak-bounded disturbance.  The delivered design is on the
# flapping hover sampled once per wingbeat (pyfmu.sampled, the `sampled_plant` fixture); the
# same design on the averaged model is checked on the continuous plant, and its known excess
# on the FMU is kept as the reason for the sampled model.

@pytest.fixture(scope="module")
def bound():
    return analysis.disturbance_bound("drosophila")


@pytest.fixture(scope="module")
def peak_controller(sampled_plant, period, bound):
    return peak_bound(sampled_plant, period, delay=DELAY, disturbance_bound=bound)


@pytest.fixture(scope="module")
def averaged_peak_controller(plant, period, bound):
    return peak_bound(plant, period, delay=DELAY, disturbance_bound=bound)


def impulse_response(sim, controller, states, bound, disturbances, lags=300):
    """h[i][k] = the sampled state k + 1 periods after a pulse of channel i at its bound over the
    first period, per unit of the channel (channels x lags x states), simulated by ``sim``."""
    b = np.array([bound[d] for d in disturbances])
    out = []
    for i in range(len(b)):
        d = np.zeros((lags, len(b)))
        d[0, i] = b[i]
        xs, _ = sim.run(controller, np.zeros(len(states)), lags, disturbance=d)
        out.append(xs[1:])
    return np.array(out)


@pytest.fixture(scope="module")
def impulse(sampled_plant, peak_controller, bound):
    """On the sampled map, by tests/sampled_plant.MapPlant (no design.scaled)."""
    return impulse_response(MapPlant(sampled_plant), peak_controller, sampled_plant.states, bound,
                            sampled_plant.disturbances)


@pytest.fixture(scope="module")
def averaged_impulse(plant, period, averaged_peak_controller, bound):
    """On the continuous averaged plant, by matrix exponentials (no design.discrete)."""
    return impulse_response(SampledPlant(plant, period), averaged_peak_controller, plant.states, bound,
                            plant.disturbances)


def worst_sequence(h, j, horizon):
    """The bang-bang sequence (horizon - 1 periods, per unit of each channel's bound) that
    maximizes state j at sample horizon - 1: w[k] = sign(h[:, horizon - 2 - k, j]); entries
    below 1e-9 of the largest (rounding noise of decoupled channels) count as zero, so that the
    sequence does not depend on the noise."""
    hj = h[:, horizon - 2::-1, j]
    return (np.sign(hj) * (np.abs(hj) > 1e-9 * np.abs(hj).max())).T


@pytest.mark.parametrize("which", ["sampled", "averaged"])
def test_peak_certificate(peak_controller, averaged_peak_controller, bound, impulse, averaged_impulse, which):
    """The guaranteed bound is not vacuous: the exact worst case, the l1 norm of the impulse
    response simulated here (no design.scaled), reaches a fair part of it (and never more:
    linear_battery); the bound is for the measured disturbance bound, in SI with its display
    in degrees."""
    ctrl, h = (peak_controller, impulse) if which == "sampled" else (averaged_peak_controller, averaged_impulse)
    cert = ctrl.certificate
    assert cert["disturbance_bound"] == pytest.approx(bound)
    assert set(cert["guaranteed_bound"]) == set(PEAK_OUTPUTS)
    l1 = np.abs(h).sum(axis=(0, 1))
    for s in PEAK_OUTPUTS:
        j = list(ctrl.states).index(s)
        assert 0.05 * cert["guaranteed_bound"][s] < l1[j] <= cert["guaranteed_bound"][s] * (1 + 1e-9), s
        shown_value = math.degrees(cert["guaranteed_bound"][s]) if s in ANGLES else cert["guaranteed_bound"][s]
        assert cert["guaranteed_bound_display"][s] == pytest.approx(shown_value, rel=1e-12)
    print(f"\npeak ({which}): guaranteed " + ", ".join(f"{s} {shown(s, v)}" for s, v in cert["guaranteed_bound"].items()))


def linear_battery(sim, controller, states, bound, disturbances, h, periods=250):
    """(a) From z = 0 every sampled attitude and velocity stays within the guaranteed bound for
    disturbances with every channel within its bound, held over each period: uniform random,
    random signs every period, bang-bang with random dwell, constant at each corner of the box,
    and the worst case of each output (the bang-bang sequence of the signs of its impulse
    response h).  (b) That worst case reaches the l1 norm of h, the certificate's exact worst
    case (two computations).  Returns the observed / guaranteed ratios per case."""
    g = controller.certificate["guaranteed_bound"]
    out = [list(states).index(s) for s in PEAK_OUTPUTS]
    b = np.array([bound[d] for d in disturbances])
    q, P = len(b), periods
    rng = np.random.default_rng(11)
    cases = {"uniform random": [rng.uniform(-1, 1, (P, q)) for _ in range(30)],
             "random signs": [rng.choice([-1.0, 1.0], (P, q)) for _ in range(30)],
             "bang-bang, random dwell": [np.repeat(rng.choice([-1.0, 1.0], (P, q)), rng.geometric(0.1, P), axis=0)[:P]
                                         for _ in range(30)],
             "constant, box corners": [np.tile(c, (P, 1)) for c in itertools.product((-1.0, 1.0), repeat=q)],
             "worst case per output": [np.vstack([s * worst_sequence(h, j, P), np.zeros((1, q))])
                                       for j in out for s in (1, -1)]}
    ratios = {}
    limit = np.array([g[s] for s in PEAK_OUTPUTS])
    for name, sequences in cases.items():
        worst = np.zeros(len(out))
        for w in sequences:
            xs, _ = sim.run(controller, np.zeros(len(states)), P, disturbance=w * b)
            worst = np.maximum(worst, np.max(np.abs(xs[:, out]), axis=0))
        ratios[name] = dict(zip(PEAK_OUTPUTS, worst / limit))
        assert np.all(worst <= limit * (1 + 1e-9)), (name, ratios[name])
    l1 = np.abs(h[:, :P - 1, :]).sum(axis=(0, 1))
    for j, s in zip(out, PEAK_OUTPUTS):
        assert l1[j] == pytest.approx(controller.certificate["worst_case_peak"][s], rel=1e-6)
    return ratios


def test_peak_bound_holds_on_the_sampled_map(sampled_plant, peak_controller, bound, impulse):
    """The delivered design on its own model, simulated apart from design.scaled."""
    ratios = linear_battery(MapPlant(sampled_plant), peak_controller, sampled_plant.states, bound,
                            sampled_plant.disturbances, impulse)
    print("\npeak, observed / guaranteed on the sampled map:")
    for name, r in ratios.items():
        print(f"  {name:<26}" + "".join(f"  {s} {v:.3f}" for s, v in r.items()))


def test_averaged_peak_bound_holds_on_the_continuous_plant(plant, period, averaged_peak_controller, bound,
                                                           averaged_impulse):
    """The design on the averaged model, on the continuous plant with hold, delay and lag."""
    ratios = linear_battery(SampledPlant(plant, period), averaged_peak_controller, plant.states, bound,
                            plant.disturbances, averaged_impulse)
    print("\naveraged peak design, observed / guaranteed on the continuous plant:")
    for name, r in ratios.items():
        print(f"  {name:<26}" + "".join(f"  {s} {v:.3f}" for s, v in r.items()))


def fmu_run(controller, bound, names, sequence, wingbeats):
    """The controller on the flapping FMU from the periodic orbit at its trim inputs, channel i
    at bound_i * sequence(k)[i] over period k."""
    a = analysis.analysis("drosophila")
    reference = orbit_reference(a.fmu, controller.trim_inputs, a.species.wing_length)
    T = controller.sample_time
    dist = {d: (lambda t, i=i, b=bound[d]: b * sequence(int(math.floor(t / T + 1e-9)))[i]) for i, d in enumerate(names)}
    return simulate_closed_loop(controller, a.fmu, reference, {}, wingbeats=wingbeats, disturbance=dist)


CHANNELS = ("dist_force_x", "dist_force_y", "dist_force_z", "dist_torque_x", "dist_torque_y", "dist_torque_z")
STEP_CASES = ([f"{d} {s}" for d in CHANNELS for s in "+-"] + ["all +", "all -"]
              + [f"worst step {o} {s}" for o in PEAK_OUTPUTS for s in "+-"])


def step_signs(case, h, states):
    if case.startswith("worst step"):   # the box corner whose linear step response peaks highest in it
        _, _, out, sign = case.split()
        step = np.cumsum(h[:, :, list(states).index(out)], axis=1)       # channels x lags
        k = int(np.argmax(np.abs(step).sum(axis=0)))
        return np.sign(step[:, k]) * (np.abs(step[:, k]) > 1e-9 * np.abs(step[:, k]).max()) * (1 if sign == "+" else -1)
    if case.startswith("all"):
        return np.ones(len(CHANNELS)) * (1 if case.endswith("+") else -1)
    d, sign = case.split()
    return np.eye(len(CHANNELS))[CHANNELS.index(d)] * (1 if sign == "+" else -1)


@pytest.mark.parametrize("case", STEP_CASES)
def test_peak_bound_holds_on_the_flapping_fmu(sampled_plant, peak_controller, bound, impulse, case):
    """(c) On the nonlinear flapping FMU, from the orbit, steps at the bound: each channel alone
    with either sign, all together with either sign, and for each output the corner of the box
    whose linear step response peaks highest in it, with both signs.  The sampled deviation of
    every attitude and velocity from the orbit stays below the guaranteed bound."""
    g = peak_controller.certificate["guaranteed_bound"]
    assert tuple(sampled_plant.disturbances) == CHANNELS
    c = step_signs(case, impulse, sampled_plant.states)
    run = fmu_run(peak_controller, bound, CHANNELS, lambda k: c, 150)
    r = {s: float(np.max(np.abs(run.states[s]))) / g[s] for s in PEAK_OUTPUTS}
    print(f"\npeak on the FMU, {case}, observed / guaranteed:" + "".join(f"  {s} {v:.3f}" for s, v in r.items()))
    assert not run.metrics["clipped"]
    assert max(r.values()) < 1, r


def test_peak_bound_on_the_flapping_fmu_worst_case_sequences(sampled_plant, peak_controller, bound, impulse):
    """The worst case of each output on the sampled map (its bang-bang sequence, 120 periods,
    either sign) on the flapping FMU: all six outputs stay below their bounds, measured from the
    orbit.  The fly left alone stays on the orbit (the sampled trim does not drift)."""
    g = peak_controller.certificate["guaranteed_bound"]
    H = 121
    rest = fmu_run(peak_controller, bound, CHANNELS, lambda k: np.zeros(len(CHANNELS)), H + 19)
    assert max(float(np.max(np.abs(rest.states[s]))) / g[s] for s in PEAK_OUTPUTS) < 1e-5
    rows = []
    for s_out in PEAK_OUTPUTS:
        seq = worst_sequence(impulse, sampled_plant.states.index(s_out), H)
        for sign in (1, -1):
            run = fmu_run(peak_controller, bound, CHANNELS,
                          lambda k, seq=seq, sign=sign: sign * seq[k] if k < len(seq) else np.zeros(len(CHANNELS)), H + 19)
            rows.append((f"worst {s_out} {'+' if sign > 0 else '-'}",
                         {s: float(np.max(np.abs(run.states[s]))) / g[s] for s in PEAK_OUTPUTS}))
    print("\npeak on the flapping FMU, worst-case sequences of the sampled map, observed / guaranteed:")
    for label, r in rows:
        print(f"  {label:<12}" + "".join(f"  {s} {r[s]:.3f}" for s in PEAK_OUTPUTS))
    beyond = [(label, s, round(r[s], 3)) for label, r in rows for s in PEAK_OUTPUTS if r[s] >= 1]
    assert not beyond, beyond


def test_averaged_peak_bound_is_exceeded_on_the_flapping_fmu(plant, averaged_peak_controller, bound):
    """Why the delivered design uses the sampled map: the same design on the averaged model
    misses the coupling of the collective amplitude into the pitch sampled at phase 0, and with
    every channel at -bound its theta leaves its guaranteed bound on the FMU (docs/design.md)."""
    g = averaged_peak_controller.certificate["guaranteed_bound"]
    run = fmu_run(averaged_peak_controller, bound, CHANNELS, lambda k: -np.ones(len(CHANNELS)), 150)
    ratio = float(np.max(np.abs(run.states["theta"]))) / g["theta"]
    print(f"\naveraged peak design on the FMU, all -: theta {ratio:.3f} of its bound")
    assert ratio > 1


def test_peak_bad_specifications_are_named(plant, period, bound):
    with pytest.raises(DesignError, match="give disturbance_bound"):
        peak_bound(plant, period, delay=DELAY)
    with pytest.raises(DesignError, match="no value for dist_torque_z"):
        peak_bound(plant, period, delay=DELAY, disturbance_bound={k: v for k, v in bound.items() if k != "dist_torque_z"})
    with pytest.raises(DesignError, match="dist_force_x must be positive"):
        peak_bound(plant, period, delay=DELAY, disturbance_bound={**bound, "dist_force_x": -1.0})
    with pytest.raises(DesignError, match="outputs q_dot"):
        peak_bound(plant, period, delay=DELAY, disturbance_bound=bound, outputs=("phi", "q_dot"))
    # ten times the measured torques: the control ranges cannot hold it on any invariant ellipsoid
    sp = analysis.analysis("drosophila").species
    with pytest.raises(DesignError, match="input limits cannot be held"):
        peak_bound(plant, period, delay=DELAY,
                   disturbance_bound=default_disturbance_bound(sp.mass, sp.gravity, sp.wing_length, 0.1))


def test_cli_design_robust_and_peak(monkeypatch, capsys, robust_controller, peak_controller, bound):
    """`hoverfmu design robust|peak`: the options reach the designs (here stand-ins returning the
    controllers designed above, so the CLI costs no second synthesis), the key numbers are
    printed, and --json dumps the controller with its certificate."""
    import design.peak
    import design.robust
    from pyfmu.cli import main
    seen = {}

    def fake(name, controller):
        def design_(plant, sample_time, **kwargs):
            seen[name] = (sample_time, kwargs, plant)
            return controller
        return design_
    monkeypatch.setattr(design.robust, "robust_pole_placement", fake("robust", robust_controller))
    monkeypatch.setattr(design.peak, "peak_bound", fake("peak", peak_controller))
    assert main(["design", "robust", "--model", "averaged", "--decay-rate", "20", "--uncertainty", "0.2",
                 "--input-limits"]) == 0
    text = capsys.readouterr().out
    assert seen["robust"][1] == {"delay": DELAY, "decay_rate": 20.0, "uncertainty": 0.2, "input_limits": True}
    s = robust_controller.certificate["sample"]
    assert f"worst spectral radius {s['max_spectral_radius']:.4f}" in text and "+-20%" in text
    # --bound wide: the unsteady terms' measured derivative changes reach the design as plant
    # changes, those of equal gain sets once (at zero wake gain the wake's timing acts on nothing)
    assert main(["design", "robust", "--model", "averaged", "--bound", "wide"]) == 0
    capsys.readouterr()
    changes = seen["robust"][1]["changes"]
    assert 1 < len(changes) < 9 and len({label for label, _, _ in changes}) == len(changes)
    assert all(dA.shape == seen["robust"][2].A.shape and np.any(dA) for _, dA, _ in changes)
    assert main(["design", "peak"]) == 0
    text = capsys.readouterr().out
    assert seen["peak"][1]["disturbance_bound"] == pytest.approx(bound)
    assert isinstance(seen["peak"][2], DiscretePlant)          # by default on the sampled hover
    assert isinstance(seen["robust"][2], Plant) and not isinstance(seen["robust"][2], DiscretePlant)
    assert f"theta {math.degrees(peak_controller.certificate['guaranteed_bound']['theta']):.4g} deg" in text
    assert main(["design", "peak", "--model", "averaged"]) == 0
    capsys.readouterr()
    assert isinstance(seen["peak"][2], Plant)
    assert main(["design", "peak", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["design"] == "peak" and d["type"] == "state_feedback"
    assert d["certificate"]["guaranteed_bound"] == pytest.approx(peak_controller.certificate["guaranteed_bound"])


def test_robust_with_a_measured_plant_change_by_hand():
    """A measured change of the plant (here: the heave damping 50% larger, as the unsteady terms'
    derivative change enters with ``changes``) extends the polytope by the box shifted by it: for
    one state the LMIs hold iff |f_j - g_j K| < rho at the 9 grid points and the 9 shifted ones,
    so the largest rate is found by hand as in the test above; a design at 90% of it meets the
    rate on the box, on the shifted box and between them (lambda in [0, 1], sampled here), and
    one at 105% is refused naming the measured changes."""
    plant, T, c = scalar_plant(), 0.004, 0.5
    grid = list(itertools.product((-0.2, 0.0, 0.2), repeat=2))
    pts = [scalar_loop(plant, da + lam * c, db, T) for da, db in grid for lam in (0.0, 1.0)]
    lines = [(s * f, s * g) for f, g in pts for s in (1, -1)]
    crossings = [(f1 - f2) / (g1 - g2) for (f1, g1), (f2, g2) in itertools.combinations(lines, 2) if g1 != g2]
    r_star = min(max(abs(f - g * k) for f, g in pts) for k in crossings)
    sigma_star = -math.log(r_star) / T
    without = -math.log(min(max(abs(f - g * k) for f, g in pts[::2]) for k in crossings)) / T
    assert sigma_star < without            # the change costs decay rate: it is taken, not ignored
    change = [("heave damping +50%", c * plant.A, np.zeros_like(plant.B))]
    ctrl = robust_pole_placement(plant, T, decay_rate=0.9 * sigma_star, groups=HEAVE, input_limits=False,
                                 samples=500, changes=change)
    assert ctrl.certificate["plant_changes"] == ["heave damping +50%"]
    k = ctrl.K[VIRTUAL.index("collective_amplitude"), 0]
    rho = math.exp(-0.9 * sigma_star * T)
    rng = np.random.default_rng(7)
    for da, db, lam in [(da, db, lam) for da, db in grid for lam in (0.0, 1.0)] + [
            (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform()) for _ in range(200)]:
        f, g = scalar_loop(plant, da + lam * c, db, T)
        assert abs(f - g * k) < rho
    with pytest.raises(DesignError, match="measured plant changes"):
        robust_pole_placement(plant, T, decay_rate=1.05 * sigma_star, groups=HEAVE, input_limits=False,
                              samples=500, changes=change)
