"""One LQR gain over the one-wingbeat maps at several delays (design.lqr_delays): its certificate
against an independent construction of each closed loop, the single-delay LQR it replaces being
unstable at the long delay, and the long delay on the flapping FMU."""
import math

import numpy as np
import pytest

# linear_radius: the spectral radius of the SI controller file's law closed around the exact
# delayed model of the map at the map's own delay (the law from the file's matrices, not the
# design's scaled loop)
from design.campaign import linear_radius
from design.lqr import ATTITUDE, DesignError, lqr
from design.lqr_delays import delay_range_lqr
from design.verify import controller_reference, simulate_closed_loop

NODES_MS = (5.0, 8.5, 12.0)
CHECKS_MS = (6.75, 10.25)


@pytest.fixture(scope="module")
def maps(sampled_plant):
    from design.plant import DiscretePlant
    from pyfmu import analysis
    T = sampled_plant.sample_time

    def at(ms):
        return DiscretePlant.from_dict(analysis.sampled_report("drosophila", T, ms * 1e-3))
    return {ms: at(ms) for ms in (*NODES_MS, *CHECKS_MS)}


@pytest.fixture(scope="module")
def over_delays(maps):
    return delay_range_lqr([maps[d] for d in NODES_MS], internal=maps[8.5], check=[maps[d] for d in CHECKS_MS],
                           integral=ATTITUDE, effort=30.0, delay=5e-3)




def test_one_gain_holds_every_delay_node_and_check(over_delays, maps):
    """Every node and check delay: the file's law is stable on the map, with the radius the
    certificate states; the cost did not rise from the start; the file carries the delay asked."""
    cert = over_delays.certificate
    for d, r in zip(NODES_MS, cert["spectral_radius_per_node"]):
        assert linear_radius(over_delays, maps[d]) == pytest.approx(r, rel=1e-8)
        assert r < 1
    for d, r in zip(CHECKS_MS, cert["check_spectral_radius"]):
        assert linear_radius(over_delays, maps[d]) == pytest.approx(r, rel=1e-8)
        assert r < 1
    assert cert["cost"] <= cert["start_cost"]
    assert over_delays.delay == 5e-3 and cert["internal_delay_s"] == pytest.approx(8.5e-3)
    assert cert["integral_states"] == list(ATTITUDE)


def test_the_single_delay_lqr_does_not_hold_the_range(maps):
    """The LQR made for 5 ms (same integrators) is unstable on the 12 ms map: the reason for the
    design over the range."""
    single = lqr(maps[5.0], maps[5.0].sample_time, delay=5e-3, integral=ATTITUDE)
    assert linear_radius(single, maps[5.0]) < 1
    assert linear_radius(single, maps[12.0]) > 1


def test_refuses_what_it_cannot_make(maps):
    with pytest.raises(DesignError, match="no maps"):
        delay_range_lqr([], internal=maps[5.0])
    with pytest.raises(DesignError, match="cannot hold"):
        delay_range_lqr([maps[5.0]], internal=maps[5.0], integral=("phi", "theta", "psi"))


@pytest.mark.parametrize("phases", [(0.5, 1.2), (0.0,), (0.25, 0.25)])
def test_refuses_sampling_phases_outside_the_wingbeat(phases):
    from design.lqr_delays import over_declared_uncertainty
    with pytest.raises(DesignError, match="lqr over delays: phases"):
        over_declared_uncertainty("drosophila", None, phases=phases)


def test_long_delay_on_the_fmu(fmu, over_delays, maps):
    """Pitch 10 deg on the nominal flapping FMU with a 12 ms delay: the design over the range
    recovers, the 5 ms LQR does not."""
    single = lqr(maps[5.0], maps[5.0].sample_time, delay=5e-3, integral=ATTITUDE)
    runs = {name: simulate_closed_loop(c, fmu, controller_reference(c), {"theta": math.radians(10)}, wingbeats=80,
                                       name="pitch10", delay=12e-3)
            for name, c in (("range", over_delays), ("single", single))}
    assert runs["range"].recovery.recovered, runs["range"].recovery.reason
    assert not runs["single"].recovery.recovered


