"""The numbers of docs/campaign.md, from the code: a seeded Monte Carlo campaign small enough to be
rerun by the tests (``design.campaign``; seeded campaigns give the same table on any number of
workers), the nominal plant's delay sweep, and the fit of the fly's own loops (``design.fly``).

The designs are those of docs/design.md (``pyfmu.doc_design``: the defaults of ``hoverfmu
design``) and the fitted fly controller (``hoverfmu fly``).  The full campaign (20 plants) is the
command the doc gives; its tables are not recorded.
"""
from __future__ import annotations

import math
import tempfile
from functools import lru_cache
from pathlib import Path


from . import doc_design

DESIGNS = ("lqr", "lqr_attitude", "lqr_delays", "peak", "lmi", "robust", "fly")
SAMPLES = 10             # plants per campaign: the tests rerun it (about 2400 runs, two workers)
SEED = 1
WINGBEATS = doc_design.WINGBEATS     # verify's run length, the campaign's default
HELD = {"delay_range": (0.005, 0.00501), "sampling_phase": (0.0, 0.001)}   # the designs' delay, phase 0
DELAYS_MS = (5, 6, 7, 8, 9, 10, 11, 12)
LONG_WINGBEATS = 600     # a run five times verify's: long enough for a decay of 2/s to reach the bands
LONG_DESIGNS = ("lqr_delays", "robust")
LINEAR_SAMPLES = 40      # drawn plants of the linear check (maps only, no runs)
# the fly's loops command the wingbeat frequency too, which a one-wingbeat map holds (its period)
LINEAR_DESIGNS = tuple(n for n in DESIGNS if n != "fly")
LINEAR_SEED = 2          # other plants than the campaign's and the designs' own
SWEEP_PERTURBATION = {"theta": math.radians(10)}


@lru_cache(maxsize=1)
def fly_fit():
    """(controller, fit record) of the fly's loops fitted on the nominal FMU (``design.fly``)."""
    from design.fly import fit_gains
    return fit_gains(doc_design.SPECIES)


def controller(name: str):
    return fly_fit()[0] if name == "fly" else doc_design.design(name)


@lru_cache(maxsize=1)
def controller_files() -> dict[str, Path]:
    """The controller files of DESIGNS, written into a temporary directory (kept for the process)."""
    out = Path(tempfile.mkdtemp(prefix="insecthover-doc-campaign-"))
    files = {}
    for name in DESIGNS:
        ctrl = controller(name)
        ctrl.species = doc_design.SPECIES
        files[name] = ctrl.save(out / f"{name}.json")
    return files


@lru_cache(maxsize=2)
def campaign(held: bool):
    """The seeded campaign of every design on the same plants (everything declared drawn, or
    with the delay and the sampling phase held at the designs')."""
    from design.campaign import run_campaigns
    files = controller_files()
    kwargs = dict(HELD) if held else {}
    return run_campaigns([files[n] for n in DESIGNS], samples=SAMPLES, seed=SEED, wingbeats=WINGBEATS,
                         workers=2, progress=False, **kwargs)


def _ms(x) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x * 1e3:.0f}"


def overall_table(held: bool) -> str:
    res = campaign(held)
    lines = ["| design | recovered | rate | Wilson 95% | tumbled | not flown (no hover) | settle p50 [ms] | attitude back | "
             "attitude p50 [ms] |", "|---|---|---|---|---|---|---|---|---|"]
    for design, d in res.summary["designs"].items():
        r = d["overall"]
        lines.append(f"| {design} | {r['recovered']}/{r['runs']} | {r['success_rate']:.1%} | "
                     f"{r['wilson95'][0]:.1%}–{r['wilson95'][1]:.1%} | {r['tumbled']} | {r['not_flown']} | "
                     f"{_ms(r['settle_time_s']['p50'])} | "
                     f"{r['attitude_recovered']}/{r['runs']} | {_ms(r['attitude_settle_time_s']['p50'])} |")
    return "\n".join(lines)


