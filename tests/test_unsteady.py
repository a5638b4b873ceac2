"""The optional unsteady aerodynamic terms of the FMU against closed forms written out here
from docs/model.md ("Unsteady terms"), a conservation law (the added-mass force is the time
derivative of a periodic fluid impulse, so its stroke average vanishes), Dickinson's
rotation-timing result, and CS (impulse integrals) against ME (phase averages)."""
import math

import numpy as np
import pytest
from fmpy import read_model_description
from scipy.special import beta as beta_function

from pyfmu.averaged import AveragedModel
from pyfmu.tethered import as_vector, stroke_average
from pyfmu.unsteady import TERMS, counter_torque_slopes, load_differences

FINE = {"n_blade_elements": 64}
AOA_DOWN, AOA_UP, AMPLITUDE = 0.8, 0.6, 2.4


def kinematics(**extra):
    cmd = {f"aoa_down_{s}": AOA_DOWN for s in ("left", "right")}
    cmd.update({f"aoa_up_{s}": AOA_UP for s in ("left", "right")})
    cmd.update({f"stroke_amplitude_{s}": AMPLITUDE for s in ("left", "right")})
    cmd.update(extra)
    return cmd


def chord_moment(sp, k):
    """int_0^R c(r)^2 r^k dr for the beta chord c = c_mean * beta density(r / R) [m^(3+k)]."""
    s = sp.r1_hat * (1 - sp.r1_hat) / (sp.r2_hat ** 2 - sp.r1_hat ** 2) - 1
    p, q = sp.r1_hat * s, (1 - sp.r1_hat) * s
    return (sp.wing_length ** (k + 1) * sp.mean_chord ** 2
            * beta_function(2 * p - 1 + k, 2 * q - 1) / beta_function(p, q) ** 2)


def loads_at(fmu, parameters, phases, body=None, commands=None):
    with AveragedModel(fmu, {**FINE, **parameters}) as m:
        return m.outputs_at(phases, body or {}, commands or kinematics())


def test_terms_are_off_by_default(fmu):
    md = read_model_description(str(fmu))
    start = {v.name: v.start for v in md.modelVariables}
    for term in TERMS:
        assert start[term] in (False, "false", 0)


def test_added_mass_at_stroke_reversal(fmu, species):
    """At the dorsal reversal (phase 0) with the flips moved to mid-stroke, the wing is at rest
    with a fixed chord (eta = pi - aoa_up) and accelerates at phi'' = Phi/2 (2 pi f)^2: the only
    load is the added mass, F = -phi'' sin(eta) I (sin(eta) e_t + cos(eta) e_z) per wing, with
    I = rho pi/4 int c^2 r dr and e_t = (cos phi, -side sin phi, 0), phi = -Phi/2."""
    f = species.frequency
    params = {"rotation_phase": 0.25, "added_mass": True}
    F = loads_at(fmu, params, [0.0], commands=kinematics(frequency=f))[0]
    eta = math.pi - AOA_UP
    accel = 0.5 * AMPLITUDE * (2 * math.pi * f) ** 2
    I = species.air_density * math.pi / 4 * chord_moment(species, 1)
    expect_z = -2 * accel * math.sin(eta) * math.cos(eta) * I
    expect_x = -2 * accel * math.sin(eta) ** 2 * math.cos(-AMPLITUDE / 2) * I
    assert F[2] == pytest.approx(expect_z, rel=1e-3)
    assert F[0] == pytest.approx(expect_x, rel=1e-3)
    assert abs(F[1]) < 1e-9 * abs(expect_z)
    # without the term there is no load at all at this instant
    F0 = loads_at(fmu, {"rotation_phase": 0.25}, [0.0], commands=kinematics(frequency=f))[0]
    assert np.max(np.abs(F0)) < 1e-9 * abs(expect_z)