LATERAL = ("y", "v", "phi", "psi", "p", "r")


def test_the_gain_keeps_the_maps_blocks(over_delays):
    """The maps of the symmetric fly decouple exactly into the longitudinal and the lateral block;
    the gain reads no state of the other block (in SI, from the file's matrices)."""
    n = len(over_delays.states)
    lateral_inputs = [i for i, v in enumerate(over_delays.virtual) if v.startswith("differential")]
    lateral = [over_delays.states.index(s) for s in LATERAL]
    longitudinal = [j for j in range(n) if j not in lateral]
    K = over_delays.K[:, :n]
    others = [i for i in range(len(over_delays.virtual)) if i not in lateral_inputs]
    assert np.all(K[np.ix_(lateral_inputs, longitudinal)] == 0)
    assert np.all(K[np.ix_(others, lateral)] == 0)
    assert np.abs(K[np.ix_(lateral_inputs, lateral)]).max() > 0 and np.abs(K[np.ix_(others, longitudinal)]).max() > 0
    blocks = over_delays.certificate["gain_blocks"]
    assert sorted(sorted(b["states"]) for b in blocks) == sorted([sorted(LATERAL), sorted(
        s for s in over_delays.states if s not in LATERAL)])


def test_a_roll_to_the_left_mirrors_a_roll_to_the_right_on_the_fmu(fmu, over_delays):
    """The FMU is left-right symmetric: from roll +20 deg and -20 deg the lateral states of the
    closed loop are opposite and the longitudinal ones equal, at every sample (a law that mixed
    the blocks would heave one way for a roll to the left and the other for one to the right)."""
    runs = [simulate_closed_loop(over_delays, fmu, controller_reference(over_delays), {"phi": sign * math.radians(20)},
                                 wingbeats=30, name="roll20") for sign in (1, -1)]
    for s, a in runs[0].states.items():
        b = runs[1].states[s]
        scale = max(np.abs(a).max(), 1e-12)
        if s in LATERAL:
            assert np.abs(a + b).max() <= 1e-9 * scale, s
        else:
            assert np.abs(a - b).max() <= 1e-9 * scale, s
    assert runs[0].recovery.recovered


def test_a_decay_rate_asked_is_held_at_every_node(maps, over_delays):
    """decay_rate: every node's spectral radius below exp(-rate T) (the file's law closed on
    each map), where the design without it is slower than that at its worst node."""
    T = maps[5.0].sample_time
    rate = -math.log(over_delays.certificate["value"]) / T * 1.5          # faster than the plain design
    fast = delay_range_lqr([maps[d] for d in NODES_MS], internal=maps[8.5], integral=ATTITUDE, effort=30.0,
                           decay_rate=rate)
    for d in NODES_MS:
        assert linear_radius(fast, maps[d]) < math.exp(-rate * T)
    assert over_delays.certificate["value"] > math.exp(-rate * T)


def test_peak_penalty_gradient_is_exact():
    """The penalty's adjoint gradient against central differences, on a random loop with angles
    beyond the limit and commands beyond their margins (the hinges active)."""
    from design.lqr_delays import loop_peak_penalty
    rng = np.random.default_rng(0)
    N, ny, m, nu, S, H = 7, 5, 2, 3, 2, 12
    F, G, C = 0.4 * rng.normal(size=(N, N)), rng.normal(size=(N, m)), rng.normal(size=(ny, N))
    K = 0.1 * rng.normal(size=(m, ny))
    X0, E = 3 * rng.normal(size=(N, S)), rng.normal(size=(H, N, S))
    args = ([0, 2], np.array([0.5, 0.8]), rng.normal(size=(nu, m)), np.array([1.0, 2.0, 0.5]), np.array([0.7, 1.0, 3.0]))
    P, dK, _ = loop_peak_penalty(K, F, G, C, X0, E, *args)
    assert P > 0
    h, num = 1e-6, np.zeros_like(K)
    for i in range(m):
        for j in range(ny):
            step = np.zeros_like(K)
            step[i, j] = h
            num[i, j] = (loop_peak_penalty(K + step, F, G, C, X0, E, *args, gradient=False)[0]
                         - loop_peak_penalty(K - step, F, G, C, X0, E, *args, gradient=False)[0]) / (2 * h)
    np.testing.assert_allclose(dK, num, rtol=1e-6, atol=1e-9 * np.max(np.abs(num)))