def scenario_table(held: bool) -> str:
    """Per scenario (rows) and design (columns): recovered / plants, and the runs that tumbled."""
    from design.campaign import all_scenarios
    res = campaign(held)
    designs = list(res.summary["designs"])
    ran = next(iter(res.summary["designs"].values()))["scenarios"]
    scenarios = [sc.name for sc in all_scenarios() if sc.name in ran]      # verify's order
    lines = ["| scenario | " + " | ".join(designs) + " |", "|---" * (len(designs) + 1) + "|"]
    for s in scenarios:
        cells = [res.summary["designs"][d]["scenarios"][s] for d in designs]
        lines.append(f"| {s} | " + " | ".join(f"{r['recovered']}/{r['runs']} ({r['tumbled']})" for r in cells) + " |")
    return "\n".join(lines)


def group_table(held: bool) -> str:
    """Per design (rows) and scenario group (columns, ``design.campaign.GROUPS``): recovered / runs
    and the runs that tumbled."""
    from design.campaign import GROUPS
    res = campaign(held)
    lines = ["| design | " + " | ".join(f"{title} ({group})" for group, title in GROUPS.items()) + " |",
             "|---" * (len(GROUPS) + 1) + "|"]
    for design, d in res.summary["designs"].items():
        cells = [d["groups"].get(g) for g in GROUPS]
        lines.append(f"| {design} | " + " | ".join("–" if r is None else f"{r['recovered']}/{r['runs']} ({r['tumbled']})"
                                                   for r in cells) + " |")
    return "\n".join(lines)


def _counts(held: bool) -> dict:
    res = campaign(held)
    t = res.table
    return {"runs": len(t), "per_design": len(t) // len(DESIGNS), "scenarios": t["scenario"].nunique(),
            "rates": {d: v["overall"]["success_rate"] for d, v in res.summary["designs"].items()},
            "tumbled": {d: v["overall"]["tumbled"] for d, v in res.summary["designs"].items()},
            "not_flown": {d: v["overall"]["not_flown"] for d, v in res.summary["designs"].items()}}


def results_block() -> str:
    drawn, held = _counts(False), _counts(True)
    best = max(drawn["rates"], key=drawn["rates"].get)
    best_held = max(held["rates"], key=held["rates"].get)

    def rate_text(c, d):
        return f"{c['rates'][d]:.1%}"
    lines = [f"    hoverfmu campaign {' '.join(n + '.json' for n in DESIGNS)} --samples {SAMPLES} --seed {SEED} --workers 2",
             f"    hoverfmu campaign ... --samples {SAMPLES} --seed {SEED} --workers 2 --delay-range "
             f"{HELD['delay_range'][0]:g} {HELD['delay_range'][1]:g} --sampling-phase {HELD['sampling_phase'][0]:g} "
             f"{HELD['sampling_phase'][1]:g}", "",
             f"{SAMPLES} plants (seed {SEED}), {drawn['scenarios']} scenarios, {WINGBEATS} wingbeats per run, every "
             f"design on the same plants ({drawn['per_design']} runs per design):", "",
             f"**Everything declared drawn** ({drawn['runs']} runs):", "", overall_table(False), "",
             "Per scenario: recovered / plants (tumbled runs). Where a design's plant tumbles in `hover_from_trim` "
             "(the undisturbed hover from the trim commands, flown first), that plant's other scenarios have no hover to "
             "start from: they are not flown and count as lost (the first table's \"not flown\").", "",
             scenario_table(False), "",
             "By scenario group: recovered / runs (tumbled runs); the disturbances as fractions of the weight are "
             "not scaled to the bound the designs are made for:", "", group_table(False), "",
             f"**Delay held at the designs' 5 ms and the sampling phase at 0** (species values, unsteady strengths and "
             f"noise drawn; {held['runs']} runs):", "", overall_table(True), "", scenario_table(True), "", group_table(True), "",
             "On these plants: "
             + ("no design recovers a run with everything drawn" if drawn["rates"][best] == 0 else
                f"at most {rate_text(drawn, best)} of the runs recover with everything drawn ({best})")
             + f", and {sum(drawn['tumbled'].values())} of the {drawn['runs']} runs tumble and "
             f"{sum(drawn['not_flown'].values())} are not flown (the plant's hover from the trim commands lost); "
             f"with the delay and the phase held, {sum(held['tumbled'].values())} tumble, "
             f"{sum(held['not_flown'].values())} are not flown and "
             + ("none recovers" if held["rates"][best_held] == 0 else
                f"at most {rate_text(held, best_held)} recover ({best_held})") + "."]
    return "\n".join(lines)