@pytest.mark.parametrize("body", [{}, {"u": 0.3, "w": -0.2}, {"v": 0.25}])
def test_added_mass_stroke_average(fmu, body):
    """Kirchhoff in the body frame: F = -(dP/dt|_B + omega x P), M = -(dL/dt|_B + omega x L + v x P).
    The body-frame rates of the periodic impulses average to zero (here to the 1440-phase
    average's error), so at rest nothing is left; in uniform translation (omega = 0) the force
    average still vanishes, and the torque average is Munk's moment -v x <P>: not zero, and
    perpendicular to v."""
    phases = np.arange(1440) * 2 * math.pi / 1440
    on = loads_at(fmu, {"added_mass": True}, phases, body)
    off = loads_at(fmu, {}, phases, body)
    d = on - off
    peak = np.max(np.abs(d), axis=0)
    mean = d.mean(axis=0)
    assert peak[2] > 0.1 * 0.96e-6 * 9.81          # the term is there: a tenth of the weight at least
    assert np.all(np.abs(mean[:3]) < 1e-5 * peak[:3].max())
    v = np.array([body.get(k, 0.0) for k in "uvw"])
    torque = mean[3:]
    if not v.any():
        assert np.all(np.abs(torque) < 1e-5 * peak[3:].max())
    else:
        assert np.linalg.norm(torque) > 1e-3 * peak[3:].max()
        assert abs(torque @ v) < 1e-5 * np.linalg.norm(torque) * np.linalg.norm(v)


def test_rotational_circulation_closed_form(fmu, species):
    """In the pronation flip (phase 0.12 pi, default flip of 0.2 of the wingbeat) with the body
    at rest: dF = C_rot rho c^2 omega_s |V| dr along the normal, omega_s = side eta', V = r phi'
    e_t, C_rot = pi (3/4 - x0): the vertical force of the pair is -2 C_rot rho eta' phi' |cos eta|
    int c^2 r dr (the flow meets the chord at 50 deg here, clear of the taper)."""
    f = species.frequency
    omega = 2 * math.pi * f
    phase = 0.12 * math.pi
    half = math.pi * 0.2
    xi = (phase + half) / (2 * half)
    eta_up, eta_down = math.pi - AOA_UP, AOA_DOWN
    eta = eta_up + (eta_down - eta_up) * (xi - math.sin(2 * math.pi * xi) / (2 * math.pi))
    eta_rate = (eta_down - eta_up) * (1 - math.cos(2 * math.pi * xi)) * omega / (2 * half)
    stroke_rate = 0.5 * AMPLITUDE * math.sin(phase) * omega
    assert 5 < math.degrees(min(eta, math.pi - eta)) < 80
    for x0 in (0.25, 0.1):
        on = loads_at(fmu, {"rotational_circulation": True, "pitch_axis": x0}, [phase], commands=kinematics(frequency=f))[0]
        off = loads_at(fmu, {}, [phase], commands=kinematics(frequency=f))[0]
        c_rot = math.pi * (0.75 - x0)
        expect = -2 * c_rot * species.air_density * eta_rate * stroke_rate * abs(math.cos(eta)) * chord_moment(species, 1)
        assert on[2] - off[2] == pytest.approx(expect, rel=2e-3)


def test_rotation_timing_changes_lift_as_dickinson_found(fmu, species):
    """Dickinson, Lehmann & Sane 1999: advanced rotation raises the mean lift, delayed rotation
    lowers it; with a symmetric flip the rotational forces before and after reversal cancel."""
    f = species.frequency

    def mean_lift(params):
        with AveragedModel(fmu, params) as m:
            return -m.rhs({}, kinematics(frequency=f))[5] * species.mass   # up = -z
    for timing, sign in ((-0.05, 1), (0.05, -1), (0.0, 0)):
        d = mean_lift({"rotation_phase": timing, "rotational_circulation": True}) - mean_lift({"rotation_phase": timing})
        if sign == 0:
            assert abs(d) < 1e-9 * species.mass * species.gravity
        else:
            assert sign * d > 0.02 * species.mass * species.gravity


