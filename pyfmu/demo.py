"""The main job: build, analyse and control the Drosophila hover, and write a report.

    hoverfmu demo [--out DIR]      -> DIR/report.md with its figures

Every step prints a progress line with its elapsed time (on a terminal also a live display,
``pyfmu.progress``); the whole run takes a few minutes on a two-core machine (most of it the
LMI syntheses and the closed-loop runs).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

from . import analysis, plots
from .plots import lost_reason
from .progress import bar, stage

# A computed value whose magnitude is below NOISE_RELATIVE times the scale of its quantity is
# the round-off of a zero (a symmetric trim's residual, offset or cross term) and is printed 0.
NOISE_RELATIVE = 1e-9


def _cell(value) -> str:
    """A Markdown table cell: a pipe inside it is escaped, so it cannot split the cell."""
    return str(value).replace("|", "\\|")


def _table(header, rows) -> str:
    """A GitHub-flavoured Markdown table; every row must have as many cells as the header."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        row = list(row)
        if len(row) != len(header):
            raise ValueError(f"table row {row} has {len(row)} cells, the header {len(header)}")
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join(lines)


def significant(value: float, scale: float, spec: str = ".3g") -> str:
    """value formatted with spec, or "0" if |value| < NOISE_RELATIVE * scale (scale > 0: the
    size of the quantity: g for an acceleration, 180 deg for an angle, the mean wingtip speed
    for a velocity); a value that rounds to zero is printed without a sign."""
    if abs(value) < NOISE_RELATIVE * scale:
        return "0"
    text = format(value, spec)
    return text[1:] if text[0] in "-+" and float(text) == 0 else text


def _scale(state: str, tip_speed: float) -> float:
    """The scale of a deviation in the report's units: 180 deg for angles, the mean wingtip
    speed [m/s] for velocities, the wing length's order (1 mm) for positions [mm]."""
    return 180.0 if state in ("phi", "theta", "psi") else tip_speed if state in ("u", "v", "w") else 1.0


def _eig(pair) -> str:
    re, im = pair
    return f"{re:.2f}" if abs(im) < 1e-12 else f"{re:.2f} ± {abs(im):.2f}i"


def _certificate(c: dict) -> str:
    """The key numbers of a design's certificate, in a line."""
    parts = [f"{c.get('closed_loop', 'spectral radius')} {c['value']:.4f}"] if "value" in c else []
    if "gamma" in c:
        parts.append(f"γ {c['gamma']:.3g}")
    if c.get("peak_command_over_ellipsoid") is not None and "guaranteed_bound" not in c:
        parts.append(f"peak command on the ellipsoid {c['peak_command_over_ellipsoid']:.3f}")
    if "remainder_plants" in c:        # robust on the maps (design.robust_maps)
        parts.append(f"decay {c['decay_rate']:g}/s proved at {c['constraint_points']} constraint points and "
                     f"{c['remainder_plants']} remainder plants of the declared uncertainty (worst contraction "
                     f"{c['remainder_max_contraction']:.4f} < ρ {c['required_radius']:.4f})")
    if "sample" in c:
        parts.append(f"±{c['uncertainty']:.0%} box: worst sampled radius {c['sample']['max_spectral_radius']:.4f}")
    if "guaranteed_bound_display" in c:
        parts.append("guaranteed " + ", ".join(f"{k} {v:.3g}" for k, v in c["guaranteed_bound_display"].items()))
    if "integral_states" in c and c["integral_states"]:
        parts.append("integral on " + ", ".join(c["integral_states"]))
    return "; ".join(parts)


def _settle(run, key=None) -> str:
    """The recovery time of the run (design.recovery: all three angles and velocities), or why it
    was lost, in words."""
    if run.lost:
        return "**lost**: " + run.lost
    t = run.recovery.settle_time
    return f"{t * 1e3:.0f}" + (" (c)" if run.metrics["clipped"] else "")