def robust_block() -> str:
    """The robust design on the maps beside the others in the campaign with everything drawn: its
    tumbles (by scenario) and recoveries."""
    t = campaign(False).table
    mine = t[t["design"] == "robust"]
    tumbled = mine[mine["tumbled"]]["scenario"].value_counts()
    where = ", ".join(f"{s} {n}" for s, n in sorted(tumbled.items())) or "none"
    others = ", ".join(f"{d} {int(g['tumbled'].sum())} and {int((~g['flown']).sum())}" for d, g in t.groupby("design")
                       if d != "robust")
    return (f"With everything drawn ({len(mine)} runs per design, above) the robust design on the maps tumbles in "
            f"{int(mine['tumbled'].sum())} runs (by scenario: {where}), {int((~mine['flown']).sum())} are not flown "
            f"(its hover from the trim commands lost), and it recovers {int(mine['recovered'].sum())}; the others "
            f"tumble and are not flown in: {others}.")


def moved_scenarios() -> list[str]:
    """The perturbations and the unsteady scenarios: no disturbance persists."""
    from design.campaign import all_scenarios
    return [s.name for s in all_scenarios() if s.group in ("perturbation", "unsteady")]


@lru_cache(maxsize=1)
def long_campaign():
    """LONG_DESIGNS on the campaign's plants (everything drawn), the moved scenarios only, over
    LONG_WINGBEATS."""
    from design.campaign import run_campaigns
    files = controller_files()
    return run_campaigns([files[n] for n in LONG_DESIGNS], samples=SAMPLES, seed=SEED, wingbeats=LONG_WINGBEATS,
                         scenarios=moved_scenarios(), workers=2, progress=False)


def long_block() -> str:
    """What the designs of LONG_DESIGNS do given LONG_WINGBEATS, beside the same runs at WINGBEATS."""
    long_t, t = long_campaign().table, campaign(False).table
    period = doc_design.period()
    lines = [f"    hoverfmu campaign {' '.join(n + '.json' for n in LONG_DESIGNS)} --samples {SAMPLES} --seed {SEED} "
             f"--wingbeats {LONG_WINGBEATS} --scenarios {' '.join(moved_scenarios())}",
             "", f"The same plants, the perturbations and the unsteady scenarios ({len(moved_scenarios())} per plant), "
             f"over {LONG_WINGBEATS} wingbeats ({LONG_WINGBEATS * period:.2f} s) beside {WINGBEATS} "
             f"({WINGBEATS * period:.2f} s):", "",
             f"| design | recovered, {WINGBEATS} wingbeats | recovered, {LONG_WINGBEATS} | tumbled, {WINGBEATS} | "
             f"tumbled, {LONG_WINGBEATS} | tumbles over {LONG_WINGBEATS}, by scenario | peak sideslip v of those [m/s] |",
             "|---|---|---|---|---|---|---|"]
    for name in LONG_DESIGNS:
        mine = long_t[long_t["design"] == name]
        short = t[(t["design"] == name) & t["scenario"].isin(set(mine["scenario"]))]
        where = ", ".join(f"{s} {n}" for s, n in sorted(mine[mine["tumbled"]]["scenario"].value_counts().items())) or "none"
        v = mine[mine["tumbled"]]["peak_v"]
        sideslip = f"{v.min():.2f}–{v.max():.2f}" if len(v) else "–"
        lines.append(f"| {name} | {int(short['recovered'].sum())}/{len(short)} | {int(mine['recovered'].sum())}/{len(mine)} | "
                     f"{int(short['tumbled'].sum())} | {int(mine['tumbled'].sum())} | {where} | {sideslip} |")
    return "\n".join(lines)


@lru_cache(maxsize=1)
def linear_checks() -> tuple:
    """Each design's law on the one-wingbeat maps of LINEAR_SAMPLES plants drawn as the campaign
    draws them (seed LINEAR_SEED), each at its delay and sampling phase: spectral radii and gain
    margins (``design.margins.linear_check``)."""
    from design.margins import linear_check
    return tuple(linear_check({name: controller(name) for name in LINEAR_DESIGNS}, doc_design.SPECIES,
                              LINEAR_SAMPLES, LINEAR_SEED))