@pytest.mark.parametrize("phase", [0.2 * math.pi, 1.2 * math.pi])
def test_wake_proxy_scales_the_stroke_velocity(fmu, species, phase):
    """With the body at rest every element moves along e_t at r phi', all at one angle of attack,
    so the quasi-steady load goes as phi'|phi'|; the proxy's air velocity adds w = gain g phi'_peak
    (sign of the stroke) to phi', g = u e^(1-u) - u_end e^(1-u_end) (phase since reversal / pi),
    u = (phase since reversal) / (2 pi T_w): every load scales by ((phi' + w) / phi')^2."""
    f, gain, tw = species.frequency, 0.3, 0.1
    params = {"rotation_duration": 0.1}
    omega = 2 * math.pi * f
    since = phase % math.pi
    u, u_end = since / (2 * math.pi * tw), math.pi / (2 * math.pi * tw)
    pulse = u * math.exp(1 - u) - u_end * math.exp(1 - u_end) * since / math.pi
    stroke_rate = 0.5 * AMPLITUDE * math.sin(phase) * omega
    w = math.copysign(1.0, stroke_rate) * gain * pulse * 0.5 * AMPLITUDE * omega
    on = loads_at(fmu, {**params, "wake_capture": True, "wake_capture_gain": gain, "wake_capture_time": tw}, [phase],
                  commands=kinematics(frequency=f))[0]
    off = loads_at(fmu, params, [phase], commands=kinematics(frequency=f))[0]
    assert np.allclose(on, off * ((stroke_rate + w) / stroke_rate) ** 2, rtol=1e-9, atol=1e-12 * np.abs(off).max())
    assert np.abs(on[2]) > np.abs(off[2])            # the wing meets the wake: more force early in the stroke


def test_stroke_averages_agree_between_cs_and_me(fmu, species):
    """The augmented loads averaged by the CS impulse integrals over a tethered wingbeat and by
    the ME phase average agree (at trim-like kinematics, moving body)."""
    f = species.frequency
    params = {t: True for t in TERMS}
    cs = as_vector(stroke_average(fmu, frequency=f, velocity=(0.2, 0.0, -0.1), rates=(0.0, 8.0, 0.0),
                                  inputs=kinematics(), parameters=params, steps_per_wingbeat=2000))
    with AveragedModel(fmu, params, n_phase=4000) as m:
        rhs = m.rhs({"u": 0.2, "w": -0.1, "q": 8.0}, kinematics(frequency=f))
        P = m.parameters
    force = P["mass"] * (rhs[3:6] - np.array([0.0, 0.0, P["gravity"]])
                         + np.cross([0.0, 8.0, 0.0], [0.2, 0.0, -0.1]))
    torque_y = P["Iyy"] * rhs[10]
    scale = P["mass"] * P["gravity"]
    assert np.allclose(cs[:3], force, atol=1e-4 * scale)
    assert cs[4] == pytest.approx(torque_y, abs=1e-4 * scale * P["wing_length"])


def test_envelope_differences(fmu, species):
    """Over the envelope around trim: the added mass alone moves no stroke average at trim,
    where the body is at rest (Kirchhoff; body motion adds Munk's and the rotating frame's
    terms), the terms together add lift (the wake proxy raises the relative speed early in each
    half-stroke), and the quasi-steady counter-torques all damp."""
    from pyfmu import analysis
    a = analysis.analysis("drosophila")
    rows = load_differences(a.fmu, a.trim.inputs, TERMS)
    weight = species.mass * species.gravity
    assert rows[0]["point"] == "trim" and rows[0]["dist_force_z"] < -0.01 * weight     # up is -z
    added = load_differences(a.fmu, a.trim.inputs, ("added_mass",))[0]
    assert added["point"] == "trim"
    assert max(abs(added[k]) / (weight if "force" in k else weight * species.wing_length)
               for k in added if k != "point") < 1e-5
    slopes_qs = counter_torque_slopes(a.fmu, a.trim.inputs)
    assert all(v < 0 for v in slopes_qs.values())