def _lost_sentence(groups) -> str:
    """In words: which design lost which scenario, and why ({design: [runs]} per table)."""
    lost = [f"{name} in {run.scenario} ({lost_reason(run)})" for runs_by_design in groups
            for name, runs in runs_by_design.items() for run in runs if lost_reason(run)]
    if not lost:
        return "No scenario was lost: every design recovered from every perturbation and held the fly under every disturbance."
    return ("**Lost** (design.recovery: a perturbed run that does not get back within the bands, or a run that "
            "tumbles, the tilt of its body axis past 90°, where an angle near ±180° is no deviation to settle or "
            "average): " + "; ".join(lost) + ".")


def _peak(run, state, ctrl, tip_speed) -> str:
    d = run.metrics["disturbed"][state]
    text = significant(d["peak"], _scale(state, tip_speed))
    shown = ctrl.certificate.get("guaranteed_bound_display", {})
    if state in shown:
        text += f" ≤ {shown[state]:.3g}" if d["peak"] <= shown[state] else f" **> {shown[state]:.3g}**"
    return text


def run_demo(out_dir: str | Path = "demo", species: str = "drosophila", say=print) -> Path:
    from design.hinf import hinf
    from design.hinfsyn import hinfsyn
    from design.lmi import lmi_pole_placement
    from design.lqr import POSITION, lqr
    from design.peak import peak_bound
    from design.plant import DiscretePlant
    from design.recovery import DEFAULT_WINGBEATS
    from design.robust_maps import on_declared_uncertainty
    from design.verify import (BOUND_SCENARIOS, DISTURBANCE_SCENARIOS, SCENARIOS, UNSTEADY_SCENARIOS, UNSTEADY_TERMS,
                               bound_signals, controller_reference, disturbance_signals, simulate_closed_loop)

    import sys
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    steps = 7
    stream = sys.stdout if say is print else sys.stderr

    def step(k, text):
        """One stage: its line, and on leaving it the elapsed time."""
        return stage(f"[{k}/{steps}] {text}", stream=stream)

    with step(1, "building the FMU and trimming the hover"):
        a = analysis.analysis(species)
        trim = analysis.trim_report(species)

    with step(2, "linear model and modes; the paper's Table 3"):
        modes = analysis.modes_report(species)
        rows = analysis.table3_rows(modes) if "paper" in modes["longitudinal"] else []
        plots.eigenvalue_map(modes, out / "eigenvalues.png")

    with step(3, "tethered experiments: flapping counter-torques and forces"):
        fct = analysis.fct_report(species)
        plots.fct_plot(fct, out / "fct.png")

    with step(4, "Floquet analysis of the flapping orbit"):
        flo = analysis.floquet_report(species)

    say(f"[5/{steps}] the unsteady aerodynamic terms measured: the disturbance bound; seven designs "
        "(one sample per wingbeat, 5 ms delay)")
    t5 = time.perf_counter()
    with stage("      unsteady terms", stream=stream):
        unst = analysis.unsteady_report(species)
    bound = unst["bound"]
    period = 1.0 / a.trim.inputs["frequency"]
    delay = 5e-3
    smp = analysis.sampled_report(species, period, delay)
    sampled = DiscretePlant.from_dict(smp, origin=f"sampled model of {species}")
    from design.lqr import DesignError
    # on the one-wingbeat map at the trim on the flapping orbit; robust on the family of maps over
    # the species' declared uncertainty (minutes)
    makers = {
        "lqr": lambda: lqr(sampled, period, delay=delay),
        "lqr_integral": lambda: lqr(sampled, period, delay=delay, integral=POSITION),
        "hinf": lambda: hinf(sampled, period, delay=delay, disturbance_bound=bound),
        "hinfsyn": lambda: hinfsyn(sampled, period, delay=delay, disturbance_bound=bound),
        "lmi": lambda: lmi_pole_placement(sampled, period, delay=delay, decay_rate=20.0),
        "robust": lambda: on_declared_uncertainty(species, nominal_delay=delay,
                                                  progress=lambda message: say("        " + message)),
        "peak": lambda: peak_bound(sampled, period, delay=delay, disturbance_bound=bound),
    }
    designs, infeasible = {}, {}
    for name, make in makers.items():
        try:
            with stage(f"      design {name}", stream=stream) as timing:
                ctrl = make()
        except DesignError as exc:      # said in the report (which constraint binds), and on
            infeasible[name] = str(exc)
            say(f"      {name}: not designed: {exc}")
            continue
        ctrl.species = species
        designs[name] = (ctrl, timing["elapsed"])
        ctrl.save(out / f"{name}.json")
    say(f"[5/{steps}] done: {time.perf_counter() - t5:.1f} s")

    say(f"[6/{steps}] closed loops on the flapping FMU: perturbations, the unsteady terms on, disturbances")
    t6 = time.perf_counter()
    wingbeats = DEFAULT_WINGBEATS
    results, unsteady_runs, bound_runs, disturbed = {}, {}, {}, {}
    for name, (ctrl, _) in designs.items():
        t_design = time.perf_counter()
        ref = controller_reference(ctrl)          # the file's own: the orbit at each design's trim
        runs, t0 = [], time.perf_counter()
        for scenario, perturbation in bar(SCENARIOS.items(), f"      {name}: perturbations", len(SCENARIOS), stream):
            runs.append(simulate_closed_loop(ctrl, a.fmu, ref, perturbation, wingbeats=wingbeats, name=scenario))
        results[name] = (runs, time.perf_counter() - t0)
        plots.closed_loop_plot(runs, out / f"closed_loop_{name}.png", title=f"{name} ({ctrl.design})")
        unsteady_runs[name] = [simulate_closed_loop(ctrl, a.fmu, ref, perturbation, wingbeats=wingbeats, name=scenario,
                                                    parameters=UNSTEADY_TERMS)
                               for scenario, perturbation in UNSTEADY_SCENARIOS.items()]
        cbound = ctrl.certificate.get("disturbance_bound") or bound
        bound_runs[name] = [simulate_closed_loop(ctrl, a.fmu, ref, {}, wingbeats=wingbeats, name=scenario,
                                                 disturbance=bound_signals(spec, cbound))
                            for scenario, spec in BOUND_SCENARIOS.items()]
        disturbed[name] = [simulate_closed_loop(ctrl, a.fmu, ref, {}, wingbeats=wingbeats, name=scenario,
                                                disturbance=disturbance_signals(a.fmu, spec))
                           for scenario, spec in DISTURBANCE_SCENARIOS.items()]
        say(f"      {name}: {len(SCENARIOS) + len(UNSTEADY_SCENARIOS) + len(BOUND_SCENARIOS) + len(DISTURBANCE_SCENARIOS)}"
            f" closed-loop runs in {time.perf_counter() - t_design:.1f} s")
    say(f"[6/{steps}] done: {time.perf_counter() - t6:.1f} s")

    say("      a small Monte Carlo campaign of each design on the declared uncertainty (design.campaign)")
    from design.campaign import demo_section
    campaign_text = demo_section([out / f"{name}.json" for name in designs], out / "campaign", samples=3,
                                 scenarios=["hover_from_trim", "pitch40", "roll30", "yaw30", "unsteady_hover",
                                            "bound_all_steps"])

    say(f"[7/{steps}] writing the report")
    g, R = a.species.gravity, a.species.wing_length
    tip_speed = 2 * trim["inputs"]["stroke_amplitude_left"] * R * trim["inputs"]["frequency"]   # U = 2 Phi R f
    text = [f"# {a.species.name}: hover flight dynamics and control", "",
            f"FMU `{a.fmu}`; species file `{a.species.path}`.", "",
            "## Trim", "",
            _table(["input", "value"], [(k, f"{v:g} Hz" if k == "frequency" else
                                         f"{significant(math.degrees(v), 180.0, '.3f')}°")
                                        for k, v in trim["inputs"].items()]), "",
            "Residual stroke-averaged accelerations: "
            + ", ".join(f"{k} {significant(v, g if k in ('du', 'dv', 'dw') else g / R, '.1e')}"
                        for k, v in trim["residuals"].items())
            + f" (m/s², rad/s²; 0: below {NOISE_RELATIVE:g} of g = {g:g} m/s² or of g / R = {g / R:.4g} rad/s², "
              "R the wing length).", ""]
    if rows:
        text += ["## Table 3 of Cheng & Deng (2010)", "",
                 "Eigenvalues [1/s]; the analytic model is the paper's (its simplifications), the FMU model "
                 "the stroke-averaged linearization of the flapping FMU.", "",
                 _table(["mode", "name", "paper", "analytic", "error", "FMU", "error"],
                        [(r["mode"], r["name"], _eig(r["paper"]), _eig(r["analytic"]),
                          f"{max(abs(r['analytic_error_real']), abs(r['analytic_error_imag'] or 0)):.1%}",
                          _eig(r["fmu"]), f"{max(abs(r['fmu_error_real']), abs(r['fmu_error_imag'] or 0)):.1%}")
                         for r in rows]), "", "![eigenvalues](eigenvalues.png)", ""]
    text += ["## Modes of the averaged model", ""]
    for plane in ("longitudinal", "lateral"):
        text += [_table([f"{plane} mode", "eigenvalue [1/s]", "per wingbeat", "time scale"],
                        [(m["name"], _eig(m["eigenvalue"]), _eig(m["nondimensional"]),
                          (f"period {m['period_s'] * 1e3:.0f} ms, " if m["period_s"] else "")
                          + (f"doubles in {m['doubling_time_s'] * 1e3:.1f} ms" if "doubling_time_s" in m
                             else f"halves in {m['half_time_s'] * 1e3:.1f} ms"))
                         for m in modes[plane]["fmu_modes"]]), ""]
    text += ["## Floquet analysis", "",
             f"Periodic orbit closed to {flo['closure']:.0e}; {flo['fmu_runs']} one-wingbeat FMU runs.", "",
             _table(["plane", "Floquet exponent [1/s]", "averaged eigenvalue [1/s]", "difference"],
                    [(plane, _eig(c["floquet_exponent"]), _eig(c["averaged_eigenvalue"]), f"{c['relative_difference']:.1%}")
                     for plane in ("longitudinal", "lateral") for c in flo[plane]["comparison"]
                     if c["floquet_exponent"][1] >= 0]), "",
             "The averaged model is first-order averaging. The lateral oscillation and slow subsidence differ "
             "more than the other modes: second-order averaging adds the rectified sideslip roll and yaw torques "
             "(products of the sideslip and roll-rate oscillations within the wingbeat with the flapping wing "
             "velocity), which first-order averaging drops and the Floquet exponents of the flapping FMU include "
             "(docs/analysis.md; not computed separately here).", "",
             "## The hover sampled once per wingbeat", "",
             "The controllers read the body once per wingbeat. The averaged trim is not quite a hover of the "
             "flapping model: the orbit there drifts at "
             f"{smp['averaged_trim_orbit_drift_m_s']['z'] * 1e3:+.2f} mm/s in z (z down). The trim on the "
             "flapping orbit (the body back where it started after each wingbeat; Newton on FMU runs, closure "
             f"{smp['trim_closure']:.0e}) asks for a stroke amplitude of "
             f"{math.degrees(smp['trim']['inputs']['stroke_amplitude_left']):.3f}° instead of "
             f"{math.degrees(smp['averaged_trim_inputs']['stroke_amplitude_left']):.3f}°. The one-wingbeat map "
             f"linearized there ({smp['fmu_runs']} FMU runs, the 5 ms delay and the command filter in it) is "
             "the design model of every design (of the robust one at each plant of its family): it has the coupling of the stroke amplitude into the "
             "pitch sampled at phase 0, which the averaged model has not (docs/design.md).", "",
             "## Flapping counter-torques and forces (tethered FMU)", "",
             _table(["axis", "FMU dM/dω [N m s]", "analytic (full)", "ratio"],
                    [(axis, f"{v['slope_N_m_s']:.3e}", f"{v['analytic_full_slope_N_m_s']:.3e}",
                      f"{v['slope_N_m_s'] / v['analytic_full_slope_N_m_s']:.3f}")
                     for axis, per_f in fct["axes"].items() for v in [per_f[str(fct["trim_frequency"])]]]),
             "", "![FCT](fct.png)", "",
             "## The unsteady aerodynamics, measured", "",
             "Rotational circulation, added mass and the wake-capture proxy of the FMU (off by default; "
             "docs/model.md) against the quasi-steady model: the largest stroke-averaged load difference over "
             f"{len(unst['envelope'])} points around trim (velocities, rates and controls moved one at a time), forces "
             "per weight and torques per weight x wing length. The largest row by row is the disturbance bound.", "",
             _table(["terms"] + [k.replace("dist_", "") for k in bound],
                    [(terms, *[f"{row['bound_over_reference'][k]:.4f}" for k in bound]) for terms, row in unst["terms"].items()]
                    + [("**bound**", *[f"**{unst['bound_over_reference'][k]:.4f}**" for k in bound])]), "",
             "Counter-torque slopes with all terms on, over the quasi-steady ones: "
             + "; ".join(f"{setup.replace('_', ' ')}: " + ", ".join(f"{k} {v:.3f}" for k, v in r[" + ".join(
                 ("rotational_circulation", "added_mass", "wake_capture"))].items())
                         for setup, r in unst["slope_over_quasi_steady"].items())
             + ". The paper found the quasi-steady pitch FCT of its robotic wing too small.", "",
             "## Control on the flapping FMU", "",
             f"Discrete designs at one sample per wingbeat ({period * 1e3:.3f} ms) with a 5 ms delay and the "
             "FMU's 1 ms command filter in the design model (docs/design.md): LQR (Bryson weights), LQR with "
             "integral action on position, H-infinity state feedback by LMI and H-infinity output feedback "
             "(hinfsyn's SB10AD, rates, attitude, velocity and position sensed with noise) against the "
             "disturbance bound measured above, LMI pole placement (every mode faster than 20/s, no saturation "
             "on an invariant ellipsoid holding 20° perturbations), robust stabilization over the family of "
             "one-wingbeat maps of the FMU over the species' declared uncertainty (the vertices of the parameter "
             "that moves the map most at delays over the declared sensing delay, the other parameters' ends, drawn "
             "plants and other sampling phases; a Lyapunov function per vertex and one of its own at every other "
             "plant; the decay rate halved until it holds), and the invariant ellipsoid of "
             "the peak-bounded disturbance with its guaranteed attitude and velocity bound. Every design is made "
             "on the hover sampled once per wingbeat (below); the robust one on the maps of many plants, which "
             "takes minutes (docs/design.md; `design robust --model averaged` is the older box of derivatives). The "
             "LMI designs (pole placement, robust, peak) hold their virtual commands within the control ranges "
             "they were designed for.", "",
             _table(["design", "certificate", "synthesis [s]", "verification speed [simulated s per wall-clock s]",
                     "file"],
                    [(name, _certificate(c.certificate), f"{t:.3f}",
                      f"{len(results[name][0]) * wingbeats * period / results[name][1]:.1f}", f"`{name}.json`")
                     for name, (c, t) in designs.items()]
                    + [(name, f"**not designed**: {why}", "", "", "") for name, why in infeasible.items()]), "",
             "Time to get and stay with all three angles within 2° and all three velocities within 0.02 m/s "
             "of the periodic orbit, without a tumble [ms] (design.recovery); (c): commands clipped at the "
             "kinematic limits on the way; **lost**: not recovered, and why.", "",
             _table(["scenario"] + list(designs),
                    [(scenario, *[_settle(runs[i], k) for runs, _ in results.values()])
                     for i, scenario in enumerate(SCENARIOS) for k in [next(iter(SCENARIOS[scenario]))]]), "",
             "Flies: 40° of pitch in 29 ± 8 ms (Whitehead et al. 2015), up to 100° of roll in 30 ± 7 ms "
             "(Beatus et al. 2015).", "",
             "### With the unsteady terms on", "",
             "The same controllers (designed on the quasi-steady model) flying the FMU with rotational "
             "circulation, added mass and the wake proxy on: hovering (the largest deviations, and the height "
             "gained from the wake's lift), and recovering 40° of pitch and 30° of roll [ms].", "",
             _table(["design", "hover: peak abs θ [°]", "hover: peak abs z [mm]", "hover: final z [mm]",
                     "pitch 40° [ms]", "roll 30° [ms]"],
                    [(name, f"{math.degrees(max(abs(runs[0].states['theta']))):.2f}",
                      f"{max(abs(runs[0].states['z'])) * 1e3:.2f}", f"{runs[0].states['z'][-1] * 1e3:+.2f}",
                      _settle(runs[1], "theta"), _settle(runs[2], "phi"))
                     for name, runs in unsteady_runs.items()]), "",
             "### Disturbances at the bound", "",
             "Each design's own disturbance bound (its certificate's, else the measured one) from t = 0: "
             + ", ".join(BOUND_SCENARIOS) + ". Peak deviations over the run [° and m/s]; for the peak design "
             "beside its guaranteed bound, which must hold (at the samples, on the linear model; here on the "
             "flapping FMU). A value below "
             f"{NOISE_RELATIVE:g} of its quantity's scale (180° for angles, the mean wingtip speed U = 2ΦRf = "
             f"{tip_speed:.3g} m/s for velocities) is the round-off of a deviation that is zero by symmetry and "
             "is printed 0.", "",
             _table(["design", "scenario", "φ", "θ", "ψ", "u", "v", "w", "clipped"],
                    [(name, run.scenario, *[_peak(run, s, designs[name][0], tip_speed)
                                            for s in ("phi", "theta", "psi", "u", "v", "w")],
                      ("yes" if run.metrics["clipped"] else "no") + (f", **lost**: {run.lost}" if run.lost else ""))
                     for name, runs in bound_runs.items() for run in runs]), "",
             "### Stress: 10% of the weight", "",
             "Torque steps of 10% of weight x wing length (ten times the measured torque bound), a 10 Hz yaw "
             "torque of that amplitude and a side force of 10% of the weight: peak attitude deviation / its "
             "mean over the last 10 periods [deg] (without integral action a constant torque leaves an "
             "offset):", "",
             _table(["scenario"] + list(designs),
                    [(scenario, *[", ".join(f"{s} {significant(runs[i].metrics['disturbed'][s]['peak'], 180, '.1f')} / "
                                            f"{significant(runs[i].metrics['disturbed'][s]['final_mean'], 180, '+.1f')}"
                                            for s in ("phi", "theta", "psi")) + (" (clipped)" if runs[i].metrics["clipped"] else "")
                                  + (f" **lost**: {runs[i].lost}" if runs[i].lost else "")
                                  for runs in disturbed.values()])
                     for i, scenario in enumerate(DISTURBANCE_SCENARIOS)]), "",
             _lost_sentence([{n: r for n, (r, _) in results.items()}, unsteady_runs, bound_runs, disturbed]), "",
             *[f"![closed loop, {name}](closed_loop_{name}.png)" for name in designs], "",
             "## Monte Carlo campaign (docs/campaign.md)", "", campaign_text,
             f"Run time {time.perf_counter() - t_start:.1f} s."]
    report = out / "report.md"
    report.write_text("\n".join(text) + "\n")
    say(f"wrote {report}")
    return report
