"""The hover sampled once per wingbeat (pyfmu.sampled): its trim and its one-wingbeat map, against
independent paths -- the FMU through Model Exchange (FMPy's CVode, not the FMU's Runge-Kutta steps) for the
trim, the closed form of the command filter, the left-right symmetry, the verification loop of
design.verify for the map's predictions, and an exact zero-order hold written out here for the
layout of the design model built from a map."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.linalg import expm

from design.lqr import bryson_weights, lqr
from design.plant import DiscretePlant, PlantError
from design.scaled import scaled_model
from design.verify import orbit_reference, simulate_closed_loop
from pyfmu import analysis
from pyfmu.simulate import BODY_STATES, simulate
from sampled_plant import MapPlant, SampledPlant

DELAY = 5e-3
LONGITUDINAL = ("x", "z", "u", "w", "theta", "q")
LATERAL = ("y", "v", "phi", "psi", "p", "r")


@pytest.fixture(scope="module")
def report():
    return analysis.sampled_report("drosophila", delay=DELAY)


def _model_exchange_run(a, inputs, start, wingbeats):
    T = 1 / inputs["frequency"]
    res = simulate(a.fmu, wingbeats * T, interface="me", output_interval=T / 20, inputs=dict(inputs),
                   initial={k: v for k, v in start.items() if k in BODY_STATES}, relative_tolerance=1e-10)
    return res


def test_sampled_trim_hovers_under_model_exchange(report):
    """From the sampled trim the FMU, integrated by CVode through Model Exchange, comes back to
    its start after every wingbeat: the body stays where it is (under a thousandth of the
    averaged trim's drift), the orbit states repeat.  From the averaged trim's orbit (Floquet)
    the same integration climbs at the drift the report states."""
    a = analysis.analysis("drosophila")
    N = 8
    T = report["sample_time"]
    res = _model_exchange_run(a, report["trim"]["inputs"], report["trim"]["states"], N)
    drift = report["averaged_trim_orbit_drift_m_s"]["z"]
    assert abs(drift) > 5e-3                                        # the averaged trim climbs
    k = np.argmin(np.abs(res["time"] - N * T))
    assert abs(res["z"][k]) < 1e-3 * abs(drift) * N * T
    assert abs(res["x"][k]) < 1e-3 * abs(drift) * N * T
    for s in ("u", "w", "theta", "q"):
        scale = {"u": 0.1, "w": 0.1, "theta": 0.01, "q": 10.0}[s]
        assert abs(res[s][k] - report["trim"]["states"][s]) < 1e-5 * scale, s
    fl_start = orbit_reference(a.fmu, a.trim.inputs, a.species.wing_length)
    avg = _model_exchange_run(a, a.trim.inputs, fl_start, N)
    k = np.argmin(np.abs(avg["time"] - N * T))
    assert avg["z"][k] / (N * T) == pytest.approx(drift, rel=1e-3)


def test_sampled_trim_beside_the_averaged_trim(report):
    """The amplitude differs by the second-order lift of the body's oscillation within the
    wingbeat (a fraction of a degree, less: the orbit climbs at the averaged trim), the offset
    stays zero (the down- and upstroke mirror each other)."""
    tr, av = report["trim"]["inputs"], report["averaged_trim_inputs"]
    d_amp = math.degrees(tr["stroke_amplitude_left"] - av["stroke_amplitude_left"])
    assert -2.0 < d_amp < 0.0
    assert abs(tr["stroke_offset_left"]) < 1e-8
    assert report["trim_closure"] < 1e-9


def test_the_command_filter_rows_are_its_exponentials(report):
    """The filter df/dt = (u - f) / tau over [0, split) with u = a and then with u = b:
    f+ = e^{-T/tau} f + e^{-(T-s)/tau} (1 - e^{-s/tau}) a + (1 - e^{-(T-s)/tau}) b."""
    T, s = report["sample_time"], report["split"]
    tau = report["input_time_constant"]
    eye = np.eye(len(report["inputs"]))
    assert np.array(report["Lag"]) == pytest.approx(math.exp(-T / tau) * eye, abs=1e-7)
    assert np.array(report["Lag_first"]) == pytest.approx(math.exp(-(T - s) / tau) * (1 - math.exp(-s / tau)) * eye,
                                                          abs=1e-7)
    assert np.array(report["Lag_second"]) == pytest.approx((1 - math.exp(-(T - s) / tau)) * eye, abs=1e-7)


def test_the_map_keeps_the_left_right_symmetry(report):
    """Longitudinal and lateral states do not couple; a left and a right wing command move the
    longitudinal states alike and the lateral ones in opposite directions (mirror symmetry)."""
    states = report["states"]
    lon, lat = [states.index(s) for s in LONGITUDINAL], [states.index(s) for s in LATERAL]
    Phi = np.array(report["Phi"])
    assert np.max(np.abs(Phi[np.ix_(lon, lat)])) < 1e-7 * np.max(np.abs(Phi))
    assert np.max(np.abs(Phi[np.ix_(lat, lon)])) < 1e-7 * np.max(np.abs(Phi))
    inputs = report["inputs"]
    for key in ("Gamma_first", "Gamma_second", "Phi_lag"):
        G = np.array(report[key])
        scale = np.max(np.abs(G))
        for name in ("stroke_amplitude", "stroke_offset", "aoa_down", "aoa_up"):
            left, right = G[:, inputs.index(f"{name}_left")], G[:, inputs.index(f"{name}_right")]
            assert np.max(np.abs(left[lon] - right[lon])) < 1e-6 * scale, (key, name)
            assert np.max(np.abs(left[lat] + right[lat])) < 1e-6 * scale, (key, name)


@pytest.mark.parametrize("delay_periods", [0.0, 0.4, None, 2.0])
@pytest.mark.parametrize("disturbed", [False, True])
def test_the_map_predicts_the_flapping_fmu(plant, period, delay_periods, disturbed):
    """A controller (the LQR on the map) from a small perturbation, and with small steps of
    every disturbance channel, on the FMU in design.verify's loop and on the map in tests' own
    loop (MapPlant): every sampled state agrees to 2% of its largest deviation, closer than the
    averaged model's prediction (SampledPlant).  Delays of none, 0.4 and 2 periods and the 5 ms
    (None: 1.09 periods)."""
    delay = DELAY if delay_periods is None else delay_periods * period
    dp = DiscretePlant.from_dict(analysis.sampled_report("drosophila", delay=delay))
    ctrl = lqr(dp, period, delay)
    a = analysis.analysis("drosophila")
    ref = orbit_reference(a.fmu, ctrl.trim_inputs, a.species.wing_length)
    # small enough for the second-order terms (1e-2 of the response at ten times this) to stay below 2e-3
    x0 = {"theta": math.radians(0.05), "phi": math.radians(0.05), "v": 5e-4, "w": 5e-4}
    weight, length = a.species.mass * a.species.gravity, a.species.wing_length
    d = (np.array([1, -1, 1, -1, 1, -1]) * 1e-4 * weight * np.array([1, 1, 1, length, length, length])
         if disturbed else np.zeros(6))
    run = simulate_closed_loop(ctrl, a.fmu, ref, x0, wingbeats=40,
                               disturbance={n: (lambda t, v=v: v) for n, v in zip(dp.disturbances, d)})
    fmu = np.array([run.states[s] for s in BODY_STATES]).T
    start = np.array([x0.get(s, 0.0) for s in BODY_STATES])
    on_map, _ = MapPlant(dp).run(ctrl, start, 41, disturbance=np.tile(d, (41, 1)))
    averaged, _ = SampledPlant(plant, period).run(ctrl, start, 41, disturbance=np.tile(d, (41, 1)))
    scale = np.max(np.abs(fmu), axis=0)
    keep = scale > 0
    err_map = np.max(np.abs(on_map - fmu)[:, keep] / scale[keep])
    err_avg = np.max(np.abs(averaged - fmu)[:, keep] / scale[keep])
    print(f"\nrelative error of the prediction: sampled map {err_map:.2e}, averaged model {err_avg:.2e}")
    assert err_map < 0.02
    assert err_map < err_avg


def _map_of_continuous_plant(plant, T, delay):
    """The one-period map of dx/dt = A x + B f + Bw d, df/dt = (u - f) / tau, with u = a over
    [0, split) and b after it, by matrix exponentials (written out here, not design.discrete)."""
    n, m, p = len(plant.states), len(plant.inputs), len(plant.disturbances)
    tau = plant.input_time_constant
    N = n + m
    Aa = np.zeros((N, N))
    Aa[:n, :n], Aa[:n, n:], Aa[n:, n:] = plant.A, plant.B, -np.eye(m) / tau
    Bu = np.vstack([np.zeros((n, m)), np.eye(m) / tau])
    Bd = np.vstack([plant.Bw, np.zeros((m, p))])
    l = math.ceil(delay / T - 1e-12) if delay > 0 else 0
    split = T - (l * T - delay) if l else 0.0

    def seg(h):
        E = expm(np.block([[Aa, Bu, Bd], [np.zeros((m + p, N + m + p))]]) * h)
        return E[:N, :N], E[:N, N:N + m], E[:N, N + m:]
    E1, U1, D1 = seg(split)
    E2, U2, D2 = seg(T - split)
    E, first, second, dist = E2 @ E1, E2 @ U1, U2, E2 @ D1 + D2
    return DiscretePlant(Phi=E[:n, :n], Phi_lag=E[:n, n:], Gamma_first=first[:n], Gamma_second=second[:n],
                         Gamma_w=dist[:n], Lag=E[n:, n:], Lag_first=first[n:], Lag_second=second[n:],
                         sample_time=T, delay=delay, split=split, states=plant.states, inputs=plant.inputs,
                         disturbances=plant.disturbances, trim_inputs=plant.trim_inputs,
                         input_time_constant=tau)


@pytest.mark.parametrize("delay_periods", [0.0, 0.4, 1.09, 2.0])
def test_design_model_of_a_map_is_the_zero_order_hold_model(plant, period, delay_periods):
    """The design model built from a map (design.scaled, from a DiscretePlant) and the one built
    from the continuous plant (exact zero-order hold, design.discrete) are the same matrices when
    the map is the continuous plant's own, for delays of none, a fraction of, more than one and
    exactly two periods."""
    delay = delay_periods * period
    dp = _map_of_continuous_plant(plant, period, delay)
    x_scale, v_scale = bryson_weights(plant.states)
    d_scale = np.geomspace(1e-7, 1e-5, len(plant.disturbances))      # distinct: a permutation would show
    a = scaled_model(plant, period, delay, x_scale, v_scale, d_scale)
    b = scaled_model(dp, period, delay, x_scale, v_scale, d_scale)
    for name in ("F", "G", "Gw"):
        A, B = getattr(a, name), getattr(b, name)
        assert A.shape == B.shape, name
        assert np.max(np.abs(A - B)) < 1e-9 * max(1.0, np.max(np.abs(A))), name


def test_malformed_sampled_plants_are_named(report, period):
    with pytest.raises(PlantError, match="field 'Gamma_w' missing"):
        DiscretePlant.from_dict({k: v for k, v in report.items() if k != "Gamma_w"}, origin="map.json")
    with pytest.raises(PlantError, match="field 'Phi': shape"):
        DiscretePlant.from_dict({**report, "Phi": np.eye(3).tolist()})
    with pytest.raises(PlantError, match="field 'split'"):
        DiscretePlant.from_dict({**report, "split": 2 * report["sample_time"]})
    with pytest.raises(PlantError, match="field 'split'.*holds the older command"):
        DiscretePlant.from_dict({**report, "split": report["sample_time"]})       # not the 5 ms delay's
    with pytest.raises(PlantError, match="field 'Lag': non-finite"):
        DiscretePlant.from_dict({**report, "Lag": (np.array(report["Lag"]) * np.nan).tolist()})
    dp = DiscretePlant.from_dict(report)
    x_scale, v_scale = bryson_weights(dp.states)
    with pytest.raises(ValueError, match="not .* and 0.002 s"):
        scaled_model(dp, period, 0.002, x_scale, v_scale)


def test_cli_sampled():
    proc = subprocess.run([sys.executable, "-m", "pyfmu.cli", "sampled", "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    for key in ("Phi", "Phi_lag", "Gamma_first", "Gamma_second", "Gamma_w", "Lag", "Lag_first", "Lag_second",
                "sample_time", "delay", "split", "states", "inputs", "disturbances", "trim", "averaged_trim_inputs",
                "averaged_trim_orbit_drift_m_s", "multipliers", "exponents", "trim_closure"):
        assert key in d, key
    DiscretePlant.from_dict(d)
    text = subprocess.run([sys.executable, "-m", "pyfmu.cli", "sampled"], capture_output=True, text=True,
                          timeout=300).stdout
    assert "trim on the flapping orbit" in text and "drifts" in text


def test_delay_split_takes_whole_periods_up_to_rounding():
    """delay = l T - m with 0 <= m < T; a delay of k periods written as k / f is k periods (the
    rounding of k / f must not give a split a hair above T or l one too many)."""
    from design.discrete import delay_split
    for f in (150.9, 218.0, 229.7):
        T = 1 / f
        for k in range(4):
            assert delay_split(T, k / f) == (k, 0.0)
    T = 1 / 218.0
    l, m = delay_split(T, 5e-3)
    assert l == 2 and m == pytest.approx(2 * T - 5e-3)
    with pytest.raises(ValueError, match="delay"):
        delay_split(T, -1e-3)


@pytest.mark.parametrize("phase", [0.25, 0.5, 0.75])
def test_maps_at_other_sampling_phases_are_similar_to_phase_zero(report, phase):
    """Floquet: the one-period map of the free body from the orbit at phase s is P_s = Psi P_0
    Psi^-1 (Psi the transition from phase 0 to s), so its multipliers are those of the phase-0
    map whatever s, while the matrix itself is another; and the sampled orbit state at phase s
    is not the phase-0 one (the body pitches within the wingbeat)."""
    other = analysis.sampled_report("drosophila", delay=DELAY, phase=phase)
    P0, Ps = np.array(report["Phi"]), np.array(other["Phi"])
    mu0 = np.sort_complex(np.linalg.eigvals(P0))
    mus = np.sort_complex(np.linalg.eigvals(Ps))
    np.testing.assert_allclose(mus, mu0, atol=1e-7)
    assert np.max(np.abs(Ps - P0)) > 1e-3 * np.max(np.abs(P0))
    assert other["sampling_phase"] == phase
    with pytest.raises(Exception, match="phase"):
        analysis.sampled_report("drosophila", delay=DELAY, phase=1.0)