def test_cli_unsteady_json_schema():
    """`hoverfmu unsteady --json`: the documented keys (docs/cli.md), a positive bound on every
    channel, and the robotic-wing pitch FCT raised by the terms, as the paper found."""
    import json
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "pyfmu.cli", "unsteady", "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert set(rep["bound"]) == {"dist_force_x", "dist_force_y", "dist_force_z",
                                 "dist_torque_x", "dist_torque_y", "dist_torque_z"}
    assert all(v > 0 for v in rep["bound"].values())
    assert set(rep["counter_torque_slopes_N_m_s"]) == {"body", "robotic_wing"}
    assert rep["pitch_fct_larger_with_unsteady_terms"]["robotic_wing"] is True


def test_controllers_fly_the_augmented_fmu():
    """The LQR, designed on the quasi-steady model, flies the FMU with every unsteady term on:
    the wake proxy's extra lift (a constant force) lifts the fly off its station without
    integral action, upwards (-z); with integral action on position it is brought back to
    station (the integrator's whole point), and both recover 40 deg of pitch."""
    from design.lqr import POSITION, lqr
    from design.plant import Plant
    from design.verify import UNSTEADY_SCENARIOS, UNSTEADY_TERMS, orbit_reference, simulate_closed_loop
    from conftest import check_recovery
    from pyfmu import analysis
    a = analysis.analysis("drosophila")
    plant = Plant.from_dict(analysis.linearize_report("drosophila"))
    period = 1.0 / plant.trim_inputs["frequency"]
    ref = orbit_reference(a.fmu, plant.trim_inputs, a.species.wing_length)
    lift = -analysis.unsteady_report("drosophila")["terms"][" + ".join(TERMS)]["at_trim"]["dist_force_z"]
    assert lift > 0
    final_z = {}
    for name, ctrl in (("plain", lqr(plant, period, delay=5e-3)), ("integral", lqr(plant, period, delay=5e-3, integral=POSITION))):
        for terms in ("on", "off"):
            hover = simulate_closed_loop(ctrl, a.fmu, ref, {}, wingbeats=240,
                                         parameters=UNSTEADY_TERMS if terms == "on" else None)
            final_z[name, terms] = float(np.mean(hover.states["z"][-10:]))
        pitch = simulate_closed_loop(ctrl, a.fmu, ref, UNSTEADY_SCENARIOS["unsteady_pitch40"], wingbeats=120,
                                     parameters=UNSTEADY_TERMS)
        check_recovery(pitch, UNSTEADY_SCENARIOS["unsteady_pitch40"], 0.1)
    lifted = final_z["plain", "on"] - final_z["plain", "off"]
    assert lifted < -1e-3                              # more than a millimetre up
    assert abs(final_z["integral", "on"]) < 0.05 * abs(lifted)
    assert abs(final_z["integral", "off"]) < 0.05 * abs(lifted)


def test_wide_envelope_reaches_the_verification_rates_and_bounds_the_narrow_one():
    """The wide envelope holds the narrow one and the rates the pitch 40 deg and roll 100 deg
    recoveries pass through (q about 64, p about 107 rad/s); the gain sets are the 2^3 corners of
    the declared ranges; over a superset of points and gains the all-terms bound cannot be smaller
    than the narrow all-terms bound (a maximum over more)."""
    from pyfmu import analysis
    from pyfmu.unsteady import envelope, gain_corners, wide_envelope
    trim = analysis.analysis("drosophila").trim.inputs
    narrow, wide = envelope(trim), wide_envelope(trim)
    assert [p[0] for p in wide[:len(narrow)]] == [p[0] for p in narrow]
    assert max(p[1].get("q", 0.0) for p in wide) >= 64 and max(-p[1].get("p", 0.0) for p in wide) >= 107
    corners = gain_corners({"a": (0.0, 1.0), "b": (2.0, 3.0), "c": (4.0, 5.0)})
    assert len(corners) == 8 and {"a": 1.0, "b": 2.0, "c": 5.0} in corners
    rep = analysis.unsteady_report("drosophila")
    w = analysis.wide_bound_report("drosophila")
    assert w["gain_sets"] == 9
    all_terms = rep["terms"][" + ".join(TERMS)]["bound"]
    for k, v in all_terms.items():
        assert w["bound"][k] >= v * (1 - 1e-9), k