def linear_radii() -> dict[str, list[float]]:
    """{design: spectral radius of its law on each drawn plant's map}."""
    return {name: [c.radius for c in linear_checks() if c.design == name] for name in LINEAR_DESIGNS}


def unstable(radii) -> int:
    """How many of the loops with these spectral radii are unstable (rho >= 1)."""
    return sum(1 for r in radii if r >= 1)


def linear_block() -> str:
    """Each design's linear loop on the maps of drawn plants: how many it leaves unstable, and
    its gain margins on the others."""
    from design.margins import K_MAX, K_MIN, summary, summary_table
    checks = summary(list(linear_checks()))
    lines = [f"{LINEAR_SAMPLES} plants drawn as the campaign draws them (seed {LINEAR_SEED}), each design's law closed on "
             "each plant's one-wingbeat map at its own delay and sampling phase (`hoverfmu campaign --linear`, "
             "`design.margins.linear_check`); ρ is the spectral radius per wingbeat (not the fly's loops, which "
             "command the wingbeat frequency too, the period of the maps):", "", *summary_table(checks)]
    lines += ["", "The gain margins (`design.margins`) are the factors by which every command's effect on the body may "
              "be scaled at once before the loop of that plant goes unstable, over the plants it is stable on (scanned "
              f"from ×{K_MIN:g} to ×{K_MAX:g}): below one, too little authority (clipped commands act less than asked); "
              "above one, too much (the stroke-averaged torques grow faster than linearly with the commands). The "
              "classical requirement for a flight-control loop is ×0.5 to ×2 (±6 dB)."]
    held = [f"{n} (slowest decay {-math.log(m['radius_max']) / doc_design.period():.2f}/s)"
            for n, m in checks.items() if m["unstable"] == 0]
    lines += ["", "Stable on every one of these plants: " + (", ".join(held) or "none of the designs") + "."]
    return "\n".join(lines)


@lru_cache(maxsize=None)
def delay_run(name: str, delay_ms: int):
    """pitch 10 deg on the nominal plant with the plant's delay set (WINGBEATS)."""
    from design.verify import controller_reference, simulate_closed_loop
    ctrl = controller(name)
    fmu, _ = doc_design.fly()
    return simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), SWEEP_PERTURBATION, wingbeats=WINGBEATS,
                                name="pitch10", delay=delay_ms * 1e-3)


def delay_block() -> str:
    def cell(r):
        if r.recovery.recovered:
            return "recovers"
        return "tumbles" if r.recovery.tumbled else "not back"
    lines = ["| design | " + " | ".join(f"{d} ms" for d in DELAYS_MS) + " |", "|---" * (len(DELAYS_MS) + 1) + "|"]
    for name in DESIGNS:
        lines.append(f"| {name} | " + " | ".join(cell(delay_run(name, d)) for d in DELAYS_MS) + " |")
    holds = [n for n in DESIGNS if delay_run(n, DELAYS_MS[-1]).recovery.recovered]
    lines += ["", f"On the nominal plant, pitch 10° with the plant's delay set (`simulate_closed_loop(..., delay=)`, "
              f"{WINGBEATS} wingbeats; the designs are made for 5 ms): "
              + (f"{', '.join(holds)} hold{'s' if len(holds) == 1 else ''} {DELAYS_MS[-1]} ms." if holds else
                 f"none holds {DELAYS_MS[-1]} ms.")]
    return "\n".join(lines)


