"""Integral action on the attitude (design.lqr.ATTITUDE = theta, psi) on the flapping hover sampled
once per wingbeat: which integrators the controls can hold (the steady-state rank condition),
the steady command under a constant torque against the plant's own trim of it, the pitch offset
on the FMU, and the campaign's drawn plants with the delay held."""
import numpy as np
import pytest

from design.lqr import ATTITUDE, POSITION, DesignError, bryson_weights, lqr
from design.mixer import VIRTUAL
from design.recovery import ANGLE_BAND
from design.scaled import scaled_model
from design.verify import controller_reference, disturbance_signals, simulate_closed_loop

DELAY = 5e-3
SCENARIOS = ["pitch40", "roll30", "forward", "unsteady_hover"]


@pytest.fixture(scope="module")
def attitude(sampled_plant):
    return lqr(sampled_plant, sampled_plant.sample_time, delay=DELAY, integral=ATTITUDE)


@pytest.fixture(scope="module")
def proportional(sampled_plant):
    return lqr(sampled_plant, sampled_plant.sample_time, delay=DELAY)


def test_integrators_the_controls_cannot_hold_are_refused(sampled_plant):
    """Five virtual controls hold at most five integrated outputs: six are refused whatever the
    plant; the roll angle is refused (set by the side-force balance), naming it; the five
    x, y, z, theta, psi and the attitude pair are accepted."""
    T = sampled_plant.sample_time
    with pytest.raises(DesignError, match="cannot hold"):
        lqr(sampled_plant, T, delay=DELAY, integral=("x", "y", "z", "phi", "theta", "psi"))
    with pytest.raises(DesignError, match="drop one of phi"):
        lqr(sampled_plant, T, delay=DELAY, integral=("phi", "theta", "psi"))
    five = lqr(sampled_plant, T, delay=DELAY, integral=POSITION + ATTITUDE)
    assert five.certificate["integral_states"] == list(POSITION + ATTITUDE)
    assert lqr(sampled_plant, T, delay=DELAY, integral=ATTITUDE).certificate["value"] < 1


def _steady_command(plant, d):
    """The virtual commands that trim the sampled map under the held disturbance d with theta and
    psi at zero, from the plant alone: x = Phi x + Gamma v + Gamma_w d, the command filter settled
    (f = command), theta = psi = 0.  The positions are free (they act on nothing); the solution's
    command part is unique (checked: the null space has no command part)."""
    from design.mixer import mixer_matrix
    M = mixer_matrix(plant.inputs)
    n = len(plant.states)
    settled = np.linalg.solve(np.eye(plant.Lag.shape[0]) - plant.Lag, plant.Lag_first + plant.Lag_second)
    gain = (plant.Gamma_first + plant.Gamma_second + plant.Phi_lag @ settled) @ M
    C = np.zeros((2, n))
    C[[0, 1], [plant.states.index("theta"), plant.states.index("psi")]] = 1
    S = np.block([[plant.Phi - np.eye(n), gain], [C, np.zeros((2, len(VIRTUAL)))]])
    rhs = np.concatenate([-plant.Gamma_w @ d, np.zeros(2)])
    x_v, *_ = np.linalg.lstsq(S, rhs, rcond=None)
    null = np.linalg.svd(S)[2][np.linalg.matrix_rank(S):]
    assert np.allclose(S @ x_v, rhs, atol=1e-9 * np.abs(rhs).max())
    assert np.abs(null[:, n:]).max() < 1e-8          # the command is unique
    return x_v[n:]


def _linear_run(ctrl, plant, d, periods):
    """The controller flown on its sampled map (lag and delay as in the design model) with the
    disturbance d [N, N m] held from the start; (SI states, SI commands) per period."""
    xs_, vs_ = bryson_weights(plant.states)
    sm = scaled_model(plant, plant.sample_time, ctrl.delay, xs_, vs_, d_scale=np.ones(len(plant.disturbances)))
    n = len(plant.states)
    z, w = np.zeros(sm.N), np.zeros(ctrl.n_internal)
    states, commands = [], []
    for _ in range(periods):
        x = xs_ * z[:n]
        v, w = ctrl.command(x, w)
        states.append(x)
        commands.append(v)
        z = sm.F @ z + sm.G @ (v / vs_) + sm.Gw @ d
    return np.array(states), np.array(commands)