def test_split_of_affine_and_quadratic_differences():
    """The split by hand: a load difference affine in the deviation from trim (bias + J x) leaves
    no remainder and gives back J and the bias; adding c x_k^2 leaves exactly c x_k^2 as the
    remainder (a central difference of a quadratic has no error at trim: the slope stays J)."""
    from pyfmu.unsteady import split_differences
    rng = np.random.default_rng(3)
    n_loads, n_coords, h = 6, 11, 0.1
    J, bias = rng.normal(size=(n_loads, n_coords)), rng.normal(size=n_loads)
    x = np.vstack([np.zeros(n_coords), rng.normal(size=(20, n_coords))])
    dx = np.zeros((2 * n_coords, n_coords))
    for k in range(n_coords):
        dx[2 * k, k], dx[2 * k + 1, k] = h, -h
    sp = split_differences(bias + x @ J.T, x, bias + dx @ J.T, dx)
    assert np.allclose(sp["J"], J, atol=1e-12) and np.allclose(sp["bias"], bias, atol=1e-15)
    assert np.max(np.abs(sp["remainder"])) < 1e-12
    assert np.allclose(sp["additive"], bias, atol=1e-12)
    c = rng.normal(size=n_loads)
    quad = lambda z: bias + z @ J.T + np.outer(z[:, 4] ** 2, c)
    sp = split_differences(quad(x), x, quad(dx), dx)
    assert np.allclose(sp["J"], J, atol=1e-12)
    assert np.allclose(sp["remainder"], np.outer(x[:, 4] ** 2, c), atol=1e-12)
    with pytest.raises(ValueError, match="trim"):
        split_differences(quad(x[1:]), x[1:], quad(dx), dx)


def test_split_on_the_fmu_corners_contain_interior_gains():
    """Measured on the FMU over the wide envelope: the split's coordinates give back the virtual
    control steps of the envelope (the mixer's pseudo-inverse); without the wake proxy (gain 0)
    the trim bias vanishes (the added-mass force averages to zero over a period and the
    rotational circulation of a rotation symmetric about the reversal cancels), so the bias is
    the wake proxy's; and the additive bound and the whole difference at the corners of the
    gains' ranges contain those at gain values drawn inside them."""
    from design.lqr import CONTROL_RANGE
    from design.mixer import VIRTUAL
    from pyfmu import analysis
    from pyfmu.unsteady import SPLIT_STATES, split_coordinates, unsteady_split, wide_envelope
    a = analysis.analysis("drosophila")
    points = wide_envelope(a.trim.inputs)
    x = split_coordinates(a.trim.inputs, points)
    for (label, _, _), row in zip(points, x):
        for j, control in enumerate(VIRTUAL):
            if label.startswith(control + " "):
                assert abs(abs(row[len(SPLIT_STATES) + j]) - CONTROL_RANGE[control]) < 1e-12
    rep = analysis.unsteady_split_report("drosophila")
    assert rep["gain_sets"] == 9 and rep["envelope_points"] == len(points)
    weight = a.species.mass * a.species.gravity
    for s in rep["per_gain_set"]:
        if isinstance(s["gains"], dict) and s["gains"]["wake_capture_gain"] == 0.0:
            # zero to the stroke average's quadrature error (the wake proxy's bias is 1e4 times more)
            assert max(abs(v) / (weight if "force" in k else weight * a.species.wing_length)
                       for k, v in s["bias"].items()) < 1e-4
    assert rep["bias_largest"]["dist_force_z"] > 0.1 * weight
    sp = a.species
    rng = np.random.default_rng(11)
    inside = [{n: float(rng.uniform(sp.uncertainty[n].low, sp.uncertainty[n].high))
               for n in ("wake_capture_gain", "wake_capture_time", "pitch_axis")} for _ in range(2)]
    interior = unsteady_split(a.fmu, a.trim.inputs, inside)
    for k, name in enumerate(rep["additive_bound"]):
        assert interior["additive_bound"][k] <= rep["additive_bound"][name] * (1 + 1e-9), name
        assert interior["total_bound"][k] <= rep["total_bound"][name] * (1 + 1e-9), name