def fly_block() -> str:
    _, rec = fly_fit()
    from design.fly import GRID_KI, GRID_KP, LOOPS
    names = {"pitch": "pitch (front-most stroke angle)", "roll": "roll (stroke-amplitude asymmetry)",
             "yaw": "yaw (angle-of-attack asymmetry)"}
    lines = [f"Fitted on the nominal Drosophila FMU by `hoverfmu fly` (two passes over the grid K_i in "
             f"{min(GRID_KI):g}–{max(GRID_KI):g}, K_p in {min(GRID_KP) * 1e3:g}–{max(GRID_KP) * 1e3:g} ms):", "",
             "| loop | K_i [rad/rad] | K_p [ms] | fitted on | attitude back in | the flies |", "|---|---|---|---|---|---|"]
    for loop in LOOPS:
        r = rec[loop.axis]
        flies = f"{r['flies_ms'][0]:g} ± {r['flies_ms'][1]:g} ms" if r["flies_ms"] else "< 60 ms"
        lines.append(f"| {names[loop.axis]} | {r['K_i']:g} | {r['K_p_s'] * 1e3:g} | {r['fitted_on']} | "
                     f"{_ms(r['attitude_recovery_s'])} ms | {flies} |")
    runs = {s: _verify_run(s) for s in doc_design.PERTURBATIONS}
    good = [f"{doc_design.LABELS[s]} back in {_ms(r.recovery.settle_time)} ms" for s, r in runs.items() if not r.lost]
    bad = [f"{doc_design.LABELS[s]} ({r.lost}; attitude {_att(r)})" for s, r in runs.items() if r.lost]
    lines += ["", f"`hoverfmu verify` of the fitted file ({WINGBEATS} wingbeats): " + (", ".join(good) or "nothing recovered")
              + ("; lost: " + "; ".join(bad) if bad else "") + "."]
    return "\n".join(lines)


def _att(r) -> str:
    from design.fly import attitude_recovery
    a = attitude_recovery(r.time, r.states)
    end = max(abs(math.degrees(float(r.states[s][-1]))) for s in ("phi", "theta", "psi"))
    return (f"back in {_ms(a.settle_time)} ms" if a.recovered else "not back") + f", {end:.2f}° at the end"


@lru_cache(maxsize=None)
def _verify_run(scenario: str):
    from design.verify import SCENARIOS, controller_reference, simulate_closed_loop
    ctrl = controller("fly")
    fmu, _ = doc_design.fly()
    return simulate_closed_loop(ctrl, fmu, controller_reference(ctrl), SCENARIOS[scenario], wingbeats=WINGBEATS,
                                name=scenario)


def values() -> dict[str, float]:
    """The values docs/campaign.md marks with <!-- check: campaign.KEY -->."""
    from design.campaign import SENSOR_NOISE, SETTLE_WINGBEATS, all_scenarios
    from .species import load_species
    unc = load_species(doc_design.SPECIES).uncertainty
    out = {"samples": SAMPLES, "seed": SEED, "wingbeats": WINGBEATS, "scenarios": len(all_scenarios()),
           "settle_wingbeats": SETTLE_WINGBEATS,
           "noise_x_mm": SENSOR_NOISE["x"] * 1e3, "noise_u_mm_s": SENSOR_NOISE["u"] * 1e3,
           "noise_phi_deg": math.degrees(SENSOR_NOISE["phi"]), "noise_p": SENSOR_NOISE["p"],
           "delay_low_ms": unc["sensing_delay"].low * 1e3, "delay_high_ms": unc["sensing_delay"].high * 1e3,
           "period_ms": doc_design.period() * 1e3, "pitch_latency_ms": (doc_design.DELAY + doc_design.period()) * 1e3,
           "delay_ms": doc_design.DELAY * 1e3}
    for name in ("wake_capture_gain", "wake_capture_time", "pitch_axis"):
        out[f"{name}_low"], out[f"{name}_high"] = unc[name].low, unc[name].high
    # everything drawn: each design's share of runs recovered, over all scenarios and over the
    # perturbations (the unsteady ones too), and its tumbles
    t = campaign(False).table
    for d, runs in t.groupby("design"):
        moved = runs[runs["group"].isin(("perturbation", "unsteady"))]
        out.update({f"drawn_{d}_percent": 100 * runs["recovered"].mean(), f"drawn_{d}_tumbled": int(runs["tumbled"].sum()),
                    f"drawn_{d}_perturbations_percent": 100 * moved["recovered"].mean()})
    # the linear check: how many of its drawn plants each design's linear loop leaves unstable
    out["linear_samples"] = LINEAR_SAMPLES
    for name, radii in linear_radii().items():
        out[f"linear_{name}_unstable"] = unstable(radii)
    from design.margins import summary
    for name, m in summary(list(linear_checks())).items():
        out.update({f"linear_{name}_{k}": v for k, v in m.items() if k.startswith("gain_margin")})
    return out


BLOCKS = {"campaign_results": results_block, "campaign_delay": delay_block, "campaign_fly": fly_block,
          "campaign_robust": robust_block, "campaign_linear": linear_block,
          "campaign_long": long_block}