def _roll_peak(ctrl, plant, torque, steps=40):
    """The largest |roll| [deg] of the file's SI law (linear_form) closed around the map (SI, unit
    scales), under a roll torque step [N m] held from the start."""
    from design.scaled import scaled_model
    n = len(plant.states)
    sm = scaled_model(plant, plant.sample_time, plant.delay, np.ones(n), np.ones(5),
                      d_scale=np.ones(len(plant.disturbances)))
    A, B, Cc, D = ctrl.linear_form()
    d = np.zeros(len(plant.disturbances))
    d[plant.disturbances.index("dist_torque_x")] = torque
    z, w, peak = np.zeros(sm.N), np.zeros(A.shape[0]), 0.0
    for _ in range(steps):
        x = z[:n]
        v = Cc @ w + D @ x
        w = A @ w + B @ x
        z = sm.F @ z + sm.G @ v + sm.Gw @ d
        peak = max(peak, abs(z[plant.states.index("phi")]))
    return math.degrees(peak)


def test_peak_penalty_lowers_the_roll_under_a_torque_step(maps, over_delays):
    """The roll torque step of verify on the three node maps: with the peak penalty the file's law
    rolls less far than the design without it, on every node, and the certificate's peak is the
    largest roll of this independent run of the file's law (to the step's mid-period hold)."""
    from design.lqr_delays import peak_scenarios
    scen = peak_scenarios("drosophila", ("roll_torque_step",))
    torque = scen[0].disturbance["dist_torque_x"][1]
    with_peak = delay_range_lqr([maps[d] for d in NODES_MS], internal=maps[8.5], integral=ATTITUDE, effort=30.0,
                                delay=5e-3, peak_scenarios=scen, start_gain=over_delays, iterations=40)
    plain = {d: _roll_peak(over_delays, maps[d], torque) for d in NODES_MS}
    peaked = {d: _roll_peak(with_peak, maps[d], torque) for d in NODES_MS}
    assert all(peaked[d] < plain[d] for d in NODES_MS), (plain, peaked)
    cert = with_peak.certificate["peak_penalty"]["scenarios"]["roll_torque_step"]
    assert cert["peak_angle_deg"] == pytest.approx(max(peaked.values()), rel=1e-6)
    assert with_peak.certificate["start_effort"] == "warm start"


def test_a_start_unstable_at_a_node_is_discounted_into_a_stable_design(maps):
    """Warm-started from the 5 ms LQR, unstable on the 12 ms map: that node is discounted at first
    and its discount raised to one, and the design ends stable on every node (the file's law
    closed on each map, independently)."""
    single = lqr(maps[5.0], maps[5.0].sample_time, delay=5e-3, integral=ATTITUDE)
    assert linear_radius(single, maps[12.0]) > 1
    ctrl = delay_range_lqr([maps[d] for d in NODES_MS], internal=maps[5.0], integral=ATTITUDE, effort=30.0,
                           start_gain=single, iterations=20)
    assert ctrl.certificate["start_effort"] == "warm start"
    for d in NODES_MS:
        assert linear_radius(ctrl, maps[d]) < 1