def test_wide_bound_takes_the_additive_part():
    """design --bound wide takes the additive part of the split; over the same points and gains
    the whole difference bounds it from above up to what the derivative change cancels, and
    the wide-total bound is the wide report's (the same maximum, two paths)."""
    from pyfmu import analysis
    wide, total = analysis.disturbance_bound("drosophila", bound="wide"), analysis.disturbance_bound("drosophila", bound="wide-total")
    rep = analysis.unsteady_split_report("drosophila")
    assert wide == rep["additive_bound"]
    w = analysis.wide_bound_report("drosophila")
    for k in total:
        assert total[k] == pytest.approx(w["bound"][k], rel=1e-9), k
    with pytest.raises(ValueError, match="bound 'tight'"):
        analysis.disturbance_bound("drosophila", bound="tight")


def test_design_against_the_wide_bound_claims_it_and_holds_it_on_the_fmu(tmp_path):
    """`design hinf --bound wide`: the certificate claims the additive part of the split as its
    bound, records the closed loop on the 9 unsteady maps (stable on each), and `verify` flies the
    bound scenario at the bound the certificate claims (every channel stepped at it) and holds it.
    --bound wide is refused with one error line where no design takes it."""
    import json
    from pyfmu import analysis
    from test_cli import run_main
    out = tmp_path / "hinf_wide.json"
    code, lines = run_main("design", "hinf", "--bound", "wide", "--out", str(out))
    assert code == 0, lines
    cert = json.loads(out.read_text())["certificate"]
    assert cert["bound"] == "wide"
    wide = analysis.disturbance_bound("drosophila", bound="wide")
    for k, v in cert["disturbance_bound"].items():
        assert v == pytest.approx(wide[k], rel=1e-12), k
    um = cert["unsteady_multiplicative"]
    assert um["plants"] == 9 and um["stable"] and max(um["spectral_radius"]) == um["max_spectral_radius"] < 1
    code, lines = run_main("verify", str(out), "--scenario", "bound_all_steps")
    assert code == 0, lines
    for args in (("design", "lqr", "--bound", "wide"), ("design", "robust", "--bound", "wide-total"),
                 ("design", "hinf", "--bound", "wide", "--disturbance-fraction", "0.1")):
        code, lines = run_main(*args)
        errors = [line for line in lines if "error:" in line]      # after the command's progress line
        assert code == 2 and len(errors) == 1 and "--bound" in errors[0], lines
        assert not any("Traceback" in line for line in lines)


def test_perturbed_averaged_plant_adds_the_derivative_change_through_the_body_dynamics():
    """The plants robust --bound wide takes: the pitch-rate entry of A changes by the measured
    dM/dq over the pitch inertia (the species' I_yy, by hand: pitch has no product of inertia),
    the heave entry by dZ/dw over the mass, and the virtual controls see B + Bw J_v exactly
    (the mixer's pseudo-inverse is its left inverse)."""
    from design.mixer import mixer_matrix
    from design.plant import Plant
    from pyfmu import analysis
    sp = analysis.analysis("drosophila").species
    base = Plant.from_dict(analysis.linearize_report("drosophila"))
    changes = analysis.derivative_changes("drosophila")
    plants = analysis.perturbed_averaged_plants("drosophila")
    assert len(plants) == len(changes) == 9
    q, w = base.states.index("q"), base.states.index("w")
    M = mixer_matrix(list(base.inputs))
    Iyy = sp.stroke_plane_inertia()["Iyy"]
    for c, p in zip(changes, plants):
        assert p.A[q, q] - base.A[q, q] == pytest.approx(c["J_x"][4, q] / Iyy, rel=1e-9, abs=1e-12)
        assert p.A[w, w] - base.A[w, w] == pytest.approx(c["J_x"][2, w] / sp.mass, rel=1e-9, abs=1e-12)
        assert np.allclose((p.B - base.B) @ M, base.Bw @ c["J_v"], rtol=1e-9, atol=1e-12)
