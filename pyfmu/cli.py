"""``hoverfmu``: a thin command line over the pyfmu API.

    hoverfmu build [--species S] [--out DIR] [--fmi 3] [--win64]   last line: path of the .fmu
    hoverfmu export CONTROLLER.json [--out DIR] [--fmi 3] [--win64] [--set NAME=VALUE ...]   last line: Controller.fmu
    hoverfmu simulate [--species S] [--wingbeats N] [--no-trim] [--set NAME=VALUE ...] [--inputs CSV] [--csv F] [--plot F]
    hoverfmu info [--species S | --fmu PATH]
    hoverfmu trim | derivatives | linearize | modes | floquet | fct  [--species S] [--json] [--plot F]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile

import numpy as np
from pathlib import Path

from design.campaign import SETTLE_WINGBEATS, TRIM_SCENARIO
from design.recovery import DEFAULT_WINGBEATS as RUN_WINGBEATS

from . import __version__, analysis, plots
from . import build as _build
from .progress import stage as _stage
from .cli_args import (Parser, damping_ratio, nonnegative_float, parse_typed, positive_float)
from .hover import TrimError
from .simulate import (BODY_STATES, SimulationError, model_description, plot_states, read_input_csv, simulate,
                       write_csv)
from .species import SpeciesError, load_species

SPECIES_HELP = "species: a name in models/ (drosophila, bumblebee, hawkmoth) or the path of a species .toml file"


def _fmu_for(args) -> Path:
    if getattr(args, "fmu", None):
        return Path(args.fmu)
    return _build.build_fmu(args.species, getattr(args, "out", None),
                            progress=lambda m: print(f"[build] {m}", file=sys.stderr))


def cmd_build(args) -> int:
    fmu = _build.build_fmu(args.species, args.out, force=args.force, fmi_version=args.fmi, win64=args.win64,
                           progress=lambda m: print(f"[build] {m}"))
    print(fmu)
    return 0


def _parse_assignments(items, fmu):
    md = model_description(fmu)
    kinds = {v.name: (v.causality, v.type) for v in md.modelVariables}
    inputs, initial, parameters = {}, {}, {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected NAME=VALUE")
        name, text = (s.strip() for s in item.split("=", 1))
        if name not in kinds:
            raise ValueError(f"--set: unknown variable '{name}'")
        causality, vtype = kinds[name]
        value = parse_typed(text, vtype, f"--set {name}")
        if causality == "input":
            inputs[name] = value
        elif name in BODY_STATES or name == "wing_phase":   # set through its *_start parameter
            initial[name] = value
        elif causality == "parameter":
            parameters[name] = value
        else:
            raise ValueError(f"--set: '{name}' ({causality}) cannot be set")
    return inputs, initial, parameters


def cmd_simulate(args) -> int:
    sp = load_species(args.species)
    fmu = _fmu_for(args)
    inputs, initial, parameters = _parse_assignments(args.set, fmu)
    if args.inputs:
        table = read_input_csv(args.inputs)
        known = [v.name for v in model_description(fmu).modelVariables if v.causality == "input"]
        unknown = [name for name in table if name not in known]
        if unknown:
            raise ValueError(f"{args.inputs}: column '{unknown[0]}' is not an FMU input (inputs: {', '.join(known)})")
        inputs.update(table)
    start = "the species' nominal kinematics, body at rest"
    if args.trim:
        from .simulate import trim_start
        trim_inputs, trim_states = trim_start(fmu, sp)
        # the trim is the start; --set and --inputs given on top of it win
        inputs = {**trim_inputs, **inputs}
        initial = {**trim_states, **initial}
        start = "the hover trim on the flapping orbit (--no-trim: nominal kinematics)"
    f = inputs.get("frequency", sp.frequency)
    f = f if isinstance(f, float) and f > 0 else sp.frequency  # a bad frequency is reported by the FMU itself
    stop = args.stop_time if args.stop_time is not None else args.wingbeats / f
    if args.output_interval is not None and args.output_interval > stop:
        raise ValueError(f"--output-interval {args.output_interval:g} s is longer than the run ({stop:g} s)")
    with _stage(f"{args.interface.upper()} simulation, {stop * f:.0f} wingbeats", enabled=stop * f > 200):
        res = simulate(fmu, stop, interface=args.interface, output_interval=args.output_interval,
                       inputs=inputs, initial=initial, parameters=parameters)
    print(f"# {sp.name}: {args.interface.upper()} simulation, {stop * 1e3:.3f} ms ({stop * f:.1f} wingbeats) "
          f"from {start}")
    print(f"# {'state':>6} {'start':>14} {'end':>14}  unit (angles in deg)")
    for name in BODY_STATES:
        a, b = res[name][0] + 0.0, res[name][-1] + 0.0
        if name in ("phi", "theta", "psi", "p", "q", "r"):
            a, b = math.degrees(a), math.degrees(b)
            unit = "deg" if name in ("phi", "theta", "psi") else "deg/s"
        else:
            unit = "m" if name in ("x", "y", "z") else "m/s"
        print(f"  {name:>6} {a:14.6g} {b:14.6g}  {unit}")
    if args.csv:
        print(f"wrote {write_csv(res, args.csv)} (SI units, angles in rad; units in the header)")
    if args.plot:
        print(f"wrote {plot_states(res, args.plot, title=f'{sp.name}, {args.interface.upper()}')}")
    return 0


def cmd_info(args) -> int:
    fmu = _fmu_for(args)
    md = model_description(fmu)
    print(f"# {fmu}\n# FMI {md.fmiVersion}, model {md.modelName}, GUID {md.guid}")
    rows = [(v.name, v.causality, v.unit or "", "" if v.start is None else str(v.start), v.description or "")
            for v in md.modelVariables]
    widths = [max(len(r[k]) for r in rows + [("name", "causality", "unit", "start", "")]) for k in range(4)]
    print(f"# {'name':<{widths[0]}} {'causality':<{widths[1]}} {'unit':<{widths[2]}} {'start':>{widths[3]}}  description")
    for name, causality, unit, start, description in rows:
        print(f"  {name:<{widths[0]}} {causality:<{widths[1]}} {unit:<{widths[2]}} {start:>{widths[3]}}  {description}")
    return 0


def _dump(obj, args) -> bool:
    if getattr(args, "json", False):
        print(json.dumps(obj, indent=2, default=float))
        return True
    return False


def cmd_trim(args) -> int:
    rep = analysis.trim_report(args.species)
    if _dump(rep, args):
        return 0
    print(f"# {rep['species']}: hover trim, solved for {', '.join(rep['solved_for'])}")
    for name, value in rep["inputs"].items():
        shown = f"{value:.6g} Hz" if name == "frequency" else f"{math.degrees(value):.4f} deg"
        print(f"  {name:<24} {shown}")
    print("# residual stroke-averaged accelerations:")
    for name, value in rep["residuals"].items():
        print(f"  {name:<4} {value:+.3e} {'m/s2' if name in ('du', 'dv', 'dw') else 'rad/s2'}")
    return 0


def cmd_derivatives(args) -> int:
    rep = analysis.derivatives_report(args.species)
    if _dump(rep, args):
        return 0
    print(f"# {rep['species']}: stroke-averaged stability derivatives at trim (FMU)")
    print(f"# {rep['units']}; non-dimensional: {rep['nondimensional_by']}")
    print(f"# {'derivative':<10} {'FMU':>12} {'analytic':>12} {'(full)':>12}   non-dimensional: {'FMU':>9} {'analytic':>9}")
    for name, row in rep["derivatives"].items():
        if "analytic" not in row:
            continue  # longitudinal-lateral cross terms: zero at the symmetric trim (in the JSON)
        a, af = row["analytic"], row["analytic_full"]
        print(f"  {name:<10} {row['fmu']:12.4e} {a:12.4e} {af:12.4e}                    "
              f"{row['fmu_nondimensional']:9.4f} {row['analytic_nondimensional']:9.4f}")
    print("# control derivatives (per rad, per Hz):")
    print(f"# {'input':<34}" + "".join(f"{k:>12}" for k in ("X", "Y", "Z", "L", "M", "N")))
    for name, row in rep["control_derivatives"].items():
        print(f"  {name:<34}" + "".join(f"{row[k]:12.3e}" for k in ("X", "Y", "Z", "L", "M", "N")))
    return 0


def cmd_linearize(args) -> int:
    rep = analysis.linearize_report(args.species)
    if _dump(rep, args):
        return 0
    import numpy as np
    np.set_printoptions(precision=4, linewidth=160, suppress=False)
    print(f"# {rep['species']}: linear hover model dx/dt = A x + B u + Bw d (SI units)")
    print("# states:", ", ".join(f"{s} [{u}]" for s, u in zip(rep["states"], rep["state_units"])))
    print("A =\n", np.array(rep["A"]))
    print("# inputs:", ", ".join(rep["inputs"]))
    print("B =\n", np.array(rep["B"]))
    print("# disturbances:", ", ".join(rep["disturbances"]))
    print("Bw =\n", np.array(rep["Bw"]))
    return 0


def cmd_modes(args) -> int:
    rep = analysis.modes_report(args.species)
    if _dump(rep, args):
        return 0
    f = rep["frequency"]
    print(f"# {rep['species']}: modes of the averaged linear model (FMU), f = {f:g} Hz")
    for plane in ("longitudinal", "lateral"):
        print(f"# {plane} ({', '.join(rep[plane]['states'])})")
        for m in rep[plane]["fmu_modes"]:
            re, im = m["eigenvalue"]
            extra = f"period {m['period_s'] * 1e3:.1f} ms, " if m["period_s"] else ""
            t2 = m.get("doubling_time_s") or m.get("half_time_s")
            extra += f"{'doubles' if 'doubling_time_s' in m else 'halves'} in {t2 * 1e3:.1f} ms"
            phases = ", ".join(f"{k} {v:+.0f}" for k, v in m["phase_deg"].items())
            print(f"  {m['name']:<24} {re:9.2f} {im:+9.2f}i 1/s  ({re / f:+.3f} {im / f:+.3f}i)  {extra}; phase deg: {phases}")
    for plane in ("longitudinal", "lateral"):
        for m in rep[plane].get("published", []):
            re, im = m["eigenvalue"]
            print(f"# published {plane} {m['name']}: {re:.2f} {im:+.2f}i 1/s ({m['status']})\n#   source: {m['source']}")
    if "paper" in rep["longitudinal"]:
        print(f"# {rep['longitudinal']['paper_source']} beside the analytic model (paper variant) and the FMU model")
        print("# eigenvalues in 1/s, relative errors of the real and imaginary parts against the paper")
        print(f"# {'mode':<4} {'name':<24} {'paper':>17} {'analytic':>17} {'err re':>7} {'err im':>7}"
              f" {'FMU':>17} {'err re':>7} {'err im':>7}")

        def cell(row, key):
            if key not in row:
                return f"{'-':>17} {'':>7} {'':>7}"
            re, im = row[key]
            ei = row[f"{key}_error_imag"]
            return f"{re:8.2f}{im:+8.2f}i {row[f'{key}_error_real']:+7.1%} " + (f"{ei:+7.1%}" if ei is not None else f"{'':>7}")

        for row in analysis.table3_rows(rep):
            p = row["paper"]
            print(f"  {row['mode']:<4} {row['name']:<24} {p[0]:8.2f}{p[1]:+8.2f}i {cell(row, 'analytic')} {cell(row, 'fmu')}")
    if args.plot:
        print(f"wrote {plots.eigenvalue_map(rep, args.plot)}")
    return 0


def cmd_floquet(args) -> int:
    rep = analysis.floquet_report(args.species)
    if _dump(rep, args):
        return 0
    print(f"# {rep['species']}: Floquet analysis of the flapping orbit (period {rep['period_s'] * 1e3:.3f} ms, "
          f"closure {rep['closure']:.1e}, {rep['fmu_runs']} one-wingbeat FMU runs)")
    print("# orbit at phase 0:", ", ".join(f"{k} {v:+.4g}" for k, v in rep["orbit_start"].items()))
    for plane in ("longitudinal", "lateral"):
        print(f"# {plane}: Floquet exponent ln(mu) f vs averaged eigenvalue [1/s]")
        for c in rep[plane]["comparison"]:
            fe, av = c["floquet_exponent"], c["averaged_eigenvalue"]
            print(f"  {fe[0]:9.2f}{fe[1]:+9.2f}i   {av[0]:9.2f}{av[1]:+9.2f}i   differ {c['relative_difference']:6.1%}"
                  f"  (|lambda|/f = {c['eigenvalue_over_frequency']:.3f})")
    print(FLOQUET_LATERAL_NOTE)
    return 0


# why the slow lateral modes of the flapping orbit and of the averaged model differ (docs/analysis.md)
FLOQUET_LATERAL_NOTE = (
    "# The averaged model is first-order averaging. The lateral oscillation and slow subsidence differ more than\n"
    "# the longitudinal modes: second-order averaging (terms of order (|lambda|/f)^2 and of the within-wingbeat\n"
    "# oscillation) adds the rectified sideslip roll and yaw torques -- products of the sideslip and roll-rate\n"
    "# oscillations within the wingbeat with the flapping wing velocity -- which first-order averaging drops; the\n"
    "# Floquet exponents, from the flapping FMU itself, include them (not computed separately here).")


def cmd_sampled(args) -> int:
    rep = analysis.sampled_report(args.species, args.sample_time, args.delay)
    if _dump(rep, args):
        return 0
    print(f"# {rep['species']}: the hover sampled once per wingbeat (T = {rep['sample_time'] * 1e3:.4f} ms, delay "
          f"{rep['delay'] * 1e3:.2f} ms: the command of {rep['whole_periods']} samples ago holds for the first "
          f"{rep['split'] * 1e3:.4f} ms of each period)")
    print(f"# trim on the flapping orbit (Newton, {rep['newton_iterations']} iterations, closure {rep['trim_closure']:.1e}) "
          "beside the averaged trim:")
    for name in ("stroke_amplitude_left", "stroke_offset_left"):
        print(f"  {name:<24} {math.degrees(rep['trim']['inputs'][name]):10.4f} deg   averaged "
              f"{math.degrees(rep['averaged_trim_inputs'][name]):10.4f} deg")
    print("# orbit at phase 0:", ", ".join(f"{k} {v:+.4g}" for k, v in rep["trim"]["states"].items() if v))
    drift = rep["averaged_trim_orbit_drift_m_s"]
    print(f"# the orbit at the averaged trim drifts at x {drift['x']:+.3e}, z {drift['z']:+.3e} m/s (z down)")
    print(f"# one-wingbeat map ({rep['fmu_runs']} FMU runs): exponents ln(mu)/T [1/s]:")
    for re_, im in rep["exponents"]:
        if abs(re_) > 1e-6 or abs(im) > 1e-6:
            print(f"  {re_:10.3f} {im:+10.3f}i")
    return 0


def cmd_fct(args) -> int:
    rep = analysis.fct_report(args.species)
    if _dump(rep, args):
        return 0
    print(f"# {rep['species']}: tethered flapping counter-torque slopes dM/domega [N m s]: FMU, analytic (paper / full)")
    for axis, per_f in rep["axes"].items():
        for f, v in per_f.items():
            a, af = v["analytic_slope_N_m_s"], v["analytic_full_slope_N_m_s"]
            print(f"  {axis:<6} {float(f):6.0f} Hz  FMU {v['slope_N_m_s']:.4e}  analytic {a:.4e} / {af:.4e}"
                  f"  (FMU/analytic full {v['slope_N_m_s'] / af:.3f})")
    print("# tethered translation: force and torque slopes [N/(m/s), N m/(m/s)]: FMU (analytic, full variant)")
    for axis, tr in rep["translation"].items():
        print(f"  {axis:<9}" + "".join(f"  d{k} {v:+.3e} ({tr['analytic_slopes'][k]:+.3e})"
                                       for k, v in tr["slopes"].items() if abs(v) > 1e-14 or tr['analytic_slopes'][k]))
    if args.plot:
        print(f"wrote {plots.fct_plot(rep, args.plot)}")
    return 0


def cmd_unsteady(args) -> int:
    rep = analysis.unsteady_report(args.species)
    if getattr(args, "wide", False):
        rep = {**rep, "wide": analysis.wide_bound_report(args.species), "split": analysis.unsteady_split_report(args.species)}
    if _dump(rep, args):
        return 0
    print(f"# {rep['species']}: unsteady terms minus quasi-steady, largest stroke-averaged difference over "
          f"{len(rep['envelope'])} envelope points (forces / weight, torques / (weight x wing length))")
    names = list(rep["bound"])
    print(f"  {'terms':<52}" + "".join(f"{n.replace('dist_', ''):>10}" for n in names))
    for terms, row in rep["terms"].items():
        print(f"  {terms:<52}" + "".join(f"{row['bound_over_reference'][n]:10.4f}" for n in names))
    print(f"  {'bound (largest of the above)':<52}" + "".join(f"{rep['bound_over_reference'][n]:10.4f}" for n in names))
    if "wide" in rep:
        w = rep["wide"]
        print(f"  {'all terms, wide envelope, gains over their ranges':<52}"
              + "".join(f"{w['bound_over_reference'][n]:10.4f}" for n in names))
        print(f"#   wide: {w['envelope_points']} points (rates up to "
              + ", ".join(f"{k} {v:g}" for k, v in w["rates_rad_s"].items()) + f" rad/s) x {w['gain_sets']} gain sets "
              "(the nominal gains and the corners of the ranges of " + ", ".join(w["gain_ranges"]) + ")")
        sp = rep["split"]
        for key, label in (("bias_largest", "  of it: the trim bias (largest over the gain sets)"),
                           ("remainder_bound", "  of it: remainder beyond bias + derivative change"),
                           ("additive_bound", "  additive (bias + remainder): design --bound wide")):
            print(f"  {label:<52}" + "".join(f"{sp[key + '_over_reference'][n]:10.4f}" for n in names))
        print(f"#   the rest is proportional to the state: the derivative change at trim (central differences at "
              f"{sp['derivative_points']} points per gain set), parametric uncertainty; its largest relative change "
              "over the gain sets:")
        print("    " + ", ".join(f"{k} {v:+.0%}" for k, v in sp["largest_relative_derivative_change"].items()))
        print("#   design --bound narrow (default) takes the bound of the first table; --bound wide the additive part, "
              "with the closed loop checked on the plants with the derivative change")
    for setup, label in (("body", "the free body (hinges above the CG)"),
                         ("robotic_wing", "the paper's robotic wing (stroke plane turning about the wing root)")):
        print(f"# counter-torque slopes at trim against the quasi-steady model (ratio), {label}")
        for model, ratios in rep["slope_over_quasi_steady"][setup].items():
            print(f"  {model:<52}" + "".join(f"  {k} {v:6.3f}" for k, v in ratios.items()))
        print("#   the paper: quasi-steady underestimates the pitch FCT; with all terms on, the pitch FCT here is "
              + ("larger" if rep["pitch_fct_larger_with_unsteady_terms"][setup] else "NOT larger (docs/design.md)"))
    return 0


def cmd_sensitivity(args) -> int:
    rep = analysis.sensitivity_report(args.species)
    if _dump(rep, args):
        return 0
    modes = list(rep["eigenvalues"])
    print(f"# {rep['species']}: eigenvalue change [1/s] for a change of one species value by the step shown")
    print(f"# estimates in the species file: {', '.join(rep['estimated'])}")
    for mode in modes:
        re, im = rep["eigenvalues"][mode]
        print(f"# {mode}: {re:.2f} {im:+.2f}i")
        for name, row in rep["sensitivity"].items():
            d = row["delta_eigenvalue"].get(mode)
            if d:
                print(f"    {name:<18} {row['value']:10.4g} +- {row['step']:<10.3g} -> {d[0]:+8.2f} {d[1]:+8.2f}i")
    return 0


def _robust_maps_claims(cert, blocks) -> list[str]:
    """The PROVED and MEASURED lines of the robust design on the maps."""
    limits = (f"; peak command over the invariant ellipsoid {cert['peak_command_over_ellipsoid']:.3f} of its range"
              if cert["input_limits"] else "")
    worst = (f"worst contraction {cert['vertex_max_contraction']:.4f}, worst spectral radius "
             f"{cert['vertex_max_spectral_radius']:.4f}, LMI margin {cert['lmi_min_eigenvalue']:.2e}")
    lowered = "".join(f"; {d['decay_rate']:.3g}/s refused: block {d['block']}, {d['outcome']}"
                      for d in cert.get("decay_rates_refused") or [])
    added = "; ".join(f"{len(b['added_remainder_plants'])} remainder plants added to block "
                      f"({', '.join(s for s in b['states'] if '[' not in s and not s.startswith('lag_'))})"
                      for b in cert["blocks"] if b.get("added_remainder_plants"))
    if cert.get("lyapunov") == "vertex":
        return [f"# PROVED (LMIs, checked on the numbers): decay rate {cert['decay_rate']:g}/s (|z| < "
                f"{cert['required_radius']:.4f}) on the convex hull of each block's constraint maps ({cert['vertices']} "
                f"vertices{'; ' + added if added else ''}), each "
                f"plant of it with a Lyapunov function of its own (one per map, a common slack): {worst}" + limits
                + lowered,
                f"# PROVED at each plant alone: the other remainder plants (of {cert['remainder_plants']}) decay at the rate in "
                "a Lyapunov ellipsoid of their own (the gain fixed), within the input limits"
                + (f" (worst contraction {cert['remainder_max_contraction']:.4f})"
                   if cert.get("remainder_max_contraction") is not None else ""),
                f"# MEASURED, not proved: distance of the remainder plants to the polytope (scaled, per block) {blocks}"]
    return [f"# PROVED (LMIs, checked on the numbers): decay rate {cert['decay_rate']:g}/s (|z| < "
            f"{cert['required_radius']:.4f}) with one Lyapunov function on the convex hull of the "
            f"{cert['vertices']} vertex" + (f" and {cert['remainder_plants']} remainder" if cert["remainder_as"] ==
                                            "points" else "") + " maps"
            + ("" if cert["remainder_as"] == "points" else " enlarged by the remainder ball") + ": " + worst + limits
            + lowered,
            f"# MEASURED, not proved: distance of the remainder plants to the polytope (scaled, per block) {blocks}"
            + (f"; worst contraction at them {cert['remainder_max_contraction']:.4f}"
               if cert.get("remainder_max_contraction") is not None else "; no remainder plants")]


def _robust_lines(cert) -> list[str]:
    if "vertices" in cert and "family" in cert:       # the polytope of one-wingbeat maps
        fam = cert["family"]
        delays = ", ".join(f"{d * 1e3:.2f}" for d in fam["delay_nodes_s"])
        blocks = "; ".join(f"{' '.join(s for s in b['states'] if '[' not in s and not s.startswith('lag_'))}: "
                           f"{b['remainder_delta']:.3g}" for b in cert["blocks"])
        return [f"# design model: {cert['vertices']} one-wingbeat maps of the FMU: the vertices of "
                f"{', '.join(fam['dominant']) or 'no parameter'} (the parameters that move the map most, measured) "
                f"at the delays {delays} ms; {cert['remainder_plants']} further plants (the other parameters' ends, "
                "drawn plants, the nominal plant at other sampling phases) "
                + ("checked, each in a Lyapunov ellipsoid of its own or added to the block's maps"
                   if cert["remainder_as"] == "points" else "as the norm-bounded remainder"),
                "# ranking (spectral norm of the scaled map's change over each range): " + ", ".join(
                    f"{r['name']} {r['effect']:.3g}" for r in fam["ranking"]),
                *_robust_maps_claims(cert, blocks),
                "# SAMPLED only: large perturbations, saturation, the trim offsets between plants, the rest of the "
                "declared box -- `hoverfmu campaign`"]
    s = cert["sample"]
    return [f"# +-{cert['uncertainty']:.0%} on {', '.join(cert['groups'])}: one Lyapunov function at "
            f"{cert['constraint_points']} constraint points (vertices, centre, face centres of each block's box)",
            f"# decay rate {cert['decay_rate']:g}/s (radius below {cert['required_radius']:.4f}): nominal spectral radius "
            f"{cert['value']:.4f}, worst at the constraint points {cert['constraint_points_max_spectral_radius']:.4f}, "
            f"LMI margin {cert['lmi_min_eigenvalue']:.2e}",
            f"# random sample of {s['points']} in the box: worst spectral radius {s['max_spectral_radius']:.4f}, "
            f"worst Lyapunov contraction {s['max_contraction']:.4f}"
            + (f"; peak command over the invariant ellipsoid {cert['peak_command_over_ellipsoid']:.3f} of its range"
               if cert["input_limits"] else "")]


def _peak_lines(cert) -> list[str]:
    g, u = cert["guaranteed_bound_display"], cert["display_units"]
    return [f"# closed loop spectral radius {cert['value']:.4f}; peak command over the invariant ellipsoid "
            f"{cert['peak_command_over_ellipsoid']:.3f} of its range",
            "# guaranteed peak (every disturbance channel within its bound, held over each period; on the design "
            "model, at the samples):",
            "  " + "  ".join(f"{k} {v:.4g} {u[k]}" for k, v in g.items()),
            "# exact worst case over that bound (l1 norm) / guaranteed:",
            "  " + "  ".join(f"{k} {v:.3f}" for k, v in cert["worst_case_over_bound"].items())]


def cmd_design(args) -> int:
    from design.hinf import DEFAULT_EFFORT as HINF_EFFORT, hinf
    from design.lqr import DEFAULT_EFFORT as LQR_EFFORT, lqr
    from design.plant import DiscretePlant, Plant
    rep = analysis.linearize_report(args.species)
    plant = Plant.from_dict(rep, origin=f"linear model of {args.species}")
    f = rep["trim"]["inputs"]["frequency"]
    ts = None if args.continuous else (args.sample_time or 1.0 / f)
    if args.integral and args.method != "lqr":
        raise ValueError(f"--integral is for lqr, not {args.method}")
    if args.integral_time is not None and not args.integral:
        raise ValueError("--integral-time: give --integral STATES too")
    if ts is None and args.method != "lqr":
        raise ValueError(f"{args.method}: the delivered design is discrete; drop --continuous")
    # every design on the one-wingbeat maps by default, robust on the family of maps over the declared
    # box (about six minutes for Drosophila; docs/design.md, "Robust design over the declared uncertainty")
    model = args.model or ("averaged" if ts is None else "sampled")
    decay_rate = args.decay_rate
    if decay_rate is None and not (args.method == "robust" and model == "sampled"):
        decay_rate = 20.0       # robust on the maps: the largest its vertices hold (bisection)
    if model == "sampled" and ts is None:
        raise ValueError("--model sampled: a continuous design needs the continuous averaged model (--model averaged)")
    maps_options = {"--dominant": args.dominant, "--delay-range": args.delay_range,
                     "--remainder-samples": args.remainder_samples, "--remainder": args.remainder,
                     "--seed": args.seed, "--no-input-limits": args.no_input_limits or None,
                     "--lyapunov": args.lyapunov,
                     "--peak": args.peak, "--peak-weight": args.peak_weight, "--angle-limit": args.angle_limit,
                     "--warm-start": args.warm_start, "--phases": args.phases}
    given = [name for name, value in maps_options.items() if value is not None]
    on_maps = args.method == "robust" and model == "sampled"
    if args.bound != "narrow" and (args.method not in ("hinf", "hinfsyn", "peak", "robust") or args.disturbance_fraction
                                 or on_maps or (args.method == "robust" and args.bound != "wide")):
        raise ValueError(f"--bound {args.bound}: for hinf, hinfsyn and peak with the measured bound (not with "
                         "--disturbance-fraction), and for robust on the averaged box (the unsteady terms' derivative "
                         "change as vertices; the maps' family has the terms and their gains already)")
    # lqr --delay-range: one gain over the maps at the delay nodes and the declared parameters
    over_delays = args.method == "lqr" and args.delay_range is not None
    if over_delays:
        wrong = [n for n in given if n not in ("--delay-range", "--dominant", "--remainder-samples", "--seed",
                                               "--peak", "--peak-weight", "--angle-limit", "--warm-start",
                                               "--phases")]
        if wrong or args.continuous or model != "sampled" or args.sample_time:
            raise ValueError("lqr --delay-range: on the one-wingbeat maps only (no --continuous, --model averaged, "
                             f"--sample-time{', ' + ', '.join(wrong) if wrong else ''})")
    elif given and not on_maps:
        raise ValueError(f"{', '.join(given)}: options of the robust design on the maps (design robust --model sampled) "
                         "or of lqr --delay-range")
    lqr_only = [n for n in given if n in ("--peak", "--peak-weight", "--angle-limit", "--warm-start")]
    if on_maps and lqr_only:
        raise ValueError(f"{', '.join(lqr_only)}: options of lqr --delay-range, not of the robust design on the maps")
    if on_maps:
        from design.robust_maps import MAPS_DOMINANT, MAPS_REMAINDER_SAMPLES, on_declared_uncertainty
        if args.sample_time and abs(args.sample_time - 1.0 / f) > 1e-9 / f:
            raise ValueError("robust: the maps of the family are one wingbeat long; drop --sample-time")
        print(f"robust on the maps of {args.species}'s declared uncertainty (minutes; --model averaged for the box "
              "of derivatives)", file=sys.stderr, flush=True)
        ctrl = on_declared_uncertainty(
            args.species, delay_range=args.delay_range, nominal_delay=args.delay,
            dominant=MAPS_DOMINANT if args.dominant is None else args.dominant,
            remainder_samples=MAPS_REMAINDER_SAMPLES if args.remainder_samples is None else args.remainder_samples,
            seed=args.seed or 0, phases=args.phases, decay_rate=decay_rate, input_limits=not args.no_input_limits,
            remainder_as=args.remainder or "points", lyapunov=args.lyapunov or "vertex",
            progress=lambda message: print("  " + message, file=sys.stderr, flush=True))
    elif model == "sampled":
        plant = DiscretePlant.from_dict(analysis.sampled_report(args.species, ts, args.delay),
                                        origin=f"sampled model of {args.species}")
    if on_maps:
        pass                    # designed above, on the family of maps
    elif over_delays:
        from design import lqr_delays as LD
        from design.controller import load_controller
        from design.lqr import DEFAULT_INTEGRAL_TIME, INTEGRAL_SETS
        integral = ()
        if args.integral:
            integral = INTEGRAL_SETS.get(args.integral) or tuple(s.strip() for s in args.integral.split(","))
        ctrl = LD.over_declared_uncertainty(
            args.species, tuple(args.delay_range), delay=args.delay,
            dominant=LD.DEFAULT_DOMINANT if args.dominant is None else args.dominant,
            remainder_samples=LD.DEFAULT_REMAINDER_SAMPLES if args.remainder_samples is None else args.remainder_samples,
            seed=LD.DEFAULT_SEED if args.seed is None else args.seed,
            effort=LD.DEFAULT_RANGE_EFFORT if args.effort is None else args.effort, integral=integral,
            integral_time=DEFAULT_INTEGRAL_TIME if args.integral_time is None else args.integral_time,
            decay_rate=LD.DEFAULT_RANGE_DECAY_RATE if args.decay_rate is None else args.decay_rate,
            peak=() if args.peak is None else (tuple(args.peak) or LD.DEFAULT_PEAK_SCENARIOS),
            peak_weight=LD.DEFAULT_PEAK_WEIGHT if args.peak_weight is None else args.peak_weight,
            angle_limit=LD.DEFAULT_ANGLE_LIMIT if args.angle_limit is None else math.radians(args.angle_limit),
            start_gain=None if args.warm_start is None else load_controller(args.warm_start),
            phases=LD.DEFAULT_PHASES if args.phases is None else tuple(args.phases))
    elif args.method == "lqr":
        from design.lqr import DEFAULT_INTEGRAL_TIME, INTEGRAL_SETS
        integral = ()
        if args.integral:
            integral = INTEGRAL_SETS.get(args.integral) or tuple(s.strip() for s in args.integral.split(","))
        ctrl = lqr(plant, ts, delay=0.0 if args.continuous else args.delay,
                   effort=LQR_EFFORT if args.effort is None else args.effort, integral=integral,
                   integral_time=DEFAULT_INTEGRAL_TIME if args.integral_time is None else args.integral_time)
    elif args.method == "hinfsyn":
        from design.hinfsyn import DEFAULT_EFFORT as HINFSYN_EFFORT, hinfsyn
        ctrl = hinfsyn(plant, ts, delay=args.delay,
                       disturbance_bound=analysis.disturbance_bound(args.species, args.disturbance_fraction, args.bound),
                       effort=HINFSYN_EFFORT if args.effort is None else args.effort)
    elif args.method == "robust":
        from design.robust import robust_pole_placement
        extra = {}
        if args.bound == "wide":       # the unsteady terms' measured derivative change as vertices
            changes = []
            for c, q in zip(analysis.derivative_changes(args.species), analysis.perturbed_averaged_plants(args.species)):
                dA, dB = q.A - plant.A, q.B - plant.B
                # gain sets that give the same change (the wake's timing without wake gain) count once
                if not any(np.allclose(dA, a, rtol=1e-9, atol=0) and np.allclose(dB, b, rtol=1e-9, atol=0)
                           for _, a, b in changes):
                    changes.append((str(c["gains"]), dA, dB))
            extra["changes"] = changes
        ctrl = robust_pole_placement(plant, ts, delay=args.delay, decay_rate=decay_rate,
                                     uncertainty=args.uncertainty, input_limits=args.input_limits, **extra)
    elif args.method == "peak":
        from design.peak import peak_bound
        ctrl = peak_bound(plant, ts, delay=args.delay,
                          disturbance_bound=analysis.disturbance_bound(args.species, args.disturbance_fraction, args.bound))
    elif args.method == "lmi":
        from design.lmi import lmi_pole_placement
        ctrl = lmi_pole_placement(plant, ts, delay=args.delay, decay_rate=decay_rate,
                                  damping_ratio=args.damping_ratio)
    else:
        bound = analysis.disturbance_bound(args.species, args.disturbance_fraction, args.bound)
        ctrl = hinf(plant, ts, delay=args.delay, disturbance_bound=bound,
                    effort=HINF_EFFORT if args.effort is None else args.effort)
    ctrl.species = args.species
    if args.method in ("hinf", "hinfsyn", "peak"):
        ctrl.certificate["bound"] = "fraction" if args.disturbance_fraction else args.bound
        if args.bound != "narrow" and ts is not None:
            # the multiplicative part, checked: the closed loop on the plants with the unsteady
            # terms' measured derivative change (FMU maps on the sampled model)
            from design.unsteady_check import unsteady_stability
            if model == "sampled":
                pairs = analysis.unsteady_maps(args.species, ts, args.delay)
                what = "the FMU's one-wingbeat maps with the unsteady terms on"
            else:
                pairs = list(zip([c["gains"] for c in analysis.derivative_changes(args.species)],
                                 analysis.perturbed_averaged_plants(args.species)))
                what = "the averaged plant with the unsteady terms' measured derivative change"
            ctrl.certificate["unsteady_multiplicative"] = unsteady_stability(
                ctrl, [p for _, p in pairs], [g for g, _ in pairs], what)
    if model == "averaged":
        # its trim is the averaged equilibrium: it flies against the orbit at that trim (phase 0)
        from design.verify import with_orbit_reference
        a = analysis.analysis(args.species)
        with_orbit_reference(ctrl, a.fmu, a.species.wing_length)
    if args.anti_windup:
        from design.antiwindup import with_anti_windup
        from design.controller import StateFeedback
        if not isinstance(ctrl, StateFeedback) or not ctrl.n_internal:
            raise ValueError("--anti-windup: for a state-feedback design with internal states (a discrete lqr)")
        with_anti_windup(ctrl)
    out = ctrl.to_dict()
    if args.out:
        ctrl.save(args.out)
    if _dump(out, args):
        return 0
    cert = out["certificate"]
    print(f"# {rep['species']}: {args.method} ({'continuous' if ts is None else f'discrete, T = {ts * 1e3:.3f} ms, delay {ctrl.delay * 1e3:.2f} ms'})")
    if cert.get("design_model"):
        print(f"# design model: {cert['design_model']}")
    if out.get("virtual_limits"):
        print("# virtual commands held within +-" + ", ".join(
            f"{v} {math.degrees(lim):.0f} deg" for v, lim in zip(out["virtual_inputs"], out["virtual_limits"])))
    if cert.get("bound") in ("narrow", "wide", "wide-total"):
        print(f"# disturbance bound: {cert['bound']} (`hoverfmu unsteady --wide`)")
    um = cert.get("unsteady_multiplicative")
    if um:
        print(f"# the unsteady terms' derivative change: closed loop on {um['plants']} plants ({um['what']}; the "
              f"nominal gains and the corners of their ranges): spectral radius up to {um['max_spectral_radius']:.4f}"
              f" ({'stable on all' if um['stable'] else 'UNSTABLE on some'}; checked there, not proved between them)")
    if args.method in ("robust", "peak"):
        print("\n".join(_robust_lines(cert) if args.method == "robust" else _peak_lines(cert)))
        if args.out:
            print(f"wrote {args.out}")
        return 0
    if "node_delays_s" in cert:          # lqr --delay-range (design.lqr_delays)
        maps = cert.get("maps") or {}
        fam = maps.get("family")
        print(f"# one gain over {len(cert['node_delays_s'])} maps (the nominal plant at "
              f"{', '.join(f'{d * 1e3:.1f}' for d in maps.get('nominal_delay_nodes_s', []))} ms"
              + (f"; {fam['vertices']} vertices of {', '.join(fam['dominant'])} at the delay nodes and "
                 f"{fam['drawn_plants']} drawn plants (seed {fam['seed']})" if fam else "")
              + (f"; the nominal plant at sampling phases {', '.join(f'{x:g}' for x in maps['phase_maps']['phases'])} "
                 f"at {', '.join(f'{d * 1e3:.2f}' for d in maps['phase_maps']['node_delays_s'])} ms"
                 if maps.get("phase_maps") else "") + ")")
        print(f"# closed loop spectral radius {cert['value']:.4f} at the maps (worst), "
              f"{max(cert['check_spectral_radius'], default=float('nan')):.4f} at {len(cert['check_delays_s'])} check "
              f"maps; internal delay {cert['internal_delay_s'] * 1e3:.2f} ms; cost {cert['start_cost']:.4g} -> "
              f"{cert['cost']:.4g} (started from "
              + (f"the LQR with effort {cert['start_effort']:g})" if not isinstance(cert['start_effort'], str)
                 else "the warm start)"))
        pp = cert.get("peak_penalty")
        if pp:
            print(f"# peak penalty {pp['penalty']:.4g} (weight {pp['weight']:g}, angles beyond {pp['angle_limit_deg']:g} deg, "
                  f"{pp['horizon_periods']} periods); on the node maps, linear: "
                  + "; ".join(f"{k} peak angle {v['peak_angle_deg']:.0f} deg, inputs {v['peak_input_fraction_of_margin']:.2f} of margin"
                              for k, v in pp["scenarios"].items()))
        if args.out:
            print(f"wrote {args.out}")
        return 0
    print(f"# closed loop {cert['closed_loop']} {cert['value']:.4f}"
          + (f", Riccati residual {cert['riccati_residual']:.1e}" if "riccati_residual" in cert else
             f", gamma {cert['gamma']:.4g} (optimal {cert['gamma_optimal']:.4g}, achieved {cert['achieved_hinf_norm']:.4g}), "
             f"controller order {cert['controller_order']}, its own spectral radius "
             f"{cert['controller_spectral_radius']:.4f} ({'stable' if cert['controller_stable'] else 'unstable'}; "
             f"anti-windup: {cert['anti_windup_spectral_radius']:.4f} under saturation), measures {', '.join(out['states'])}"
             if "controller_order" in cert else
             f", gamma {cert['gamma']:.4g} (optimal {cert['gamma_optimal']:.4g}, achieved {cert['achieved_hinf_norm']:.4g}), "
             f"LMI margin {cert['lmi_min_eigenvalue']:.2e}, synthesis {cert['synthesis_time_s']:.1f} s"
             if "gamma" in cert else
             f" (required below {cert['required_radius']:.4f}), peak command over the invariant ellipsoid "
             f"{cert['peak_command_over_ellipsoid']:.3f} of its range"))
    if args.out:
        print(f"wrote {args.out}")
    return 0


def _disturbed_row(name: str, run) -> str:
    d = run.metrics["disturbed"]
    cells = [f" {k} {d[k]['peak']:5.3g}|{d[k]['final_mean']:+.3g}" for k in ("phi", "theta", "psi", "u", "v", "w")]
    cells += [f" {k} {d[k]['peak'] * 1e3:5.3g}|{d[k]['final_mean'] * 1e3:+.3g}" for k in ("x", "y", "z") if k in d]
    return (f"  {name:<24}" + "".join(cells) + f"  clipped {run.metrics['clipped']}"
            + (f"  LOST: {run.lost}" if run.lost else ""))


MASTER_CHOICES = ("fmpy", "ssp", "container", "libcosim")     # design.closedloop.MASTERS
MASTER_TEXT = {"fmpy": "fmpy (the project's loop)", "ssp": "ssp (ClosedLoop.ssp in fmpy.ssp, Controller.fmu)",
               "container": "container (ClosedLoop.fmu in FMPy)", "libcosim": "libcosim (ClosedLoop.ssp, libcosimpy)"}


def cmd_verify(args) -> int:
    """Exit status 0 when every scenario is held, 1 when any is lost (said in words, flagged in
    its row and summed up in the last line), 2 on an error."""
    from design.controller import load_controller
    from design.verify import (BOUND_SCENARIOS, DISTURBANCE_SCENARIOS, SCENARIOS, UNSTEADY_SCENARIOS, UNSTEADY_TERMS,
                               bound_signals, controller_reference, disturbance_signals, simulate_closed_loop)
    from design.closedloop import ClosedLoopError, export_closed_loop, fly
    if args.wingbeats < 1:
        raise ValueError(f"--wingbeats {args.wingbeats}: the run needs at least one controller period")
    ctrl = load_controller(args.controller)
    species = ctrl.species or args.species
    a = analysis.analysis(species)
    ref = controller_reference(ctrl)
    master = args.master
    if master == "libcosim":
        try:
            import libcosimpy  # noqa: F401
        except ImportError:
            raise ValueError("--master libcosim: libcosimpy is not installed (pip install libcosimpy)") from None
    tmp = tempfile.TemporaryDirectory(prefix="hoverfmu-verify-") if master != "fmpy" else None
    files = (export_closed_loop(args.controller, tmp.name, plant_fmu=a.fmu, container=master == "container",
                                wingbeats=args.wingbeats) if tmp else None)
    not_run = {}

    def run_scenario(name, perturbation, disturbance=None, parameters=None):
        if master == "fmpy":
            return simulate_closed_loop(ctrl, a.fmu, ref, perturbation, wingbeats=args.wingbeats, name=name,
                                        disturbance=disturbance, parameters=parameters)
        try:
            return fly(master, ctrl, files, ref, perturbation, args.wingbeats, name, disturbance, parameters)
        except ClosedLoopError as exc:      # what this master cannot apply (a time-varying disturbance in ssp)
            not_run[name] = str(exc)
            print(f"  {name:<16} not run: {exc}")
            return None
    groups = {"perturbation": SCENARIOS, "disturbance": DISTURBANCE_SCENARIOS, "bound": BOUND_SCENARIOS,
              "unsteady": UNSTEADY_SCENARIOS}
    known = [n for g in groups.values() for n in g]
    if args.scenario != "all" and args.scenario not in known:
        raise ValueError(f"unknown scenario '{args.scenario}' (known: {', '.join(known)}, all)")
    chosen = {g: [n for n in names if args.scenario in ("all", n)] for g, names in groups.items()}
    # the bound of the controller's own certificate if it has one, else the measured one
    bound = ctrl.certificate.get("disturbance_bound") or analysis.disturbance_bound(species)
    results, runs = {}, []
    print(f"# {a.species.name}: {ctrl.design} on the flapping FMU, {args.wingbeats} wingbeats, master {MASTER_TEXT[master]}; recovered = roll, "
          f"pitch, yaw within 2 deg and u, v, w within 0.02 m/s of the orbit to the end, no tumble; under a disturbance or the unsteady terms, lost = tumbled")
    if chosen["perturbation"] or chosen["unsteady"]:
        print(f"# {'scenario':<16} {'settle [ms]':>12} {'peak':>9} {'final':>9} {'unit':<5} {'commands clipped':>16}")
    for group in ("perturbation", "unsteady"):
        for name in chosen[group]:
            perturbation = groups[group][name]
            run = run_scenario(name, perturbation, parameters=UNSTEADY_TERMS if group == "unsteady" else None)
            if run is None:
                continue
            runs.append(run)
            results[name] = run.metrics
            settle = run.recovery.settle_time
            flag = f"  LOST: {run.lost}" if run.lost else ""
            if perturbation:
                m = run.metrics[next(iter(perturbation))]
                print(f"  {name:<16} {settle * 1e3:12.1f} {m['peak']:9.3g} {m['final_error']:9.3g} "
                      f"{m['unit']:<5} {str(run.metrics['clipped']):>16}{flag}")
            else:   # hovering with the terms on: how far the fly is pushed off
                xs = run.states
                print(f"  {name:<16} {settle * 1e3:12.1f} peak |phi| {np.degrees(np.max(np.abs(xs['phi']))):.3g} deg, "
                      f"|theta| {np.degrees(np.max(np.abs(xs['theta']))):.3g} deg, |w| {np.max(np.abs(xs['w'])):.3g} m/s, "
                      f"|z| {np.max(np.abs(xs['z'])) * 1e3:.3g} mm, final z {xs['z'][-1] * 1e3:+.3g} mm{flag}")
    if chosen["disturbance"] or chosen["bound"]:
        print("# disturbances from t = 0 (peak|mean of the last 10 periods; deg, m/s, mm; lost = tumbled): "
              "fractions of the weight (x wing length for torques), then multiples of the bound "
              + ", ".join(f"{k.replace('dist_', '')} {v:.3g}" for k, v in bound.items()))
    for group in ("disturbance", "bound"):
        for name in chosen[group]:
            spec = groups[group][name]
            signals = disturbance_signals(a.fmu, spec) if group == "disturbance" else bound_signals(spec, bound)
            run = run_scenario(name, {}, disturbance=signals)
            if run is None:
                continue
            runs.append(run)
            results[name] = run.metrics
            print(_disturbed_row(name, run))
    if tmp:
        tmp.cleanup()
    lost = {r.scenario: r.lost for r in runs if r.lost}
    skipped = (f" ({len(not_run)} not run by master {master}: {', '.join(not_run)})" if not_run else "")
    if args.json:
        print(json.dumps(results, indent=2, default=float))
    if args.plot:
        print(f"wrote {plots.closed_loop_plot(runs, args.plot)}")
    if lost:
        print(f"# LOST {len(lost)} of {len(runs)} scenarios: " + "; ".join(f"{k} ({v})" for k, v in lost.items())
              + skipped)
        return 1
    print(f"# all {len(runs)} scenarios held{skipped}")
    return 0


def cmd_uncertainty(args) -> int:
    from design.campaign import campaign_uncertainty
    rows = campaign_uncertainty(args.species)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    sp = load_species(args.species)
    print(f"# {sp.name}: declared uncertainty (SI units; {sp.path}, design/campaign.py)")
    print(f"# {'name':<18} {'nominal':>11} {'low':>11} {'high':>11} {'distribution':<22} campaign")
    for r in rows:
        dist = r["distribution"] + (f" sigma {r['sigma']:.3g}" if isinstance(r["sigma"], float) else "")
        if r["name"] == "sensor_noise":
            print(f"  {'sensor_noise':<18} {'':>11} {'':>11} {'':>11} {'normal':<22} drawn: {r['reason']}")
            continue
        use = r.get("not_drawn_because") or r.get("drawn_as") or ("drawn" if r["drawn"] else "not drawn")
        print(f"  {r['name']:<18} {r['nominal']:11.4g} {r['range'][0]:11.4g} {r['range'][1]:11.4g} {dist:<22} {use}")
        print(f"  {'':<18} reason: {r['reason']}")
    return 0


def cmd_campaign(args) -> int:
    if args.linear:
        return _linear_check(args)
    from design.campaign import run_campaigns, summary_markdown, write_outputs
    scenarios = [s for item in (args.scenarios or ["all"]) for s in item.split(",") if s]
    result = run_campaigns(args.controller, species=args.species, samples=args.samples, seed=args.seed,
                           scenarios=scenarios, scheduler=args.scheduler, workers=args.workers,
                           wingbeats=args.wingbeats, progress=not args.json, sampling_phase=args.sampling_phase,
                           delay_range=args.delay_range, settle_wingbeats=args.settle_wingbeats)
    paths = write_outputs(result, args.out)
    rate = result.summary["overall"]["success_rate"]
    if args.json:
        print(json.dumps({"outputs": {k: str(v) for k, v in paths.items()}, "seed": result.seed,
                          "workers": result.workers, "wall_seconds": result.wall_seconds, **result.summary},
                         indent=2, default=float))
    else:
        print(summary_markdown(result), end="")
        print(f"wrote {', '.join(str(p) for p in paths.values())}")
    if args.min_success is not None and rate < args.min_success:
        print(f"hoverfmu campaign: success rate {rate:.1%} below --min-success {args.min_success:.1%}", file=sys.stderr)
        return 1
    return 0


def _linear_check(args) -> int:
    """campaign --linear: each file's law on the drawn plants' one-wingbeat maps, no runs."""
    from pathlib import Path

    import pandas as pd

    from design.controller import load_controller
    from design.margins import K_MAX, K_MIN, linear_check, summary, summary_table
    unused = [flag for flag, value in (("--scenarios", args.scenarios), ("--scheduler", args.scheduler),
                                       ("--workers", args.workers), ("--sampling-phase", args.sampling_phase),
                                       ("--delay-range", args.delay_range), ("--min-success", args.min_success))
              if value is not None]
    if unused:
        raise ValueError(f"campaign --linear: {', '.join(unused)} not used by the linear check (no runs; the plants "
                         "are drawn from the species' declared uncertainty)")
    controllers = {Path(p).stem: load_controller(p) for p in args.controller}
    species = args.species or json.loads(Path(args.controller[0]).read_text()).get("species", "drosophila")
    checks = linear_check(controllers, species, args.samples, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / "linear.parquet"
    pd.DataFrame([c.row() for c in checks]).to_parquet(table, index=False)
    result = summary(checks)
    if _dump({"species": species, "samples": args.samples, "seed": args.seed, "designs": result,
              "outputs": {"table": str(table)}}, args):
        return 0
    print(f"# {species}: {args.samples} plants drawn (seed {args.seed}), each law closed on each plant's one-wingbeat "
          f"map at its delay and sampling phase; gain margins scanned over x{K_MIN:g}..x{K_MAX:g}")
    print("\n".join(summary_table(result)))
    print(f"wrote {table}")
    return 0


def cmd_certify(args) -> int:
    """Each file's law: the decay rate proved on the convex hull of a family's vertex maps and at
    each of its remainder plants (design.hull): the robust design's family, or with --family design
    the maps the file was made on; exit 1 if one is not proved stable."""
    from design.controller import load_controller
    from design.hull import HullError, on_declared_maps, on_family, robust_family
    from design.lqr import DesignError
    from design.lqr_delays import declared_maps_of
    species = args.species or json.loads(Path(args.controller[0]).read_text()).get("species", "drosophila")
    controllers = {Path(p).stem: load_controller(p) for p in args.controller}
    results, families = {}, {}
    family = robust_family(species) if args.family == "robust" else None
    for name, c in controllers.items():
        try:
            if family is not None:
                results[name] = on_family(c, family).to_dict()
                continue
            maps = declared_maps_of(c)
            results[name] = on_declared_maps(c, maps).to_dict()
            corners = [maps.labels[i] for i in maps.vertex]
            for h in results[name]["hulls"]:             # the vertex indices as the maps' labels
                h["vertices"] = [corners[i] for i in h["vertices"]]
            families[name] = {"vertices": corners,
                              "remainder_plants": len(maps.plants) + len(maps.check) - len(maps.vertex)}
        except (HullError, DesignError) as exc:
            raise ValueError(f"certify {name}: {exc}") from None
    if family is not None:
        out = {"species": species, "family": "robust", "vertices": [v.label for v in family.vertices],
               "remainder_plants": len(family.remainder), "designs": results}
    else:
        out = {"species": species, "family": "design", "families": families, "designs": results}
    if not _dump(out, args):
        if family is not None:
            print(f"# {species}: the robust design's family, {len(family.vertices)} vertex maps "
                  f"({'; '.join(v.label for v in family.vertices)}) and {len(family.remainder)} remainder plants")
        for name, f in families.items():
            print(f"# {name}: the maps it was made on, {len(f['vertices'])} vertex maps and {f['remainder_plants']} "
                  f"remainder plants (its other maps and check maps); one hull per delay segment (the corners at "
                  f"two adjacent delay nodes):")
            for h in results[name]["hulls"]:
                rate = "not proved" if h["decay_rate"] is None else f"{h['decay_rate']:.3g}/s"
                print(f"#   {rate}: {'; '.join(h['vertices'])}")
        print("# PROVED: the decay rate of the linear sampled loop on the vertices' convex hull (a Lyapunov function "
              "per plant of the hull) and, each alone, at every remainder plant; not the commands' ranges, "
              "not large perturbations (campaign)")
        print(f"  {'design':<16} {'proved [1/s]':>12} {'hull':>8} {'vertices':>9} {'remainder':>10}  slowest remainder plant")

        def rate(x):
            return "none" if x is None else f"{x:.3g}"
        for name, r in results.items():
            print(f"  {name:<16} {rate(r['decay_rate']):>12} {rate(r['hull_decay_rate']):>8} "
                  f"{rate(r['vertex_decay_rate']):>9} {rate(r['remainder_decay_rate']):>10}  {r['slowest_remainder'] or ''}")
    unproved = [n for n, r in results.items() if r["decay_rate"] is None]
    if unproved:
        print(f"hoverfmu certify: not proved stable on the family: {', '.join(unproved)}", file=sys.stderr)
        return 1
    return 0


def cmd_fly(args) -> int:
    from design.fly import save_fly_controller
    path = save_fly_controller(args.out, args.species, progress=lambda m: print(f"# {m}"))
    print(f"wrote {path}")
    return 0


def cmd_export(args) -> int:
    settings = {}
    for item in args.set or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--set {item!r}: expected NAME=VALUE")
        settings[name.strip()] = value.strip()
    if args.fmi == 3:
        # the closed-loop files hold FMI 2.0 components: FMPy's SSP runs FMI 1 and 2 only, and
        # fmucontainer's FMI 3 drops Boolean parameters (docs/closed_loop.md)
        from design.export import export_controller
        print("[export] FMI 3.0: Controller.fmu only; ClosedLoop.ssp and ClosedLoop.fmu are made with FMI 2.0 "
              "components (export without --fmi 3)")
        print(export_controller(args.controller, args.out, settings, fmi_version=3, win64=args.win64,
                                progress=lambda m: print(f"[export] {m}")))
        return 0
    print(_export_closed_loop(args, settings))
    return 0


def _export_closed_loop(args, settings) -> str:
    """Controller.fmu, ClosedLoop.ssp and ClosedLoop.fmu (design.closedloop); prints the closed
    loop's files and returns Controller.fmu's path (printed last)."""
    from design.closedloop import export_closed_loop
    files = export_closed_loop(args.controller, args.out, settings, win64=args.win64,
                               progress=lambda m: print(f"[export] {m}"))
    print(f"wrote {files.ssp} (plant and controller, parameter set resources/ClosedLoop.ssv; "
          f"communication step {files.step:.6g} s = sample_time/16 or any divisor of sample_time and delay)")
    print(f"wrote {files.container} (fmucontainer, internal step {files.step:.6g} s)")
    return str(files.controller_fmu)


def cmd_demo(args) -> int:
    from .demo import run_demo
    run_demo(args.out, args.species)
    return 0


def make_parser() -> argparse.ArgumentParser:
    p = Parser(prog="hoverfmu", description="InsectHover: the flight dynamics and control of a hovering "
               "flapping-wing insect as an FMU. Build the plant for a species, simulate it, analyse the hover, "
               "design controllers and verify them on the flapping FMU. Each subcommand has its own --help.")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def species_option(parser, extra=""):
        parser.add_argument("--species", default="drosophila", metavar="NAME|FILE", help=SPECIES_HELP + extra
                            + " (default drosophila)")

    b = sub.add_parser("build", help="compile InsectHover.fmu for a species (prints its path last)",
                       description="Compile InsectHover.fmu with the species' values as start values. The FMU goes "
                                   "to a per-species cache directory keyed by the species file's content (see "
                                   "`pyfmu.build.cache_dir`), unless --out is given; it is rebuilt only when the "
                                   "C sources or the values change. The last line printed is the path of the .fmu.")
    species_option(b)
    b.add_argument("--out", metavar="DIR", help="put InsectHover.fmu into this directory instead of the cache")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the FMU (default 2)")
    b.add_argument("--win64", action="store_true",
                   help="also cross-build the Windows binary with mingw-w64 (x86_64-w64-mingw32-gcc)")
    b.set_defaults(func=cmd_build)

    s = sub.add_parser("simulate", help="simulate free (or tethered) flight through FMPy",
                       description="Simulate the FMU through FMPy and print the body states at start and end "
                                   "(angles in degrees). By default the run starts from the hover trim on the "
                                   "flapping orbit (stroke amplitude and offset, and the orbit's body state at "
                                   "wingbeat phase 0, pyfmu.sampled): the fly hovers. --no-trim starts from the "
                                   "species' nominal kinematics with the body at rest instead (it climbs and "
                                   "pitches). --set and --inputs act on top of either start.")
    species_option(s)
    s.add_argument("--fmu", metavar="PATH", help="use this FMU instead of building one for --species")
    s.add_argument("--interface", choices=("cs", "me"), default="cs",
                   help="cs: Co-Simulation (the FMU's own Runge-Kutta steps); me: Model Exchange (FMPy's CVode) (default cs)")
    s.add_argument("--trim", dest="trim", action="store_true", default=True,
                   help="start from the hover trim on the flapping orbit (the default)")
    s.add_argument("--no-trim", dest="trim", action="store_false",
                   help="start from the species' nominal kinematics, body at rest")
    s.add_argument("--wingbeats", type=positive_float, default=20.0, metavar="N",
                   help="duration in wingbeats of the commanded frequency (default 20)")
    s.add_argument("--stop-time", type=positive_float, metavar="SECONDS", help="duration [s] (overrides --wingbeats)")
    s.add_argument("--output-interval", type=positive_float, default=None, metavar="SECONDS",
                   help="time between recorded samples [s] (default: duration/500)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="constant input, body-state start value or parameter (SI units, angles in rad; Booleans "
                        "true/false/1/0), repeatable; `hoverfmu info` lists the names")
    s.add_argument("--inputs", metavar="CSV", help="time-varying inputs: header 'time,<input>,...' (units in "
                   "brackets allowed, values SI), times strictly increasing, linear in between")
    s.add_argument("--csv", metavar="FILE", help="write the body states to this CSV file (header 'name [unit]', "
                   "SI units, angles in rad)")
    s.add_argument("--plot", metavar="FILE", help="plot the body states into this image file (angles in degrees)")
    s.set_defaults(func=cmd_simulate)

    for name, func, helptext, plot in (
            ("trim", cmd_trim, "symmetric hover trim of the averaged model: the collective stroke amplitude for "
                               "weight, the common stroke offset for pitch", False),
            ("derivatives", cmd_derivatives, "stroke-averaged stability and control derivatives at trim", False),
            ("linearize", cmd_linearize, "12-state linear model A, B, Bw at trim", False),
            ("modes", cmd_modes, "eigen-analysis of the averaged model; the paper's Table 3 beside it for "
                                 "Drosophila", True),
            ("floquet", cmd_floquet, "periodic orbit, monodromy, Floquet exponents vs averaged model", False),
            ("fct", cmd_fct, "tethered flapping counter-torques against angular rate", True),
            ("sensitivity", cmd_sensitivity, "how the estimated species values move the eigenvalues", False),
            ("unsteady", cmd_unsteady, "the unsteady aerodynamic terms measured: disturbance bound, FCT slopes", False)):
        a = sub.add_parser(name, help=helptext, description=helptext[0].upper() + helptext[1:] + ".")
        species_option(a)
        a.add_argument("--json", action="store_true", help="print the result as JSON (schema in docs/cli.md)")
        if plot:
            a.add_argument("--plot", metavar="FILE", help="write a plot into this image file")
        if name == "unsteady":
            a.add_argument("--wide", action="store_true",
                           help="also the bound over the envelope the verification scenarios reach (rates up to "
                                "p 110, q 65, r 40 rad/s) and over the corners of the unsteady gains' declared ranges, split into the "
                                "trim bias, the derivative change (parametric) and the additive remainder")
        a.set_defaults(func=func)

    q = sub.add_parser("sampled", help="the hover sampled once per wingbeat: trim on the flapping orbit and the "
                                       "one-wingbeat linear map (the model of `design --model sampled`)",
                       description="The hover sampled once per wingbeat: the trim on the flapping orbit and the "
                                   "one-wingbeat linear map with the delay and the command filter.")
    species_option(q)
    q.add_argument("--sample-time", type=positive_float, default=None, metavar="SECONDS",
                   help="controller period [s], whole wingbeats (default one)")
    q.add_argument("--delay", type=nonnegative_float, default=5e-3, metavar="SECONDS",
                   help="sensing-plus-actuation delay [s] (default 5 ms)")
    q.add_argument("--json", action="store_true", help="print the result as JSON (schema in docs/cli.md)")
    q.set_defaults(func=cmd_sampled)

    m = sub.add_parser("demo", help="the main job: build, analyse, control, and write a report",
                       description="Build the FMU, trim and analyse the hover, design the seven controllers, "
                                   "verify them on the flapping FMU and write DIR/report.md with its figures "
                                   "(two to three minutes).")
    m.add_argument("--out", default="demo", metavar="DIR", help="report directory (default ./demo)")
    species_option(m)
    m.set_defaults(func=cmd_demo)

    d = sub.add_parser("design", help="synthesize a controller on the linear hover model",
                       description="Synthesize a controller on the linear hover model (averaged, or sampled once "
                                   "per wingbeat) with the delay and the command filter; print its certificate "
                                   "and optionally write it as JSON for `hoverfmu verify`.")
    d.add_argument("method", choices=("lqr", "hinf", "lmi", "hinfsyn", "robust", "peak"),
                   help="LQR; H-infinity state feedback by LMI (hinf) or output feedback (hinfsyn); LMI pole placement "
                        "with input limits (lmi); robust pole placement over a polytope (robust); the invariant "
                        "ellipsoid of a peak-bounded disturbance (peak)")
    species_option(d)
    d.add_argument("--sample-time", type=positive_float, metavar="SECONDS",
                   help="controller period [s] (default one wingbeat)")
    d.add_argument("--delay", type=nonnegative_float, default=5e-3, metavar="SECONDS",
                   help="sensing-plus-actuation delay [s] (default 5 ms)")
    d.add_argument("--continuous", action="store_true", help="continuous-time design (no delay)")
    d.add_argument("--effort", type=positive_float, default=None, help="control-effort weight (> 0) on the Bryson-scaled problem (default: 1 for lqr and hinfsyn, 10 for hinf)")
    d.add_argument("--anti-windup", action="store_true",
                   help="lqr (discrete): write the file's anti_windup (design.antiwindup: the command model fed the "
                        "clipped commands, back-calculation on the integrators)")
    d.add_argument("--integral", nargs="?", const="x,y,z", default=None, metavar="STATES",
                   help="lqr: integral action on these states, comma-separated, or 'position' (x,y,z) or 'attitude' "
                        "(theta,psi: the angles the controls can hold; removes the drawn plants' trim offsets, "
                        "docs/campaign.md) (default when given alone: x,y,z)")
    d.add_argument("--integral-time", type=positive_float, default=None, metavar="SECONDS",
                   help="lqr --integral: the integral time T_i [s] of the Bryson scaling (default 0.1)")
    d.add_argument("--decay-rate", type=positive_float, default=None, metavar="PER_SECOND",
                   help="lmi, robust: minimum decay rate of every mode [1/s], > 0 (default 20; robust on the sampled "
                        "maps: 0.9 of the largest its LMIs hold at the vertices, by bisection; lqr "
                        "--delay-range: every map's spectral radius below exp(-rate T), default 8)")
    d.add_argument("--dominant", type=int, default=None, metavar="K",
                   help="robust (sampled): the vertices are the ends of the K parameters of the declared box that "
                        "move the one-wingbeat map most, measured (default 1; each more doubles the vertices and "
                        "the synthesis takes minutes per solve)")
    d.add_argument("--delay-range", type=nonnegative_float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                   help="robust (sampled): the delays [s] the design holds (default the species' sensing_delay range); "
                        "lqr: one gain over the maps at delay nodes 1 ms apart in [LOW, HIGH] and over the declared "
                        "parameters (--dominant, default 2; --remainder-samples, default 24; --seed, default 3; "
                        "effort default 1000, --decay-rate default 8; design.lqr_delays; about fifteen minutes)")
    d.add_argument("--peak", nargs="*", default=None, metavar="SCENARIO",
                   help="lqr --delay-range: a peak penalty on the linear responses of the node maps to verify's "
                        "scenarios (angles beyond --angle-limit, commands beyond the kinematic limits); no names: "
                        "roll_torque_step pitch_torque_step yaw_torque_sine roll100 pitch40 (design.lqr_delays)")
    d.add_argument("--peak-weight", type=positive_float, default=None, metavar="W",
                   help="lqr --delay-range --peak: the penalty's weight beside the LQR cost (default 100)")
    d.add_argument("--angle-limit", type=positive_float, default=None, metavar="DEG",
                   help="lqr --delay-range --peak: the angle deviation the penalty starts at [deg] (default 45)")
    d.add_argument("--phases", type=float, nargs="*", default=None, metavar="FRACTION",
                   help="lqr --delay-range: the nominal plant's maps at these other sampling phases (fractions of the "
                        "wingbeat) join the design maps, at delays 1.75 ms apart, and the drawn plants are read at "
                        "their drawn phases; robust (sampled): the nominal plant "
                        "at these phases at every delay node, and the drawn plants at their drawn phases, join the "
                        "remainder plants (default 0.25 0.5 0.75; no values: phase 0 only)")
    d.add_argument("--warm-start", default=None, metavar="FILE",
                   help="lqr --delay-range: start the descent from this controller file's gain (same internal "
                        "states: an earlier lqr --delay-range design of the same range and integrators)")
    d.add_argument("--remainder-samples", type=int, default=None, metavar="N",
                   help="robust (sampled): plants drawn from the declared distributions for the remainder (default 8)")
    d.add_argument("--remainder", choices=("points", "ball"), default=None,
                   help="robust (sampled): the remainder plants as further constraint points (default) or as a "
                        "norm-bounded ball around the polytope")
    d.add_argument("--seed", type=int, default=None, help="robust (sampled): seed of the drawn remainder plants")
    d.add_argument("--lyapunov", choices=("vertex", "common"), default=None,
                   help="robust (sampled): a Lyapunov function per vertex map with a common slack (default; each "
                        "plant of the polytope has its own) or one for every plant (far more conservative: for "
                        "Drosophila's declared box it has no solution)")
    d.add_argument("--no-input-limits", action="store_true",
                   help="robust (sampled): do not hold the commands within their ranges (default: held on an "
                        "invariant ellipsoid holding 20 deg of pitch, roll and yaw, as lmi)")
    d.add_argument("--uncertainty", type=positive_float, default=0.2,
                   help="robust --model averaged: the +- fraction of each group of stability derivatives and of B "
                        "(default 0.2)")
    d.add_argument("--input-limits", action="store_true",
                   help="robust --model averaged: also keep the commands within their ranges on an invariant "
                        "ellipsoid holding 20 deg of pitch, roll and yaw (as lmi)")
    d.add_argument("--damping-ratio", type=damping_ratio, default=None,
                   help="lmi: also a minimum damping ratio in [0, 1) of every mode (a conic LMI region)")
    d.add_argument("--disturbance-fraction", type=positive_float, default=None,
                   help="robust designs: instead of the disturbance bound measured from the FMU's unsteady terms "
                        "(`hoverfmu unsteady`), assume this fraction of the weight (and of weight x wing length)")
    d.add_argument("--bound", choices=("narrow", "wide", "wide-total"), default="narrow",
                   help="hinf, hinfsyn, peak: the disturbance bound measured from the unsteady terms: narrow "
                        "(default; the whole load difference over the narrow envelope at the nominal gains) or "
                        "wide (the additive part, trim bias and remainder, over the envelope the verification "
                        "reaches and the gains' declared ranges; the derivative change is then checked as "
                        "parametric uncertainty on the measured plants; `hoverfmu unsteady --wide`), or wide-total "
                        "(the whole difference over the wide envelope and the gains' ranges, additive)")
    d.add_argument("--model", choices=("averaged", "sampled"), default=None,
                   help="design model: the stroke-averaged linear model, or the flapping hover sampled once per "
                        "wingbeat (trim on the flapping orbit, one-wingbeat map; `hoverfmu sampled`), for lqr, hinf, "
                        "hinfsyn, lmi, robust (a polytope of maps at the vertices of the declared box and delays) "
                        "and peak (default: sampled, except --continuous; robust --model averaged: the +-20%% box "
                        "of the derivatives, seconds instead of minutes)")
    d.add_argument("--out", metavar="FILE", help="write the controller JSON to this file")
    d.add_argument("--json", action="store_true", help="print the controller JSON")
    d.set_defaults(func=cmd_design)

    v = sub.add_parser("verify", help="run a controller against the flapping FMU",
                       description="Fly a controller file (docs/controller_file.md) on the flapping FMU from its own "
                                   "reference, sampling phase, delay and limits. A scenario not recovered (roll, pitch, "
                                   "yaw within 2 deg and u, v, w within 0.02 m/s to the end, no tumble) is flagged LOST "
                                   "with the reason; exit status 0 when all are held, 1 when any is lost, 2 on an error.")
    v.add_argument("controller", help="controller JSON from `hoverfmu design`")
    species_option(v, "; used only if the controller file names none")
    v.add_argument("--scenario", default="all", help="pitch40, roll100, roll30, yaw30, forward, sideways; "
                   "roll_torque_step, pitch_torque_step, yaw_torque_sine, side_force_step (fractions of the weight); "
                   "bound_all_steps, bound_lift_step, bound_pitch_torque_step, bound_sines (at the disturbance bound); "
                   "unsteady_hover, unsteady_pitch40, unsteady_roll30 (the FMU's unsteady terms on); or all")
    v.add_argument("--wingbeats", type=int, default=RUN_WINGBEATS, metavar="N",   # >= 1: checked in cmd_verify
                   help=f"controller periods to fly per scenario, a whole number >= 1 (default {RUN_WINGBEATS})")
    v.add_argument("--master", choices=MASTER_CHOICES, default="fmpy",
                   help="who flies the closed loop: fmpy (the project's own FMPy loop, default), ssp (ClosedLoop.ssp "
                        "in fmpy.ssp), container (ClosedLoop.fmu in FMPy), libcosim (ClosedLoop.ssp in libcosim); "
                        "all but fmpy fly Controller.fmu (docs/closed_loop.md)")
    v.add_argument("--plot", metavar="FILE", help="plot the closed-loop time histories into this image file")
    v.add_argument("--json", action="store_true", help="also print the metrics as JSON")
    v.set_defaults(func=cmd_verify)

    u = sub.add_parser("uncertainty", help="the declared uncertainty of a species and of the campaign")
    u.add_argument("--species", default="drosophila")
    u.add_argument("--json", action="store_true", help="print the list as JSON")
    u.set_defaults(func=cmd_uncertainty)

    c = sub.add_parser("campaign", help="Monte Carlo verification on the flapping FMU over the declared uncertainty (Dask)")
    c.add_argument("controller", nargs="+", help="controller JSON from `hoverfmu design` (several: the same plants for each)")
    c.add_argument("--species", default=None, help="species (default: the controller file's)")
    c.add_argument("--samples", type=int, default=20, help="plants drawn (default 20)")
    c.add_argument("--seed", type=int, default=0, help="seed of numpy's SeedSequence (default 0)")
    c.add_argument("--scenarios", nargs="+", metavar="NAME", help="scenarios of verify, space or comma separated (default all)")
    c.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    c.add_argument("--workers", type=int, default=None, help="local cluster: worker processes (default one per core)")
    c.add_argument("--wingbeats", type=int, default=RUN_WINGBEATS,
                   help=f"length of each run in controller periods (default {RUN_WINGBEATS}, as verify)")
    c.add_argument("--sampling-phase", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="draw the sampling phase in [LOW, HIGH) of the period (default the whole period)")
    c.add_argument("--delay-range", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="draw the sensing-to-wing delay [s] in [LOW, HIGH] instead of the species' declared range")
    c.add_argument("--settle-wingbeats", type=int, default=SETTLE_WINGBEATS, metavar="N",
                   help=f"a drawn plant's scenarios start from its own hover: the loop flown undisturbed for N "
                        f"controller periods from the trim commands, itself the scenario {TRIM_SCENARIO} (default "
                        f"{SETTLE_WINGBEATS}; 0: every run from the trim commands)")
    c.add_argument("--out", default="campaign", help="output directory (default ./campaign)")
    c.add_argument("--min-success", type=float, default=None, metavar="P",
                   help="exit with status 1 if the overall success rate is below P (a fraction)")
    c.add_argument("--linear", action="store_true",
                   help="no runs: each law closed on each drawn plant's one-wingbeat map (spectral radius, gain "
                        "margins; design.margins), written to DIR/linear.parquet")
    c.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    c.set_defaults(func=cmd_campaign)

    ce = sub.add_parser("certify", help="the decay rate each law is proved to hold on a family of one-wingbeat "
                                        "maps (the robust design's, or --family design the file's own): the convex "
                                        "hull of its vertices and each remainder plant (design.hull; minutes for "
                                        "the robust family, an hour and more for a delay-range LQR's own)")
    ce.add_argument("controller", nargs="+", help="controller JSON (a discrete law: design --model sampled)")
    ce.add_argument("--species", default=None, help="species (default: the controller file's)")
    ce.add_argument("--family", choices=("robust", "design"), default="robust",
                    help="robust (default): the robust design's family, the same for every file; design: each "
                         "file's own maps, rebuilt from its certificate (files of design lqr --delay-range: the "
                         "hull of its vertex maps, its other maps and check maps each alone)")
    ce.add_argument("--json", action="store_true", help="print the result as JSON")
    ce.set_defaults(func=cmd_certify)

    fl = sub.add_parser("fly", help="the fly's own PI attitude loops (Beatus 2015 roll, Whitehead 2015 pitch, "
                                    "Ristroph 2010 yaw) as a controller file, gains fitted on the FMU")
    fl.add_argument("--species", default="drosophila")
    fl.add_argument("--out", default="fly.json", help="controller JSON to write (default fly.json)")
    fl.set_defaults(func=cmd_fly)

    ex = sub.add_parser("export", help="the controller file as Controller.fmu (FMI 2.0 or 3.0 Co-Simulation, from "
                                       "C, built with CMake; prints its path last), and (FMI 2.0) the closed loop with "
                                       "the plant FMU as ClosedLoop.ssp and ClosedLoop.fmu (an fmucontainer)")
    ex.add_argument("controller", help="controller JSON (docs/controller_file.md)")
    ex.add_argument("--out", default=".", help="directory to write Controller.fmu, ClosedLoop.ssp and ClosedLoop.fmu "
                                               "into (default .)")
    ex.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                    help="FMI version of Controller.fmu (default 2; with 3 the closed-loop files, which hold FMI 2.0 "
                         "components, are not written)")
    ex.add_argument("--win64", action="store_true",
                    help="also cross-build the Windows binaries with mingw-w64 (x86_64-w64-mingw32-gcc)")
    ex.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="override a parameter of Controller.fmu (e.g. delay=0.005, A[1,2]=0.1) or set a parameter or "
                         "free input of the plant in the closed loop's parameter set (e.g. theta_start=0.698, "
                         "dist_torque_y=1e-9; absolute values, SI); prefix controller. or plant. where both have "
                         "the name; repeatable")
    ex.set_defaults(func=cmd_export)

    i = sub.add_parser("info", help="list the FMU's variables",
                       description="List every variable of the FMU with its causality, unit, start value and "
                                   "description.")
    species_option(i)
    i.add_argument("--fmu", metavar="PATH", help="inspect this FMU instead of building one for --species")
    i.set_defaults(func=cmd_info)
    # every subcommand has a description (its help where none is given) and --species its text
    for name, parser in sub.choices.items():
        parser.description = parser.description or _help_of(sub, name)
        for action in parser._actions:
            if "--species" in action.option_strings and not action.help:
                action.help = SPECIES_HELP + (f" (default {action.default})" if action.default else "")
    return p


def _help_of(sub, name) -> str:
    text = next((a.help for a in sub._choices_actions if a.dest == name), "") or ""
    return text[:1].upper() + text[1:] + ("." if text and not text.endswith(".") else "")


# commands that print only at the end: show their elapsed time while they run
QUIET_COMMANDS = ("design", "certify", "trim", "derivatives", "linearize", "modes", "floquet", "fct", "sensitivity", "unsteady",
                  "sampled")


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    try:
        if args.command in QUIET_COMMANDS and not getattr(args, "json", False):
            label = f"hoverfmu {args.command}" + (f" {args.method}" if args.command == "design" else "")
            with _stage(label):
                return args.func(args)
        return args.func(args)
    except (SpeciesError, SimulationError, TrimError, ValueError, RuntimeError, FileNotFoundError) as exc:
        print(f"hoverfmu: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:        # the output piped into head: not an error
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