def test_attitude_integral_holds_pitch_and_yaw_under_a_constant_torque(sampled_plant, species, attitude, proportional):
    """A held pitch torque (2% of weight x wing length) and yaw torque, the offsets an untrimmed
    plant has: on the sampled map the proportional LQR settles pitched beyond the 2 deg band,
    the attitude-integral one at theta = psi = 0, and its steady command is the plant's own trim
    of the torque (independent linear algebra on the plant, no gain in it)."""
    weight_arm = species.mass * species.gravity * species.wing_length
    d = np.zeros(len(sampled_plant.disturbances))
    d[sampled_plant.disturbances.index("dist_torque_y")] = 0.02 * weight_arm
    d[sampled_plant.disturbances.index("dist_torque_z")] = 0.01 * weight_arm
    v_trim = _steady_command(sampled_plant, d)
    th, ps = sampled_plant.states.index("theta"), sampled_plant.states.index("psi")
    x_p, _ = _linear_run(proportional, sampled_plant, d, 600)
    x_i, v_i = _linear_run(attitude, sampled_plant, d, 600)
    assert abs(x_p[-1, th]) > ANGLE_BAND                     # the offset the proportional law keeps
    assert abs(x_i[-1, th]) < 1e-6 and abs(x_i[-1, ps]) < 1e-6
    assert np.allclose(v_i[-1], v_trim, rtol=1e-5, atol=1e-7 * np.abs(v_trim).max())
    assert np.abs(v_i[-1] - v_i[-2]).max() < 1e-9 * np.abs(v_trim).max()     # settled


def test_attitude_integral_removes_the_pitch_offset_on_the_fmu(fmu, attitude, proportional):
    """On the flapping FMU, a held pitch torque of 10% of weight x wing length: the proportional
    LQR ends pitched far outside the 2 deg band, the attitude-integral one inside it."""
    from design.verify import DISTURBANCE_SCENARIOS
    signals = disturbance_signals(fmu, DISTURBANCE_SCENARIOS["pitch_torque_step"])
    final = {}
    for name, ctrl in (("p", proportional), ("i", attitude)):
        run = simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), {}, wingbeats=120,
                                   name="pitch_torque_step", disturbance=signals)
        final[name] = float(np.mean(run.states["theta"][-10:]))
    assert abs(final["p"]) > 5 * ANGLE_BAND
    assert abs(final["i"]) < 0.5 * ANGLE_BAND


def test_campaign_attitude_integral_recovers_drawn_plants_the_proportional_does_not(attitude, proportional,
                                                                                    species, tmp_path):
    """Three drawn plants (seed 1: species values, unsteady strengths, noise), the delay held at the
    designs' 5 ms and the phase at 0: the attitude-integral LQR recovers at least two thirds of
    the runs, the proportional one (same weights) at most one in six (it settles pitched beyond
    the band).  Sampled, with sensor noise: borderline runs move with the noise's seed."""
    from design.campaign import run_campaigns
    files = []
    for name, ctrl in (("attitude", attitude), ("proportional", proportional)):
        ctrl.species = "drosophila"
        files.append(ctrl.save(tmp_path / f"{name}.json"))
    result = run_campaigns(files, samples=3, seed=1, workers=1, progress=False, scenarios=SCENARIOS,
                           delay_range=(0.005, 0.00501), sampling_phase=(0.0, 0.001))
    rate = result.table.groupby("design")["recovered"].mean()
    assert rate["attitude"] >= 2 / 3 and rate["proportional"] <= 1 / 6, rate.to_dict()


def test_cli_integral_attitude_and_refusals(tmp_path):
    """`--integral attitude` names theta, psi; roll and a bare --integral-time are refused with a
    one-line error naming the option; the file loads and carries the integrators."""
    import json
    import subprocess
    import sys
    from design.controller import load_controller

    def hoverfmu(*args):
        return subprocess.run([sys.executable, "-m", "pyfmu.cli", *args], capture_output=True, text=True, timeout=300)
    path = tmp_path / "att.json"
    proc = hoverfmu("design", "lqr", "--integral", "attitude", "--integral-time", "0.05", "--out", str(path))
    assert proc.returncode == 0, proc.stderr
    d = json.loads(path.read_text())
    assert d["certificate"]["integral_states"] == ["theta", "psi"] and d["certificate"]["integral_time"] == 0.05
    ctrl = load_controller(path)
    assert ctrl.n_internal == len(d["F_internal"]) and np.count_nonzero(ctrl.H_internal) == 2
    proc = hoverfmu("design", "lqr", "--integral", "phi,theta")
    assert proc.returncode == 2 and "drop one of phi" in proc.stderr
    proc = hoverfmu("design", "lqr", "--integral-time", "0.05")
    assert proc.returncode == 2 and "--integral-time" in proc.stderr
    proc = hoverfmu("design", "lmi", "--delay-range", "0.005", "0.012")
    assert proc.returncode == 2 and "--delay-range" in proc.stderr