@pytest.mark.parametrize("argv, message", [
    (["design", "lqr", "--phases", "0.5"], "--phases: options of the robust design on the maps"),
    (["design", "lqr", "--peak"], "--peak: options of the robust design on the maps"),
    (["design", "robust", "--model", "sampled", "--warm-start", "x.json"], "--warm-start: options of lqr --delay-range"),
])
def test_cli_delay_range_options_elsewhere_are_refused(argv, message, capsys):
    """The delay-range design's options are not silently ignored by another design: exit 2 and a
    line naming the option."""
    from pyfmu.cli import main
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.fixture(scope="module")
def small_declared():
    """A small design over the declared uncertainty: 5-6 ms, the roll inertia's box alone, one
    drawn plant, the nominal plant at half a wingbeat too."""
    from design.lqr_delays import over_declared_uncertainty
    c = over_declared_uncertainty("drosophila", (5e-3, 6e-3), dominant=1, remainder_samples=1, seed=3,
                                  phases=(0.5,), effort=30.0, decay_rate=0.0, integral=ATTITUDE,
                                  include=("inertia_roll",))
    c.species = "drosophila"          # as the CLI sets it
    return c


def test_a_files_maps_are_rebuilt_from_its_certificate(small_declared):
    """declared_maps_of rebuilds the maps from what the file records: the file's SI law closed on
    each rebuilt map (design.campaign.linear_radius) has the spectral radius the design's
    certificate states for that map, in the design's order; the vertices are the box's corners."""
    from design.lqr_delays import declared_maps_of
    cert = small_declared.certificate
    maps = declared_maps_of(small_declared)
    assert len(maps.plants) == len(cert["spectral_radius_per_node"])
    assert len(maps.check) == len(cert["check_spectral_radius"])
    for p, r in zip([*maps.plants, *maps.check], [*cert["spectral_radius_per_node"], *cert["check_spectral_radius"]]):
        assert linear_radius(small_declared, p) == pytest.approx(r, rel=1e-8)
    corners = sorted(maps.labels[i].split(",")[0] for i in maps.vertex)
    delays = len(cert["maps"]["family"]["vertex_delays_s"])
    assert corners == ["inertia_roll high"] * delays + ["inertia_roll low"] * delays


def test_certify_on_the_design_maps_is_bounded_by_them(small_declared, tmp_path, capsys):
    """hoverfmu certify --family design: the hull of the vertex maps proves a rate no faster than
    its slowest vertex, the other maps and checks each alone give the slowest of their rates, both
    read from the design's own certificate (-ln rho / T); the proved rate is the smaller."""
    import json

    from design.lqr_delays import declared_maps_of
    from pyfmu.cli import main
    path = small_declared.save(tmp_path / "small.json")
    assert main(["certify", str(path), "--family", "design", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    (res,) = got["designs"].values()
    cert = small_declared.certificate
    radii = [*cert["spectral_radius_per_node"], *cert["check_spectral_radius"]]
    vertex = set(declared_maps_of(small_declared).vertex)
    T = small_declared.sample_time

    def rate(rho):
        return -math.log(rho) / T
    assert res["vertex_decay_rate"] == pytest.approx(min(rate(radii[i]) for i in vertex), rel=1e-6)
    assert res["remainder_decay_rate"] == pytest.approx(
        min(rate(r) for i, r in enumerate(radii) if i not in vertex), rel=1e-6)
    assert 0 < res["hull_decay_rate"] <= res["vertex_decay_rate"] * (1 + 1e-9)
    assert res["decay_rate"] == pytest.approx(min(res["hull_decay_rate"], res["remainder_decay_rate"]))
    assert got["family"] == "design" and res["remainder"] == len(radii) - len(vertex)
    # one hull per two adjacent delay nodes of the vertices, covering them all; the hull rate the slowest's
    nodes = small_declared.certificate["maps"]["family"]["vertex_delays_s"]
    assert len(res["hulls"]) == max(1, len(nodes) - 1)
    assert {v for h in res["hulls"] for v in h["vertices"]} == set(got["families"][path.stem]["vertices"])
    assert res["hull_decay_rate"] == min(h["decay_rate"] for h in res["hulls"])


def test_certify_on_the_design_maps_refuses_a_file_without_them(over_delays, tmp_path, capsys):
    """A file made on maps given by hand records no family: certify --family design says so."""
    from pyfmu.cli import main
    path = over_delays.save(tmp_path / "bare.json")
    assert main(["certify", str(path), "--family", "design"]) != 0
    assert "records no family of maps (maps.family)" in capsys.readouterr().err
