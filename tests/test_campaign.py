"""The Monte Carlo campaign (design.campaign, hoverfmu campaign): oracles.

- one sample at the nominal values reproduces ``hoverfmu verify`` run for run;
- a controller that stabilizes a plant family recovers every sample of it; the open loop
  (all gains zero) recovers none, and the exit status says so;
- the same seed gives the same table on one and on two Dask workers (and in-process);
- a local Dask cluster is started and the campaign connects to it by its address.
Small on purpose: few samples, few wingbeats.
"""
import json
import math
import re

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("design.recovery", reason="design/recovery.py (the recovery criterion) not merged yet")

from design import campaign as C  # noqa: E402
from pyfmu.cli import main  # noqa: E402
from pyfmu.species import Uncertainty, load_species  # noqa: E402

WINGBEATS = 30


@pytest.fixture(scope="module")
def lqr_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "lqr.json"
    assert main(["design", "lqr", "--out", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def open_loop_file(lqr_file):
    """The LQR file with every gain zero: the trim commands, open loop."""
    d = json.loads(lqr_file.read_text())
    for key in ("K", "K_virtual", "K_internal"):
        d[key] = np.zeros_like(np.array(d[key], float)).tolist()
    d["design"] = "open_loop"
    path = lqr_file.with_name("open_loop.json")
    path.write_text(json.dumps(d))
    return path


@pytest.fixture(scope="module")
def prepared(lqr_file):
    return C.prepare(lqr_file, wingbeats=WINGBEATS)


@pytest.fixture(scope="module")
def cluster():
    """A local Dask cluster of two worker processes, as a user would start one."""
    from dask.distributed import LocalCluster
    cl = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    yield cl
    cl.close()


@pytest.fixture(scope="module")
def client(cluster):
    from dask.distributed import Client
    c = Client(cluster.scheduler_address)      # connected by its address
    yield c
    c.close()


def narrow_species(src, dst, rel=0.01, delay=(5e-3, 5.3e-3)):
    """A copy of a species file whose declared ranges are +-rel around each value (uniform) and
    whose sensing delay lies within `delay`: a plant family close to the nominal plant."""
    out, value = [], None
    for line in src.read_text().splitlines():
        m = re.match(r"value = (.*)", line)
        if m:
            value = float(m.group(1))
        if line.startswith("range = "):
            lo, hi = (value * (1 - rel), value * (1 + rel)) if value else (-1e-7, 1e-7)
            line = f"range = [{min(lo, hi)!r}, {max(lo, hi)!r}]"
        elif line.startswith("distribution = "):
            line = 'distribution = "uniform"'
        elif line.startswith("sigma = "):
            continue
        out.append(line)
    text = "\n".join(out) + "\n"
    text = re.sub(r"(\[sensing_delay\]\n(?:.*\n)*?)range = .*\n",
                  lambda mm: mm.group(1) + f"range = [{delay[0]!r}, {delay[1]!r}]\n", text)
    dst.write_text(text)
    return dst


def test_draws_are_seeded_per_sample_and_inside_the_declared_ranges(species):
    a = C.draw_samples(species, 6, seed=11, controller_delay=5e-3)
    b = C.draw_samples(species, 3, seed=11, controller_delay=5e-3)
    assert a[:3] == b                                   # sample i does not depend on how many are drawn
    assert C.draw_samples(species, 3, seed=12, controller_delay=5e-3) != b
    for s in a:
        for name, x in s.values.items():
            u = species.uncertainty[name]
            assert u.low <= x <= u.high, name
        assert 5e-3 <= s.delay <= 12e-3 and 0 <= s.sample_phase < 1 and s.unsteady
        # r1_hat follows r2_hat by Ellington's regression r2 = 0.929 r1^0.732, through the nominal pair
        ratio = species.values["r1_hat"] / (species.values["r2_hat"] / 0.929) ** (1 / 0.732)
        assert s.values["r1_hat"] == pytest.approx(min(max(ratio * (s.values["r2_hat"] / 0.929) ** (1 / 0.732),
                                                           species.uncertainty["r1_hat"].low),
                                                       species.uncertainty["r1_hat"].high))
    assert not set(C.NOT_DRAWN) & set(a[0].values)      # commands and r3_hat are not plant parameters


def test_fmu_parameters_rotate_the_drawn_inertias(species):
    """The stroke-plane inertia of a drawn plant: trace and xz-determinant are those of the
    drawn principal inertias (rotation invariants)."""
    s = C.draw_samples(species, 1, seed=2, controller_delay=5e-3)[0]
    p = C.fmu_parameters(species, s.values)
    v = s.values
    assert p["Ixx"] + p["Iyy"] + p["Izz"] == pytest.approx(v["inertia_roll"] + v["inertia_pitch"] + v["inertia_yaw"])
    assert p["Ixx"] * p["Izz"] - p["Ixz"] ** 2 == pytest.approx(v["inertia_roll"] * v["inertia_yaw"])
    assert p["mass"] == v["mass"] and p["wake_capture_gain"] == v["wake_capture_gain"]


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    assert C.wilson_interval(0, 10) == pytest.approx((0.0, z * z / (10 + z * z)))
    assert C.wilson_interval(10, 10) == pytest.approx((10 / (10 + z * z), 1.0))
    assert C.wilson_interval(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)   # the textbook 95% interval


def test_summary_counts_each_scenario_group_apart():
    """A table written by hand: each group's rate counts its own runs alone, the groups add up to
    the design's total, and a group no scenario of which ran is left out."""
    import pandas as pd
    rows = [("a", "pitch40", "perturbation", True, False), ("a", "roll30", "perturbation", False, True),
            ("a", "bound_lift_step", "bound", True, False), ("a", "roll_torque_step", "disturbance", False, True),
            ("a", "pitch_torque_step", "disturbance", False, False)]
    table = pd.DataFrame(rows, columns=["design", "scenario", "group", "recovered", "tumbled"])
    table["held"] = ~table["tumbled"]
    table["settle_time_s"] = [0.1, math.inf, 0.2, math.inf, math.inf]
    table["attitude_settle_time_s"] = table["settle_time_s"]
    groups = C.summarize(table)["designs"]["a"]["groups"]
    assert list(groups) == ["perturbation", "bound", "disturbance"]          # GROUPS' order, unsteady not run
    assert [(g["recovered"], g["runs"], g["tumbled"]) for g in groups.values()] == [(1, 2, 1), (1, 1, 0), (0, 2, 1)]
    assert groups["perturbation"]["success_rate"] == 0.5 and groups["bound"]["settle_time_s"]["p50"] == 0.2


def test_nominal_sample_reproduces_verify(prepared):
    """The nominal plant, every scenario: the same runs as `hoverfmu verify` (same reference,
    same terms, same disturbances), to the last bit, judged by the same criterion."""
    from design.recovery import assess
    from design.verify import UNSTEADY_TERMS, bound_signals, disturbance_signals, simulate_closed_loop
    controller, species, ctx = prepared
    fmu = C._fmu_file(ctx)
    scenarios = C.all_scenarios()
    rows = C.run_batch(ctx, [C.nominal_sample(species, controller.delay)], scenarios)
    assert [r["scenario"] for r in rows] == [s.name for s in scenarios]
    for row, sc in zip(rows, scenarios):
        kw = {}
        if sc.group == "unsteady":
            kw["parameters"] = UNSTEADY_TERMS
        if sc.group == "disturbance":
            kw["disturbance"] = disturbance_signals(fmu, sc.spec)
        if sc.group == "bound":
            kw["disturbance"] = bound_signals(sc.spec, ctx.bound)
        perturbation = sc.spec if sc.group in ("perturbation", "unsteady") else {}
        # the trim scenario: the undisturbed hover from the trim commands, settle_wingbeats long
        wingbeats = ctx.settle_wingbeats if sc.group == "trim" else WINGBEATS
        run = simulate_closed_loop(controller, fmu, ctx.reference, perturbation, wingbeats=wingbeats, name=sc.name, **kw)
        verdict = assess(run.time, run.states)
        assert row["recovered"] == verdict.recovered and row["settle_time_s"] == verdict.settle_time, sc.name
        assert row["peak_theta_deg"] == float(np.max(np.abs(run.states["theta"]))) * math.degrees(1), sc.name
        assert row["final_w"] == float(run.states["w"][-1]) and row["final_phi_deg"] == float(run.states["phi"][-1]) * math.degrees(1)
        assert row["clipped"] == run.metrics["clipped"] and row["held"] == (not run.lost)


def test_stabilizing_controller_recovers_its_plant_family(prepared, client, tmp_path, species):
    """The LQR on a family close to its design plant (values +-1%, delay 5-5.3 ms, sampled near
    the design phase, the unsteady terms and sensor noise on): every sample recovers."""
    controller, _, ctx = prepared
    family = load_species(narrow_species(species.path, tmp_path / "narrow.toml"))
    near_phase = Uncertainty("sampling_phase", 0.0, 0.0, 0.02, "uniform", None, "1", "near the design phase")
    plan = C.draw_samples(family, 4, seed=3, controller_delay=controller.delay, sampling_phase=near_phase)
    import dataclasses
    ctx60 = dataclasses.replace(ctx, wingbeats=60)
    rows, _, workers = C.run_plan(ctx60, plan, C.select_scenarios(["pitch40", "roll30", "yaw30"]), client=client,
                                  progress=False)
    assert workers == 2
    assert all(r["recovered"] for r in rows), [(r["sample"], r["scenario"], r["reason"]) for r in rows if not r["recovered"]]
    assert all(r["unsteady"] for r in rows)


def test_a_run_goes_on_from_another_run_s_end_as_if_it_had_not_stopped(prepared, tmp_path, species):
    """simulate_closed_loop(start=run.final): 30 + 30 periods are the 60-period run (another
    path: the FMU instantiated afresh at the body state, wing phase, commands in force and in
    flight, and controller state of the first run's end).  A drawn plant of the narrow family,
    5-5.3 ms delay (a command in flight at each sample), the unsteady terms on.  Not to the bit:
    the fresh FMU integrates from its own start (measured 1e-5 rad, 1e-6 m/s), far inside the
    2 deg and 0.02 m/s bands."""
    from design.verify import UNSTEADY_TERMS, simulate_closed_loop
    controller, _, ctx = prepared
    fmu = C._fmu_file(ctx)
    family = load_species(narrow_species(species.path, tmp_path / "narrow.toml"))
    sample = C.draw_samples(family, 1, seed=3, controller_delay=controller.delay)[0]
    kw = dict(parameters={**C.fmu_parameters(ctx.species, sample.values), **UNSTEADY_TERMS}, delay=sample.delay)
    reference = C.phase_reference(controller, fmu, ctx.reference, sample.sample_phase)
    where = dict(sample_phase=sample.sample_phase, start_reference=ctx.reference)
    whole = simulate_closed_loop(controller, fmu, reference, {"phi": 0.2}, wingbeats=60, **where, **kw)
    first = simulate_closed_loop(controller, fmu, reference, {"phi": 0.2}, wingbeats=30, **where, **kw)
    assert first.final.pending, "the test needs a command in flight at the restart"
    rest = simulate_closed_loop(controller, fmu, reference, {}, wingbeats=30, start=first.final, **kw)
    # q alone 1e-2 rad/s: the pitch rate swings by rad/s within each wingbeat, where the restarted
    # integration differs most (measured 1.2e-3; the other angles and rates 2e-5 at most)
    for s in ("phi", "theta", "psi", "p", "q", "r"):
        assert np.max(np.abs(rest.states[s] - whole.states[s][30:])) < (1e-2 if s == "q" else 1e-4), s
    for s in ("u", "v", "w", "x", "y", "z"):
        assert np.max(np.abs(rest.states[s] - whole.states[s][30:])) < 1e-5, s
    assert np.max(np.abs(whole.states["phi"][30:])) > 1e-3          # still moving: not a trivial match
    with pytest.raises(ValueError, match="start"):
        simulate_closed_loop(controller, fmu, reference, {}, wingbeats=2, start=first.final, sample_phase=0.5, **kw)


def test_a_drawn_plant_s_scenarios_start_from_its_own_hover(tmp_path):
    """A plant the design's trim commands do not trim (hinge 0.1 mm ahead of the centre of mass:
    a pitch torque at t = 0), under an attitude-integral LQR.  Flown from the trim commands its
    hover pitches several degrees before the integrator trims it (the trim scenario keeps that
    transient).  A yaw perturbation changes nothing about pitch in hover (heading is a symmetry
    of the hover), so from the plant's own hover yaw30 barely pitches, while from the trim
    commands it shows the trim transient."""
    import dataclasses
    path = tmp_path / "lqr_integral.json"
    assert main(["design", "lqr", "--integral", "attitude", "--out", str(path)]) == 0
    controller, species, ctx = C.prepare(path, wingbeats=60)
    nominal = C.nominal_sample(species, controller.delay)
    plant = dataclasses.replace(nominal, values={**nominal.values, "hinge_forward": 1e-4}, nominal=False)
    chosen = C.select_scenarios(["yaw30", C.TRIM_SCENARIO])
    own = {r["scenario"]: r for r in C.run_batch(ctx, [plant], chosen)}
    from_trim = {r["scenario"]: r for r in C.run_batch(dataclasses.replace(ctx, settle_wingbeats=0), [plant], chosen)}
    hover = own[C.TRIM_SCENARIO]
    assert hover["peak_theta_deg"] > 5 and hover["recovered"] and abs(hover["final_theta_deg"]) < 0.05
    assert own["yaw30"]["from_own_hover"] and not from_trim["yaw30"]["from_own_hover"]
    assert own["yaw30"]["recovered"] and own["yaw30"]["peak_theta_deg"] < 2
    assert from_trim["yaw30"]["peak_theta_deg"] > 5
    assert own["yaw30"]["peak_psi_deg"] == pytest.approx(30, abs=0.01)
    # the nominal plant is not settled: its runs are verify's
    assert not C.run_batch(ctx, [nominal], chosen[:1])[0]["from_own_hover"]


def test_open_loop_fails_every_sample_and_the_exit_status_says_so(open_loop_file, cluster, tmp_path, capsys):
    out = tmp_path / "open"
    status = main(["campaign", str(open_loop_file), "--samples", "3", "--seed", "4", "--scenarios", "pitch40,roll30",
                   "--wingbeats", str(WINGBEATS), "--scheduler", cluster.scheduler_address, "--out", str(out),
                   "--min-success", "0.5", "--json"])
    assert status == 1
    report = json.loads(capsys.readouterr().out)
    assert report["overall"]["recovered"] == 0 and report["overall"]["runs"] == 6
    import pandas as pd
    table = pd.read_parquet(out / "campaign.parquet")
    assert len(table) == 6 and not table["recovered"].any()
    # the open loop has no hover to start from: its drawn plants tumble from the trim commands
    assert table["reason"].str.startswith("not flown: no hover to start from").all(), table["reason"].tolist()
    assert (out / "recovery_times.png").is_file() and (out / "failure_rates.png").is_file()
    assert "open_loop" in (out / "summary.md").read_text()


def test_same_seed_same_table_on_one_and_two_workers(lqr_file, client):
    from dask.distributed import Client, LocalCluster
    kw = dict(samples=3, seed=9, scenarios=["pitch40", "bound_lift_step"], wingbeats=12, progress=False)
    two = C.run_campaign(lqr_file, client=client, **kw)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cl, \
            Client(cl.scheduler_address) as one_client:
        one = C.run_campaign(lqr_file, client=one_client, **kw)
    assert (one.workers, two.workers) == (1, 2)
    import pandas as pd
    pd.testing.assert_frame_equal(one.table, two.table)
    assert one.summary == two.summary


def test_a_run_does_not_depend_on_the_other_scenarios_flown(lqr_file, client):
    """The same plants and seed: each (sample, scenario) row of a campaign on two scenarios is the
    row of the campaign on that scenario alone, its sensor noise included (the drawn samples
    carry noise; its seed is the sample's and the scenario's, not the scenario's place in the
    list asked for)."""
    import pandas as pd
    kw = dict(samples=2, seed=11, wingbeats=12, progress=False)
    both = C.run_campaign(lqr_file, client=client, scenarios=["roll30", "yaw30"], **kw).table
    timing = [c for c in both.columns if c.startswith("run_")]
    for name in ("roll30", "yaw30"):
        alone = C.run_campaign(lqr_file, client=client, scenarios=[name], **kw).table
        mine = both[both["scenario"] == name].reset_index(drop=True)
        pd.testing.assert_frame_equal(mine.drop(columns=timing), alone.reset_index(drop=True).drop(columns=timing))


def test_uncertainty_command_lists_the_campaign_uncertainties(capsys):
    assert main(["uncertainty", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["sensing_delay"]["range"] == pytest.approx([5e-3, 12e-3])
    assert rows["wake_capture_gain"]["drawn"] and rows["sampling_phase"]["range"] == [0.0, 1.0]
    assert "not_drawn_because" in rows["frequency"] and "sensor_noise" in rows
    assert main(["uncertainty", "--species", "hawkmoth"]) == 0
    assert "hinge_height" in capsys.readouterr().out


def test_campaign_refuses_unknown_scenarios(lqr_file, capsys):
    assert main(["campaign", str(lqr_file), "--scenarios", "loop_the_loop", "--workers", "1"]) == 2
    assert "unknown scenario" in capsys.readouterr().err


def test_demo_section_is_markdown_with_its_plots(lqr_file, open_loop_file, client, tmp_path):
    text = C.demo_section([lqr_file, open_loop_file], tmp_path / "campaign", samples=1, wingbeats=8,
                          scenarios=["pitch40"], client=client)
    assert "| lqr | pitch40 |" in text and "| open_loop | pitch40 | 0/1 |" in text
    assert "](campaign/recovery_times.png)" in text and (tmp_path / "campaign" / "campaign.parquet").is_file()


def test_the_same_context_runs_again_and_again_on_one_client(prepared, client, species):
    """run_plan called repeatedly on one client with the same context (bench_campaign's repeats,
    a user's loop): each call scatters the context under a key of its own.  Under its content
    hash the calls shared one key, and a finished call's released future dropped the data the
    next one's tasks needed ("lost dependencies", seen in bench_campaign)."""
    controller, _, ctx = prepared
    plan = C.draw_samples(species, 2, 4, controller.delay)
    scenarios = C.select_scenarios(["pitch40"])
    import dataclasses
    small = dataclasses.replace(ctx, wingbeats=6)
    first = None
    for _ in range(6):
        rows, _, workers = C.run_plan(small, plan, scenarios, client=client, per_task=1, progress=False)
        rows = [{k: v for k, v in r.items() if k not in ("run_seconds", "run_cpu_seconds")} for r in rows]
        assert workers == 2 and len(rows) == 2
        first = first or rows
        assert rows == first


def test_a_failing_run_on_a_worker_reaches_the_caller(prepared, species):
    """connect() silences the workers' logs below CRITICAL (a heartbeat racing the shutdown
    logged a traceback at ERROR); a run that fails on a worker must still fail the campaign."""
    import dataclasses
    controller, _, ctx = prepared
    good = C.draw_samples(species, 1, 3, controller.delay)[0]
    bad = dataclasses.replace(good, delay=-1.0)
    client, cluster = C.connect(None, 1)
    try:
        with pytest.raises(Exception, match="delay"):
            C.run_plan(dataclasses.replace(ctx, wingbeats=4), [bad], C.select_scenarios(["pitch40"]),
                       client=client, progress=False)
    finally:
        client.close()
        cluster.close()


def test_linear_check_draws_the_campaign_s_plants_and_the_open_loop_is_unstable_on_each(
        lqr_file, open_loop_file, tmp_path, capsys):
    """campaign --linear: the plants are the campaign's (same seed: same delays and phases); the
    hover is open-loop unstable (its one-wingbeat map has a multiplier outside the unit circle),
    so the open loop (all gains zero) is unstable on every drawn plant and has no margins; the
    summary counts what the table holds."""
    import pandas as pd
    status = main(["campaign", str(lqr_file), str(open_loop_file), "--linear", "--samples", "4", "--seed", "2",
                   "--out", str(tmp_path), "--json"])
    assert status == 0
    report = json.loads(capsys.readouterr().out)
    table = pd.read_parquet(tmp_path / "linear.parquet")
    drawn = C.draw_samples(load_species("drosophila"), 4, 2, 5e-3)
    for name in ("lqr", "open_loop"):
        mine = table[table["design"] == name].sort_values("sample")
        assert mine["delay_s"].tolist() == [s.delay for s in drawn]
        assert mine["sampling_phase"].tolist() == [s.sample_phase for s in drawn]
        summary = report["designs"][name]
        assert summary["plants"] == 4
        assert summary["unstable"] == int((mine["spectral_radius"] >= 1).sum())
        stable = mine[mine["stable"]]
        assert stable["gain_margin_low"].lt(1).all() and stable["gain_margin_high"].gt(1).all()
    open_loop = report["designs"]["open_loop"]
    assert open_loop["unstable"] == 4 and "gain_margin_high_median" not in open_loop


def test_linear_check_refuses_the_options_of_the_runs(lqr_file, capsys):
    assert main(["campaign", str(lqr_file), "--linear", "--scenarios", "pitch40", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "--linear" in err and "--scenarios" in err and "--workers" in err
