"""The numbers of docs/design.md, from the code: the default designs (Drosophila, one sample per
wingbeat, 5 ms delay, on the one-wingbeat map as ``hoverfmu design`` makes them; the robust one
on the family of maps over the declared uncertainty, minutes), their certificates and their
closed loops on the flapping FMU (``design.verify``), each computed once per process
(``lru_cache``).

The generated blocks of docs/design.md are the functions of ``BLOCKS``; the values it marks with
``<!-- check: design.KEY -->`` are those of ``values()``.  ``python3 -m pyfmu.doc_numbers --write``
writes both; ``tests/test_doc_numbers.py`` checks both.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from design.recovery import DEFAULT_WINGBEATS as WINGBEATS   # per closed-loop run, as verify and the demo

SPECIES = "drosophila"
DELAY = 5e-3                 # s: the designs' sensing-plus-actuation delay (the CLI's default)
PERTURBATIONS = ("pitch40", "roll100", "roll30", "yaw30", "forward", "sideways")
LABELS = {"pitch40": "pitch 40°", "roll100": "roll 100°", "roll30": "roll 30°", "yaw30": "yaw 30°",
          "forward": "forward 0.2 m/s", "sideways": "sideways 0.2 m/s"}
# the designs of `hoverfmu demo`, as `hoverfmu design NAME` makes them by default
DEFAULT_DESIGNS = ("lqr", "lqr_integral", "hinf", "hinfsyn", "lmi", "robust", "peak")


def _m(x: float, spec: str) -> str:
    """A number with a typographic minus."""
    return format(x, spec).replace("-", "−")


# -- the plant, the bound and the designs --------------------------------------------------------

@lru_cache(maxsize=1)
def fly():
    """(FMU path, Species) of Drosophila (``pyfmu.analysis``)."""
    from . import analysis
    a = analysis.analysis(SPECIES)
    return a.fmu, a.species


@lru_cache(maxsize=4)
def bound(fraction: float | None = None, kind: str = "narrow") -> dict:
    """The measured disturbance bound (fraction None; kind narrow, wide or wide-total,
    ``pyfmu.analysis.disturbance_bound``) or fraction x weight (x wing length) [N, N m]."""
    from . import analysis
    return analysis.disturbance_bound(SPECIES, fraction, kind)


@lru_cache(maxsize=1)
def sampled_plant():
    """The one-wingbeat map at the trim on the flapping orbit (design.plant.DiscretePlant)."""
    from design.plant import DiscretePlant
    from . import analysis
    return DiscretePlant.from_dict(analysis.sampled_report(SPECIES, delay=DELAY))


@lru_cache(maxsize=1)
def averaged_plant():
    """The stroke-averaged linear model (design.plant.Plant)."""
    from design.plant import Plant
    from . import analysis
    return Plant.from_dict(analysis.linearize_report(SPECIES))


def period() -> float:
    return sampled_plant().sample_time


def _makers():
    from design.hinf import hinf
    from design.hinfsyn import hinfsyn
    from design.lmi import lmi_pole_placement
    from design.lqr import ATTITUDE, POSITION, lqr
    from design.lqr_delays import over_declared_uncertainty
    from design.peak import peak_bound
    from design.robust import robust_pole_placement
    from design.robust_maps import on_declared_uncertainty
    S, A, T = sampled_plant(), averaged_plant(), period()
    ten = bound(0.1)
    return {
        # the defaults of `hoverfmu design` (and of the demo)
        "lqr": (lambda: lqr(S, T, delay=DELAY), False),
        "lqr_integral": (lambda: lqr(S, T, delay=DELAY, integral=POSITION), False),
        # hoverfmu design lqr --integral attitude (docs/campaign.md)
        "lqr_attitude": (lambda: lqr(S, T, delay=DELAY, integral=ATTITUDE), False),
        # hoverfmu design lqr --integral attitude --delay-range LOW HIGH over the declared range (minutes)
        "lqr_delays": (lambda: over_declared_uncertainty(SPECIES, None, delay=DELAY, integral=ATTITUDE), False),
        "hinf": (lambda: hinf(S, T, delay=DELAY, disturbance_bound=bound()), False),
        "hinfsyn": (lambda: hinfsyn(S, T, delay=DELAY, disturbance_bound=bound()), False),
        "lmi": (lambda: lmi_pole_placement(S, T, delay=DELAY, decay_rate=20.0), False),
        # robust: `hoverfmu design robust`, on the maps of the declared uncertainty (minutes)
        "robust": (lambda: on_declared_uncertainty(SPECIES, nominal_delay=DELAY), False),
        "peak": (lambda: peak_bound(S, T, delay=DELAY, disturbance_bound=bound()), False),
        # the variants the text compares with
        "lqr_effort_0.1": (lambda: lqr(S, T, delay=DELAY, effort=0.1), False),
        "lqr_no_delay": (lambda: lqr(S, T, delay=0.0), False),
        "hinf_10pct": (lambda: hinf(S, T, delay=DELAY, disturbance_bound=ten), False),
        "hinfsyn_10pct": (lambda: hinfsyn(S, T, delay=DELAY, disturbance_bound=ten), False),
        "lmi_cone": (lambda: lmi_pole_placement(S, T, delay=DELAY, decay_rate=20.0, damping_ratio=0.5), False),
        # `hoverfmu design robust --no-input-limits`: what the input limits cost
        "robust_no_limits": (lambda: on_declared_uncertainty(SPECIES, nominal_delay=DELAY, input_limits=False), False),
        # `hoverfmu design robust --model averaged`: the box of scaled derivatives
        "robust_averaged": (lambda: robust_pole_placement(A, T, delay=DELAY), True),
        "lqr_averaged": (lambda: lqr(A, T, delay=DELAY), True),
        "lmi_averaged": (lambda: lmi_pole_placement(A, T, delay=DELAY, decay_rate=20.0), True),
        "peak_averaged": (lambda: peak_bound(A, T, delay=DELAY, disturbance_bound=bound()), True),
        # against the wide bound (docs/design.md, "The wide bound, split")
        "hinf_wide": (lambda: hinf(S, T, delay=DELAY, disturbance_bound=bound(None, "wide")), False),
        "hinfsyn_wide": (lambda: hinfsyn(S, T, delay=DELAY, disturbance_bound=bound(None, "wide")), False),
        "hinf_wide_total": (lambda: hinf(S, T, delay=DELAY, disturbance_bound=bound(None, "wide-total")), False),
        "hinfsyn_wide_total": (lambda: hinfsyn(S, T, delay=DELAY, disturbance_bound=bound(None, "wide-total")), False),
        **{f"lqr_integral_{ti:g}": (lambda ti=ti: lqr(S, T, delay=DELAY, integral=POSITION, integral_time=ti), False)
           for ti in INTEGRAL_TIMES},
    }


INTEGRAL_TIMES = (0.5, 0.2, 0.05)       # s: the integral times the text sets beside the default 0.1 s


@lru_cache(maxsize=None)
def attempt(name: str):
    """(controller, None), or (None, the DesignError's message) when the design is refused.
    Designs on the averaged model are flown against the orbit at their trim (as the CLI's)."""
    from design.lqr import DesignError
    from design.verify import with_orbit_reference
    make, averaged = _makers()[name]
    try:
        ctrl = make()
    except DesignError as exc:
        return None, str(exc)
    if averaged:
        fmu, sp = fly()
        with_orbit_reference(ctrl, fmu, sp.wing_length)
    return ctrl, None


def design(name: str):
    ctrl, why = attempt(name)
    if ctrl is None:
        raise RuntimeError(f"docs/design.md: the design {name} is refused: {why}")
    return ctrl


def _unlimited(name: str):
    """The design without its virtual-command limits (the linear law outside the ellipsoid)."""
    import dataclasses
    return dataclasses.replace(design(name), virtual_limits=None)


MINUS_ALL = "bound_all_steps_minus"      # every channel stepped at minus its bound


@lru_cache(maxsize=None)
def run(name: str, scenario: str, wingbeats: int = WINGBEATS, variant: str = ""):
    """One closed-loop run of a design on the flapping FMU (design.verify), from its own reference.
    scenario: a perturbation, a disturbance, a bound or an unsteady scenario of design.verify;
    variant "unlimited": without virtual_limits; "noise": with hinfsyn's sensor noise (seed 0)."""
    from design import verify as V
    from design.hinfsyn import SENSOR_NOISE
    ctrl = _unlimited(name) if variant == "unlimited" else design(name)
    fmu, _ = fly()
    ref = V.controller_reference(ctrl)
    kw = {"wingbeats": wingbeats, "name": scenario}
    if variant == "noise":
        kw.update(sensor_noise={s: SENSOR_NOISE[s] for s in ctrl.states}, seed=0)
    if scenario in V.SCENARIOS:
        return V.simulate_closed_loop(ctrl, fmu, ref, V.SCENARIOS[scenario], **kw)
    if scenario == "hover":
        return V.simulate_closed_loop(ctrl, fmu, ref, {}, **kw)
    if scenario in V.DISTURBANCE_SCENARIOS:
        return V.simulate_closed_loop(ctrl, fmu, ref, {}, disturbance=V.disturbance_signals(fmu, V.DISTURBANCE_SCENARIOS[scenario]), **kw)
    if scenario in V.BOUND_SCENARIOS or scenario == MINUS_ALL:
        spec = V.BOUND_SCENARIOS.get(scenario) or {d: ("step", -1.0) for d in V.BOUND_SCENARIOS["bound_all_steps"]}
        b = ctrl.certificate.get("disturbance_bound") or bound()
        return V.simulate_closed_loop(ctrl, fmu, ref, {}, disturbance=V.bound_signals(spec, b), **kw)
    if scenario in V.UNSTEADY_SCENARIOS:
        return V.simulate_closed_loop(ctrl, fmu, ref, V.UNSTEADY_SCENARIOS[scenario], parameters=V.UNSTEADY_TERMS, **kw)
    raise KeyError(scenario)


# -- formatting -----------------------------------------------------------------------------------

def ms(t: float) -> str:
    return f"{t * 1e3:.0f}"


def settle(r, clipped_mark: str = " (c)") -> str:
    """The recovery time of a run [ms] (design.recovery), '(c)' if commands were clipped, or lost."""
    if r.lost:
        return "**lost** (" + r.lost + ")"
    return ms(r.recovery.settle_time) + (clipped_mark if r.metrics["clipped"] else "")


def _phrase(r) -> str:
    """'in 51 ms', 'in 51 ms (clipped)' or 'lost (why)'."""
    if r.lost:
        return f"lost ({r.lost})"
    return f"in {ms(r.recovery.settle_time)} ms" + (" (clipped)" if r.metrics["clipped"] else "")


def _times(name: str, scenarios=PERTURBATIONS, variant: str = "") -> str:
    return ", ".join(f"{LABELS[s]} {_phrase(run(name, s, variant=variant))}" for s in scenarios)


def _below(x: float, limit: float = 1e-12) -> str:
    """A round-off-sized quantity in words: 'below 1e-12', else its value."""
    return f"below {limit:.0e}" if x < limit else f"{x:.0e}"


def _deg(x: float) -> float:
    return math.degrees(float(x))


def _mean_tail(r, state: str) -> float:
    return r.metrics["disturbed"][state]["final_mean"]


def _peak_disturbed(r, state: str) -> float:
    return r.metrics["disturbed"][state]["peak"]


# -- the blocks ----------------------------------------------------------------------------------

def perturbations_table() -> str:
    """Every default design from the six standard perturbations."""
    names = DEFAULT_DESIGNS
    lines = ["| scenario | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for s in PERTURBATIONS:
        lines.append(f"| {LABELS[s]} | " + " | ".join(settle(run(n, s)) for n in names) + " |")
    lost = [f"{n} in {LABELS[s]}" for n in names for s in PERTURBATIONS if run(n, s).lost]
    lines += ["", ("Lost: " + "; ".join(lost) + "." if lost else
                   "Every design recovers from every perturbation.")]
    return "\n".join(lines)


def lqr_block() -> str:
    from design.verify import SCENARIOS
    rows = ["| scenario | back within 2° (or 0.02 m/s) and staying | peak | commands clipped |", "|---|---|---|---|"]
    for s in PERTURBATIONS:
        r = run("lqr", s)
        key = next(iter(SCENARIOS[s]))
        peak = r.metrics[key]["peak"]
        peak_text = f"{peak:.0f}°" if key in ("phi", "theta", "psi") else f"{peak:.2g} m/s"
        rows.append(f"| {LABELS[s]} | {settle(r, '')} | {peak_text} | {'yes' if r.metrics['clipped'] else 'no'} |")
    p, rl = run("lqr", "pitch40"), run("lqr", "roll100")
    text = ["\n".join(rows), ""]
    flies = "Real flies correct 40° of pitch in 29 ± 8 ms with 10 ms latency (Whitehead et al. 2015) and up to " \
            "100° of roll in 30 ± 7 ms with ~5 ms latency (Beatus et al. 2015)."
    if not p.lost and not rl.lost:
        flies += (f" This LQR is {p.recovery.settle_time / 29e-3:.1f} times slower in pitch and "
                  f"{rl.recovery.settle_time / 30e-3:.1f} times slower in roll.")
    soft = run("lqr_effort_0.1", "roll100")
    flies += (" With more aggressive weights (effort 0.1) roll 100° is " + _phrase(soft) +
              (f", pitch 40° {_phrase(run('lqr_effort_0.1', 'pitch40'))}."))
    text.append(flies)
    return "\n".join(text)


def hinf_block() -> str:
    c = design("hinf").certificate
    ten = design("hinf_10pct").certificate
    lines = [f"With the measured bound (effort {c['effort']:g}), Drosophila: γ optimal {c['gamma_optimal']:.3f}, "
             f"γ = {c['gamma']:.3f} (achieved {c['achieved_hinf_norm']:.3f}), spectral radius {c['value']:.4f}; "
             f"with the assumed 10% bound, whose torque channels are {0.1 / max(_torque_bound_fractions().values()):.1f}–"
             f"{0.1 / min(_torque_bound_fractions().values()):.1f} times the measured ones, γ = {ten['gamma']:.3g}, "
             f"spectral radius {ten['value']:.4f}. On the flapping FMU:", "",
             "| scenario | LQR | H∞, measured bound | H∞, assumed 10% bound |", "|---|---|---|---|"]
    for s in PERTURBATIONS:
        lines.append(f"| {LABELS[s]} | " + " | ".join(settle(run(n, s)) for n in ("lqr", "hinf", "hinf_10pct")) + " |")
    return "\n".join(lines)


def unsteady_bound_block() -> str:
    from . import analysis
    rep = analysis.unsteady_report(SPECIES)
    keys = list(rep["bound"])
    short = [k.replace("dist_force_", "F_").replace("dist_torque_", "M_") for k in keys]
    names = {"rotational_circulation": "rotational circulation", "added_mass": "added mass",
             "wake_capture": "wake-capture proxy"}
    lines = ["| terms | " + " | ".join(short) + " |", "|---" * (len(keys) + 1) + "|"]
    for terms, row in rep["terms"].items():
        label = names.get(terms, "all three")
        lines.append(f"| {label} | " + " | ".join(f"{row['bound_over_reference'][k]:.4f}" for k in keys) + " |")
    lines.append("| **bound** | " + " | ".join(f"**{rep['bound_over_reference'][k]:.4f}**" for k in keys) + " |")
    _, sp = fly()
    weight = sp.mass * sp.gravity
    am = rep["terms"]["added_mass"]
    at_trim = max(abs(am["at_trim"][k]) / (weight * (sp.wing_length if "torque" in k else 1.0)) for k in keys)
    wake_lift = -rep["terms"]["wake_capture"]["at_trim"]["dist_force_z"] / weight
    torque = [rep["bound_over_reference"][k] for k in keys if "torque" in k]
    lines += ["",
              "- The added mass moves no stroke average at trim (the body at rest: its force is −d/dt of a periodic "
              f"fluid impulse; here {'below 1e-5' if at_trim < 1e-5 else f'{at_trim:.1e}'} of weight (× wing length)). "
              "With the body moving it "
              "does, through the terms of the turning and moving body frame, −ω × P and Munk's −(v + ω × r) × P "
              f"(docs/model.md, \"Added mass and the stability derivatives\"): over the envelope they reach "
              f"{100 * am['bound_over_reference']['dist_torque_x']:.1f}% and "
              f"{100 * am['bound_over_reference']['dist_torque_y']:.1f}% of weight × wing length in roll and pitch.",
              f"- The wake proxy adds {100 * wake_lift:.1f}% of the weight in lift at trim: a constant offset, which a "
              "trimmed controller sees as a vertical force; that is most of the F_z bound. It depends on the "
              f"assumed gain ({sp.values.get('wake_capture_gain', float('nan')):g}) roughly linearly.",
              f"- The torque bounds are {100 * min(torque):.1f}–{100 * max(torque):.1f}% of weight × wing length, "
              f"at most {max(torque) / 0.1:.2f} of the 10% assumed by `--disturbance-fraction 0.1`."]
    return "\n".join(lines)


SPLIT_RUNS = ("pitch40", "roll100", "unsteady_pitch40", "bound_all_steps", "roll_torque_step", "pitch_torque_step")
SPLIT_RUN_LABELS = {**LABELS, "unsteady_pitch40": "pitch 40°, unsteady terms on", "bound_all_steps": "all channels at the bound",
                    "roll_torque_step": "roll torque 10% of weight × R", "pitch_torque_step": "pitch torque 10%"}


def unsteady_split_block() -> str:
    """The wide bound split (pyfmu.analysis.unsteady_split_report), the derivative change, and the
    designs against each bound with their closed loops on the FMU's unsteady maps."""
    from design.unsteady_check import unsteady_stability
    from . import analysis
    rep, narrow = analysis.unsteady_split_report(SPECIES), analysis.unsteady_report(SPECIES)
    keys = list(narrow["bound"])
    short = [k.replace("dist_force_", "F_").replace("dist_torque_", "M_") for k in keys]
    rows = (("narrow bound (`--bound narrow`, default)", narrow["bound_over_reference"]),
            ("wide, the whole difference (`--bound wide-total`)", rep["total_bound_over_reference"]),
            ("wide, of it the trim bias", rep["bias_largest_over_reference"]),
            ("wide, the remainder beyond bias and derivative change", rep["remainder_bound_over_reference"]),
            ("**wide, additive: bias + remainder (`--bound wide`)**", rep["additive_bound_over_reference"]))
    lines = ["| bound | " + " | ".join(short) + " |", "|---" * (len(keys) + 1) + "|"]
    lines += [f"| {label} | " + " | ".join(f"{row[k]:.4f}" for k in keys) + " |" for label, row in rows]
    rel = [g["relative_derivative_change"] for g in rep["per_gain_set"]]
    spans = ", ".join(f"{k} {_m(100 * min(r[k] for r in rel), '+.0f')}…{_m(100 * max(r[k] for r in rel), '+.0f')}%"
                      for k in rel[0])
    lines += ["", f"Measured on {rep['envelope_points']} envelope points and {rep['derivative_points']} "
              f"central-difference points, at each of {rep['gain_sets']} gain sets (the nominal gains and the 8 corners "
              "of their ranges), with the quasi-steady loads at the same points. The derivative change, relative to "
              f"the quasi-steady derivative, from the least to the largest over the gain sets: {spans}.", ""]
    maps = analysis.unsteady_maps(SPECIES, None, DELAY)
    names = (("hinf", "narrow"), ("hinf_wide", "wide"), ("hinf_wide_total", "wide-total"), ("hinfsyn", "narrow"),
             ("hinfsyn_wide", "wide"), ("hinfsyn_wide_total", "wide-total"), ("peak", "narrow"))
    lines += ["| design | bound | certificate | spectral radius on the 9 unsteady maps (largest) |", "|---|---|---|---|"]
    for name, kind in names:
        ctrl, why = attempt(name)
        label = name.split("_")[0]
        if ctrl is None:
            lines.append(f"| {label} | {kind} | refused: {why} | |")
            continue
        c = ctrl.certificate
        if "gamma" in c:
            what = f"γ = {c['gamma']:.3g} (achieved {c['achieved_hinf_norm']:.3g})"
        else:
            g = c["guaranteed_bound_display"]
            what = f"guaranteed θ {g['theta']:.1f}°, φ {g['phi']:.1f}°, w {g['w']:.3f} m/s"
        radius = unsteady_stability(ctrl, [m for _, m in maps])["max_spectral_radius"]
        lines.append(f"| {label} | {kind} | {what} | {radius:.4f} |")
    # the same check on the averaged model: the derivative change measured at the quasi-steady trim
    from design.hinf import hinf
    A, T = averaged_plant(), period()
    perturbed = analysis.perturbed_averaged_plants(SPECIES)
    labels = [str(c["gains"]) for c in analysis.derivative_changes(SPECIES)]
    averaged = []
    for kind in ("narrow", "wide"):
        check = unsteady_stability(hinf(A, T, delay=DELAY, disturbance_bound=bound(None, kind)), perturbed, labels)
        worst = int(np.argmax(check["spectral_radius"]))
        averaged.append(f"{kind} {check['max_spectral_radius']:.4f} (at {labels[worst]})")
    lines += ["", "The same check on the averaged model, whose derivative change is measured at the quasi-steady "
              "trim (where the augmented fly is not in equilibrium: the wake proxy's extra lift raises the control "
              "derivatives there), for hinf made on the averaged model: largest spectral radius "
              + ", ".join(averaged) + ". The maps are each at their own trim on the flapping orbit, where the "
              "augmented fly is in equilibrium.", "", "On the flapping FMU (`verify`, 120 wingbeats):", ""]
    for name in ("hinf_wide", "hinfsyn_wide"):
        def phrase(r, recovery):
            if r.lost:
                return f"lost ({r.lost})"
            if recovery and not math.isfinite(r.recovery.settle_time):
                return "not back within 2° by the end (not tumbled)"
            return _phrase(r) if recovery else "held"
        runs = ", ".join(f"{SPLIT_RUN_LABELS[s]} {phrase(run(name, s), s in ('pitch40', 'roll100', 'unsteady_pitch40'))}"
                         for s in SPLIT_RUNS)
        lines.append(f"- {name.replace('_wide', '')}, `--bound wide`: {runs}.")
    return "\n".join(lines)


def unsteady_fct_block() -> str:
    from . import analysis
    rep = analysis.unsteady_report(SPECIES)
    ratios = rep["slope_over_quasi_steady"]
    names = {"rotational_circulation": "rotational circulation", "added_mass": "added mass",
             "wake_capture": "wake proxy"}
    _, sp = fly()
    lines = ["| setup | terms | roll L_p | pitch M_q | yaw N_r |", "|---|---|---|---|---|"]
    setups = (("robotic_wing", "robotic wing (stroke plane turning about the wing root, hinge_height 0)"),
              ("body", f"free body (hinges {sp.hinge_height * 1e3:.2f} mm above the CG)"))
    for setup, label in setups:
        first = True
        for terms, r in ratios[setup].items():
            if terms == "quasi-steady":
                continue
            lines.append(f"| {label if first else ''} | {names.get(terms, 'all three')} | {r['L_p']:.3f} | "
                         f"{r['M_q']:.3f} | {r['N_r']:.3f} |")
            first = False
    all3 = " + ".join(("rotational_circulation", "added_mass", "wake_capture"))
    robot, body = ratios["robotic_wing"][all3]["M_q"], ratios["body"][all3]["M_q"]
    rc = ratios["body"]["rotational_circulation"]["M_q"]
    larger = max(("L_p", "M_q", "N_r"), key=lambda k: ratios["robotic_wing"][all3][k])
    lines += ["",
              f"On the robotic wing, all three terms raise the pitch FCT by {100 * (robot - 1):.0f}%"
              + (" (the most of the three axes), as the paper found." if larger == "M_q" else
                 f" ({larger} rises more), where the paper found pitch most underestimated.")
              + " On the free body the rotational circulation of the body's own pitch rate (it adds q·e_s to the "
              "wing's rotation about its span) acts through the hinge height above the CG against the damping: "
              f"with it alone the pitch FCT is {rc:.2f} of the quasi-steady one, with all three {body:.2f}. The hinge "
              "height is an estimate fitted to Table 3 (docs/species_sources.md), so this is a model finding, not a "
              "measured one."]
    return "\n".join(lines)


def lmi_block() -> str:
    c = design("lmi").certificate
    cone = design("lmi_cone").certificate
    free_roll = run("lmi", "roll100", variant="unlimited")
    worst_plain = worst_damping(design("lmi"))
    return "\n".join([
        f"Drosophila, σ = {c['decay_rate']:g}/s: spectral radius {c['value']:.4f} (required {c['required_radius']:.4f}), "
        f"peak command over the ellipsoid {c['peak_command_over_ellipsoid']:.3f} of its range; on the flapping FMU: "
        f"{_times('lmi')}. Roll 100° starts outside the ellipsoid: its virtual commands are held at their ranges "
        f"(\"Large perturbations\" below); without that hold the linear law's roll 100° is {_phrase(free_roll)}. "
        "It is slower than the LQR and H∞ designs because the input limits hold on the whole ellipsoid, not "
        "just on the way.",
        "",
        f"Damping cone, ζ = 0.5: the least damping of the closed-loop modes is {cone['worst_damping_ratio']:.3f} "
        f"(sector half-angle {cone['damping_sector_half_angle_deg']:.1f}°; without the cone "
        f"{worst_plain:.3f}), spectral radius {cone['value']:.4f}; "
        f"{_times('lmi_cone', ('pitch40', 'roll30'))} (no cone: {_times('lmi', ('pitch40', 'roll30'))})."])


def worst_damping(ctrl) -> float:
    """The least damping ratio of the closed loop of a discrete design on its exact delayed
    model, s = ln(z)/T (as design.lmi's check)."""
    from design.scaled import closed_loop_on_delayed_model
    plant = sampled_plant()
    z = np.linalg.eigvals(closed_loop_on_delayed_model(ctrl, plant))
    s = np.log(z[np.abs(z) > 1e-12].astype(complex)) / ctrl.sample_time
    return float(np.min(-s.real / np.abs(s)))


def _authority(state: str, virtual: str) -> float:
    """Angular acceleration [rad/s²] of the full range of one virtual control (averaged model)."""
    from design.lqr import CONTROL_RANGE
    from design.mixer import VIRTUAL, mixer_matrix
    A = averaged_plant()
    Bv = np.asarray(A.B) @ mixer_matrix(A.inputs)
    return float(abs(Bv[A.states.index(state), VIRTUAL.index(virtual)]) * CONTROL_RANGE[virtual])


def inertia() -> dict:
    """Ixx, Iyy, Izz, Ixz [kg m²] of the species (body axes, as the FMU's parameters)."""
    from . import analytic
    v = analytic._values(fly()[1])
    return {k: v[k] for k in ("Ixx", "Iyy", "Izz", "Ixz")}


def _torque_fraction_of_offset_range() -> float:
    """10% of weight x wing length over the pitch torque of the full stroke-offset range."""
    _, sp = fly()
    return 0.1 * sp.mass * sp.gravity * sp.wing_length / (inertia()["Iyy"] * _authority("q", "collective_offset"))


def stress_block() -> str:
    """The 10%-of-weight stress scenarios for the LQR, H-infinity and LMI designs."""
    def tilt(name):
        r = run(name, "side_force_step")
        return f"{_m(_mean_tail(r, 'phi'), '.1f')}°"

    def line(name):
        ps, rs = run(name, "pitch_torque_step"), run(name, "roll_torque_step")
        out = []
        for r, label, st in ((ps, "the pitch step", "theta"), (rs, "the roll step", "phi")):
            if r.lost:
                out.append(f"{label} is lost ({r.lost})")
            else:
                out.append(f"{label} peaks at {_peak_disturbed(r, st):.1f}° and leaves {_m(_mean_tail(r, st), '.1f')}°")
        side = run(name, "side_force_step")
        out.append("the side force " + (f"is lost ({side.lost})" if side.lost else f"tilts the fly by {tilt(name)}"))
        return f"{name}: " + ", ".join(out)
    return ("Drosophila, mean over the last 10 periods: " + "; ".join(line(n) for n in ("lqr", "hinf", "lmi"))
            + f". 10% of weight × wing length is {_torque_fraction_of_offset_range():.2f} of the pitch torque of the "
            "full stroke-offset range (averaged model), so these are hard, and without integral action a constant "
            "torque leaves an attitude offset. The measured torque bound (above) is at most "
            f"{max(v for k, v in _torque_bound_fractions().items()) / 0.1:.2f} of these torques.")


def _torque_bound_fractions() -> dict:
    from . import analysis
    rep = analysis.unsteady_report(SPECIES)
    return {k: v for k, v in rep["bound_over_reference"].items() if "torque" in k}


def at_bound_block() -> str:
    r_all, r_lift, r_pitch = (run("lqr", s, wingbeats=100) for s in ("bound_all_steps", "bound_lift_step",
                                                                     "bound_pitch_torque_step"))
    clipped = any(r.metrics["clipped"] for r in (r_all, r_lift, r_pitch, run("lqr", "bound_sines", wingbeats=100)))
    return (f"Drosophila, LQR, 100 wingbeats: all steps together θ peaks at {_peak_disturbed(r_all, 'theta'):.1f}° "
            f"(settles at {_m(_mean_tail(r_all, 'theta'), '.1f')}°), ψ at {_peak_disturbed(r_all, 'psi'):.1f}°; the lift step "
            f"moves the fly by {abs(_mean_tail(r_lift, 'z')) * 1e3:.1f} mm in z; the pitch-torque step leaves θ "
            f"{_m(_mean_tail(r_pitch, 'theta'), '.1f')}°; " + ("a command is clipped." if clipped else "no command is clipped."))


def unsteady_block() -> str:
    h, p, r = run("lqr", "unsteady_hover"), run("lqr", "unsteady_pitch40"), run("lqr", "unsteady_roll30")
    z = h.states["z"]
    return (f"LQR, hovering: the fly is lifted {-z[-1] * 1e3:.1f} mm (z down) and pitched by up to "
            f"{_deg(np.max(np.abs(h.states['theta']))):.1f}°; 40° of pitch is back within its band "
            f"in {ms(p.metrics['theta']['settle_time_s'])} ms ({p.metrics['theta']['final_error']:.1f}° left at the end), "
            f"30° of roll in {ms(r.metrics['phi']['settle_time_s'])} ms; by the full criterion "
            + ", ".join(f"{lab} {('held' if not x.lost else 'lost: ' + x.lost)}" for lab, x in
                        (("hover", h), ("pitch 40°", p), ("roll 30°", r))) + ".")


def integral_block() -> str:
    """Integral action: the spectral radii, the integral-time sweep and the disturbance table."""
    plain, integ = design("lqr").certificate, design("lqr_integral").certificate
    sweep = []
    for ti in (0.5, 0.2, 0.1):
        name = "lqr_integral" if ti == 0.1 else f"lqr_integral_{ti:g}"
        r = run(name, "side_force_step", wingbeats=200)
        sweep.append(f"T_i = {ti:g} s leaves {abs(_mean_tail(r, 'y')) * 1e3:.2g} mm")
    fast = run("lqr_integral_0.05", "side_force_step", wingbeats=200)
    side_slow = run("lqr_integral_0.05", "sideways")
    side = run("lqr_integral", "sideways")
    lines = [f"The DARE and its certificate are as without integrators (Drosophila: spectral radius {integ['value']:.4f} against "
             f"{plain['value']:.4f} without). On the FMU, side-force step, 200 wingbeats: " + ", ".join(sweep)
             + f" (y, mean of the last 10 periods); 0.05 s leaves {abs(_mean_tail(fast, 'y')) * 1e3:.2g} mm (peak "
             f"{_peak_disturbed(fast, 'y') * 1e3:.1f} mm) and the sideways-velocity recovery takes "
             f"{_phrase(side_slow)[3:] if not side_slow.lost else _phrase(side_slow)} against "
             f"{_phrase(side)[3:] if not side.lost else _phrase(side)} at 0.1 s.", "",
             "| disturbance (from t = 0) | LQR: position offset (peak) | LQR + integral |", "|---|---|---|"]
    labels = {"side_force_step": ("side force 10%", "y"), "roll_torque_step": ("roll torque 10%", "y"),
              "pitch_torque_step": ("pitch torque 10%", "x"), "yaw_torque_sine": ("yaw torque 10 Hz", "x")}
    for s, (label, axis) in labels.items():
        cells = []
        for name in ("lqr", "lqr_integral"):
            r = run(name, s, wingbeats=200)
            cells.append(("**lost** " if r.lost else "") + f"{axis} {_m(_mean_tail(r, axis) * 1e3, '.3g')} mm "
                         f"({_peak_disturbed(r, axis) * 1e3:.2g})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    sf, pt = run("lqr_integral", "side_force_step", wingbeats=200), run("lqr_integral", "pitch_torque_step", wingbeats=200)
    lines += ["", f"The attitude the fly needs under a disturbance stays: φ = {_m(_mean_tail(sf, 'phi'), '.1f')}° under the "
              f"side force (−atan 0.1 = {_m(-math.degrees(math.atan(0.1)), '.1f')}°), θ = {_m(_mean_tail(pt, 'theta'), '.1f')}° under "
              "the pitch torque."]
    att = design("lqr_attitude").certificate
    pa, pp = run("lqr_attitude", "pitch_torque_step", wingbeats=200), run("lqr", "pitch_torque_step", wingbeats=200)
    lines += ["", f"With the attitude integrated instead (`--integral attitude`: θ, ψ; spectral radius {att['value']:.4f}) "
              f"the pitch torque leaves θ = {_m(_mean_tail(pa, 'theta'), '.2f')}° (the LQR without integrators: "
              f"{_m(_mean_tail(pp, 'theta'), '.1f')}°) and x {_m(_mean_tail(pa, 'x') * 1e3, '.3g')} mm."]
    return "\n".join(lines)


def continuous_lqr_block() -> str:
    from design.compare import continuous_vs_discrete_lqr
    from design.lqr import lqr
    from design.verify import SCENARIOS, orbit_reference, simulate_closed_loop
    fmu, sp = fly()
    A, T = averaged_plant(), period()
    ref = orbit_reference(fmu, A.trim_inputs, sp.wing_length)
    rows = ["| design | spectral radius | pitch 40° | roll 30° | yaw 30° |", "|---|---|---|---|---|"]
    scen = ("pitch40", "roll30", "yaw30")
    for delay, tag in ((DELAY, "5 ms delay"), (0.0, "no delay")):
        res = continuous_vs_discrete_lqr(A, T, delay)
        for label, out in (("continuous LQR, sampled", res["continuous, sampled"]),
                           ("discrete delay-aware LQR" if delay else "discrete LQR", res["discrete, delay-aware"])):
            runs = [simulate_closed_loop(out["controller"], fmu, ref, SCENARIOS[s], wingbeats=WINGBEATS, name=s)
                    for s in scen]
            rows.append(f"| {label}, {tag} | {out['spectral_radius']:.4f} | " + " | ".join(settle(r) for r in runs) + " |")
    cont = lqr(A, None)
    ev = np.linalg.eigvals(np.asarray(A.A) - np.asarray(A.B) @ cont.mixer @ cont.K[:, :len(A.states)])
    fastest = ev[np.argmin(ev.real)]
    nyquist = math.pi / T
    omega = 280.0
    return "\n".join(rows + ["", f"(The averaged model, `--model averaged`, flown against the orbit at its trim; "
                             "(c): commands clipped.) "
                             f"The continuous design's fastest closed-loop pole ({_m(fastest.real, '.0f')} /s) is beyond the "
                             f"Nyquist frequency of a once-per-wingbeat controller (π/T = {nyquist:.0f} rad/s): the hold "
                             f"alone destabilizes it; the delay, {math.degrees(DELAY * omega):.0f}° of phase at "
                             f"{omega:.0f} rad/s, makes it worse."])


def hinfsyn_block() -> str:
    """hinfsyn's certificates (measured and 10% bound) and its closed loops."""
    m, t = design("hinfsyn").certificate, design("hinfsyn_10pct").certificate
    lines = ["| | measured bound (CLI default) | assumed 10% bound |", "|---|---|---|",
             f"| γ optimal / γ / achieved | {m['gamma_optimal']:.3g} / {m['gamma']:.3g} / {m['achieved_hinf_norm']:.3g} | "
             f"{t['gamma_optimal']:.3g} / {t['gamma']:.3g} / {t['achieved_hinf_norm']:.3g} |",
             f"| spectral radius, exact delayed model | {m['value']:.4f} | {t['value']:.4f} |",
             f"| controller's own spectral radius | {m['controller_spectral_radius']:.3f}"
             + (" (unstable, as central H∞ controllers often are)" if not m["controller_stable"] else "")
             + f" | {t['controller_spectral_radius']:.3f} |",
             f"| anti-windup loop's spectral radius | {m['anti_windup_spectral_radius']:.3f} | "
             f"{t['anti_windup_spectral_radius']:.3f} |",
             "", f"Controller order {m['controller_order']}; the w-plane and the discrete weighted loop's norms "
             f"agree to {_below(abs(m['achieved_hinf_norm'] - m['achieved_hinf_norm_discrete']) / m['achieved_hinf_norm'])}.",
             ]
    return "\n".join(lines)


def hinfsyn_fmu_block() -> str:
    names = ("lqr", "hinfsyn", "hinfsyn_10pct")
    lines = ["| scenario | LQR | H∞ output feedback, measured bound | H∞ output feedback, 10% bound |",
             "|---|---|---|---|"]
    for s in PERTURBATIONS:
        lines.append(f"| {LABELS[s]} | " + " | ".join(settle(run(n, s)) for n in names) + " |")
    hover = run("hinfsyn", "hover", variant="noise")
    att = max(float(np.sqrt(np.mean(np.degrees(hover.states[s]) ** 2))) for s in ("phi", "theta", "psi"))
    pos = max(float(np.sqrt(np.mean(hover.states[s] ** 2))) for s in ("x", "y"))
    noisy = run("hinfsyn", "pitch40", variant="noise")
    sf, pt = run("hinfsyn", "side_force_step"), run("hinfsyn", "pitch_torque_step")
    lines += ["", "With the sensor noise on (`simulate_closed_loop(..., sensor_noise=..., seed=...)`, off by "
              f"default), hovering ({WINGBEATS} wingbeats, seed 0): the attitude jitters by up to {att:.1f}° RMS and "
              f"x, y by up to {pos * 1e3:.1f} mm RMS, so the 2° band is no longer a fair settling criterion (pitch 40° "
              f"with noise: {_phrase(noisy)}). Under the disturbance steps the output feedback behaves like the state "
              f"feedbacks (side force: φ {_m(_mean_tail(sf, 'phi'), '.1f')}°, y {_m(_mean_tail(sf, 'y') * 1e3, '.1f')} mm "
              f"at the end; pitch torque: θ {_m(_mean_tail(pt, 'theta'), '.1f')}°)."]
    return "\n".join(lines)


def blocks_block() -> str:
    """The decoupled blocks of the exact discrete design model, on the map and on the averaged model."""
    from design.lqr import bryson_weights, disturbance_scale
    from design.lmitools import decoupled_blocks
    from design.mixer import VIRTUAL
    from design.scaled import scaled_model
    lines = ["| model | block: body states | virtual controls | disturbance channels | size |", "|---|---|---|---|---|"]
    couplings = {}
    for label, plant in (("one-wingbeat map", sampled_plant()), ("averaged", averaged_plant())):
        x_scale, v_scale = bryson_weights(plant.states, VIRTUAL)
        sm = scaled_model(plant, period(), DELAY, x_scale, v_scale, disturbance_scale(plant, bound(), "docs"))
        blocks = decoupled_blocks(sm.F, sm.G, sm.Gw)
        n = len(plant.states)
        inside = np.zeros_like(sm.F, dtype=bool)
        for b in blocks:
            inside[np.ix_(b.states, b.states)] = True
            short = {"dist_force_": "F_", "dist_torque_": "M_"}
            dist = [plant.disturbances[d] for d in b.disturbances]
            for a, c in short.items():
                dist = [d.replace(a, c) for d in dist]
            lines.append(f"| {label} | {', '.join(plant.states[i] for i in b.states if i < n)} | "
                         f"{', '.join(VIRTUAL[i] for i in b.inputs)} | {', '.join(dist)} | {len(b.states)} |")
        couplings[label] = float(np.max(np.abs(sm.F[~inside])) / np.max(np.abs(sm.F))) if np.any(~inside) else 0.0
    lines += ["", "The entries coupling the blocks are zero by symmetry up to the noise of the finite differences "
              f"(largest {_below(couplings['one-wingbeat map'])} of the largest entry on the map, "
              f"{_below(couplings['averaged'])} on the averaged model, scaled units; entries below 1e-8 count as none)."]
    return "\n".join(lines)


def robust_block() -> str:
    a = design("robust_averaged").certificate
    sa = a.get("sample", {})
    lines = [f"Drosophila, 5 ms delay, σ = {a['decay_rate']:g}/s (ρ = {a['required_radius']:.4f}), no input limits "
             "(the default):", "",
             "| quantity | value |", "|---|---|",
             f"| nominal spectral radius | {a['value']:.3f} |",
             f"| largest at the {a['constraint_points']} constraint points: spectral radius, contraction | "
             f"{a['constraint_points_max_spectral_radius']:.3f}, {a['constraint_points_max_contraction']:.4f} |"]
    if sa:
        lines.append(f"| random sample ({sa.get('points', '')}): spectral radius, contraction | "
                     f"{sa['max_spectral_radius']:.3f}, {sa['max_contraction']:.4f} |")
    lines += [f"| LMI margin (least over the blocks) | {a['margin']:.3g} |",
              f"| points added by the sample | {a['added_points']} |",
              "", "On the flapping FMU (flown against the orbit at the averaged trim, the virtual commands held "
              f"within their ranges): {_times('robust_averaged')}. With `--input-limits` the certificate also bounds the "
              "peak command over the ellipsoids (`hoverfmu design robust --model averaged --input-limits --json` prints it)."]
    return "\n".join(lines)


def lqr_delays_block() -> str:
    """The LQR over the declared delay range (``hoverfmu design lqr --integral attitude --delay-range``)."""
    c = design("lqr_delays").certificate
    maps, checks = len(c["spectral_radius_per_node"]), len(c["check_spectral_radius"])
    return (f"Drosophila, with its defaults: one gain over {maps} maps, checked at {checks} more; spectral radius "
            f"at most {c['value']:.4f} at the maps (asked: {c['required_radius_at_nodes']:.4f}, {c['decay_rate']:g}/s), "
            f"{max(c['check_spectral_radius']):.4f} at the check maps (the slowest decay "
            f"{c['slowest_decay_rate']:.2f}/s over both); internal delay {c['internal_delay_s'] * 1e3:.2f} ms; BFGS from the "
            f"LQR with effort {c['start_effort']:g} (cost {c['start_cost']:.4g} to {c['cost']:.4g}). On the nominal plant "
            f"(verify, {WINGBEATS} wingbeats, the file's {DELAY * 1e3:g} ms): {_times('lqr_delays')}; under the 10% "
            f"torque steps: roll {_held('lqr_delays', 'roll_torque_step', 'phi')}, pitch "
            f"{_held('lqr_delays', 'pitch_torque_step', 'theta')}.")


def _refusals(c: dict) -> str:
    """The rates a robust design on the maps refused, each with the block and why."""
    return "; ".join(f"{r['decay_rate']:g}/s, block {r['block']}: {r['outcome']}" for r in c["decay_rates_refused"]) or "none"


def robust_maps_block() -> str:
    """The robust design on the maps of the declared uncertainty (``hoverfmu design robust``)."""
    c = design("robust").certificate
    fam = c["family"]
    nodes = ", ".join(f"{d * 1e3:.2f}" for d in fam["delay_nodes_s"])
    lines = [f"Drosophila, `hoverfmu design robust` (its defaults; the nominal delay {DELAY * 1e3:g} ms): "
             f"{c['vertices']} vertex maps ({', '.join(fam['dominant'])} at both ends of its range at the delay "
             f"nodes {nodes} ms) and {c['remainder_plants']} remainder plants, "
             f"{fam['remainder_plants_at_other_phases']} of them at other sampling phases "
             f"({', '.join(f'{p:g}' for p in fam['sampling_phases'][1:])} of the wingbeat and the drawn plants' "
             "own):", "",
             "| quantity | value |", "|---|---|",
             f"| rates refused | {_refusals(c)} |",
             f"| certified decay rate | {c['decay_rate']:g}/s (ρ = {c['required_radius']:.4f} per wingbeat) |",
             f"| constraint points | {c['constraint_points']} ({c['vertices']} vertices and the remainder plants added) |"]
    from pyfmu.simulate import BODY_STATES
    for b in c["blocks"]:
        added = "; ".join(b["added_remainder_plants"]) or "none"
        body = [s for s in b["states"] if s in BODY_STATES]         # the block's lag and command states omitted
        lines.append(f"| added to block ({', '.join(body)}) | {added} |")
    lines += [f"| remainder plants, each in its own ellipsoid: worst contraction | "
              f"{c['remainder_max_contraction']:.4f} (ρ = {c['required_radius']:.4f}) |",
              f"| constraint points: worst contraction, spectral radius | {c['vertex_max_contraction']:.4f}, "
              f"{c['vertex_max_spectral_radius']:.4f} (the vertices) |",
              f"| peak command over the ellipsoids | {c['peak_command_over_ellipsoid']:.3f} of its range |",
              ""]
    free = design("robust_no_limits").certificate
    lines += [f"Without the input limits (`--no-input-limits`): rates refused {_refusals(free)}; certified "
              f"{free['decay_rate']:g}/s with {free['constraint_points']} constraint points.",
              "", f"On the nominal plant (verify, {WINGBEATS} wingbeats): {_times('robust')}; under the 10% torque "
              f"steps: roll {_held('robust', 'roll_torque_step', 'phi')}, pitch "
              f"{_held('robust', 'pitch_torque_step', 'theta')}."]
    return "\n".join(lines)


def _held(name: str, scenario: str, angle: str) -> str:
    """Verify's verdict under a persisting disturbance: held (lost only by a tumble), with the
    angle's peak."""
    r = run(name, scenario)
    peak = f"{_deg(np.max(np.abs(r.states[angle]))):.0f}°"
    return f"lost ({r.lost})" if r.lost else f"held (peak {peak})"


def sampled_block() -> str:
    """The LQR and LMI designs on the map beside the same designs on the averaged model."""
    pairs = (("lqr", "lqr_averaged"), ("lmi", "lmi_averaged"))
    lines = ["| scenario | LQR, map | LQR, averaged | LMI, map | LMI, averaged |", "|---|---|---|---|---|"]
    for s in PERTURBATIONS:
        lines.append(f"| {LABELS[s]} | " + " | ".join(settle(run(n, s)) for p in pairs for n in p) + " |")
    drift = run("lqr_averaged", "hover", wingbeats=40)
    lines += ["", f"Hovering undisturbed for 40 wingbeats, the averaged LQR ends {abs(drift.states['w'][-1]) * 1e3:.1f} mm/s "
              "off the orbit's w, the LQR on the map "
              + (lambda w: "below 0.1 mm/s" if w < 1e-4 else f"{w * 1e3:.1f} mm/s")(abs(run('lqr', 'hover', wingbeats=40).states['w'][-1]))
              + "."]
    return "\n".join(lines)


PEAK_OUTPUTS = ("phi", "theta", "psi", "u", "v", "w")


def _peak_rows(c) -> list[str]:
    g, w = c["guaranteed_bound_display"], c["worst_case_over_bound"]
    return ["| guaranteed bound | " + " | ".join(f"{g[s]:.3g}°" if s in ("phi", "theta", "psi") else f"{g[s]:.3g} m/s"
                                                 for s in PEAK_OUTPUTS) + " |",
            "| exact worst case on the design model / bound | " + " | ".join(f"{w[s]:.3f}" for s in PEAK_OUTPUTS) + " |"]


def peak_block() -> str:
    c = design("peak").certificate
    head = ["| output | " + " | ".join({"phi": "φ", "theta": "θ", "psi": "ψ"}.get(s, s) for s in PEAK_OUTPUTS) + " |",
            "|---" * (len(PEAK_OUTPUTS) + 1) + "|"]
    blocks = "; ".join(f"({', '.join(b['states'])}) α = {b['alpha']:.3f}" for b in c["blocks"])
    lines = [f"Spectral radius {c['value']:.4f}, peak command over the ellipsoid {c['peak_command_over_ellipsoid']:.4f} "
             f"of its range; blocks: {blocks}.", "", *head, *_peak_rows(c)]
    av = design("peak_averaged").certificate
    ablocks = "; ".join(f"({', '.join(b['states'])}) α = {b['alpha']:.3f}" for b in av["blocks"])
    lines += ["", "**The design on the averaged model** (`--model averaged`; tests keep it for comparison): spectral "
              f"radius {av['value']:.4f}, blocks: {ablocks}:", "", *head, *_peak_rows(av)]
    minus = run("peak_averaged", MINUS_ALL, wingbeats=150)
    lift = run("peak_averaged", "bound_lift_step", wingbeats=150)
    ratio = _deg(np.max(np.abs(minus.states["theta"]))) / av["guaranteed_bound_display"]["theta"]
    cut = float(np.min(minus.commands["stroke_amplitude_left"]) - minus.trim["stroke_amplitude_left"])
    on_map = run("peak", MINUS_ALL, wingbeats=150)
    ratio_map = _deg(np.max(np.abs(on_map.states["theta"]))) / c["guaranteed_bound_display"]["theta"]
    _, sp = fly()
    b = bound()
    weight = sp.mass * sp.gravity
    lines += ["", f"It holds on the continuous averaged plant but **not on the flapping FMU**: with every channel "
              f"at −bound (150 wingbeats) θ reaches {ratio:.3f} of its bound (the design on the map: {ratio_map:.3f}). "
              f"F_z at −bound ({100 * b['dist_force_z'] / weight:.1f}% of the weight, mostly the wake proxy's lift) makes "
              f"that controller cut the stroke amplitude by up to {abs(cut):.2f} rad; the averaged model gives no pitch "
              f"moment for it, yet on the FMU the F_z step alone pitches the fly by up to "
              f"{_deg(np.max(np.abs(lift.states['theta']))):.2f}°. That was the reason for the sampled model."]
    roll_acc, yaw_acc = b["dist_torque_x"] / inertia()["Ixx"], b["dist_torque_z"] / inertia()["Izz"]
    lines += ["", "The attitude bounds are large for a disturbance of "
              f"{100 * min(b['dist_torque_x'], b['dist_torque_y'], b['dist_torque_z']) / (weight * sp.wing_length):.1f}–"
              f"{100 * max(b['dist_torque_x'], b['dist_torque_y'], b['dist_torque_z']) / (weight * sp.wing_length):.1f}% "
              "of weight × wing length because the insect's inertia is small: the measured roll and yaw torques are "
              f"{roll_acc:.0f} and {yaw_acc:.0f} rad/s² of angular acceleration (torque over Ixx, Izz), "
              f"{100 * roll_acc / _authority('p', 'differential_amplitude'):.0f}% and "
              f"{100 * yaw_acc / _authority('r', 'differential_aoa'):.0f}% of the roll and yaw authority of the control "
              f"ranges (averaged model), and the delay plus a period ({(DELAY + period()) * 1e3:.1f} ms) passes before "
              "any correction acts; the worst case is a bang-bang torque at the closed loop's resonance."]
    return "\n".join(lines)


def large_block() -> str:
    from design.mixer import VIRTUAL
    pk, lq = design("peak"), design("lqr")

    def roll_to_yaw(ctrl):
        return abs(float(ctrl.K[VIRTUAL.index("differential_aoa"), ctrl.states.index("phi")])) * math.pi / 180
    out = []
    for name in ("robust", "peak"):
        r = run(name, "roll100", variant="unlimited")
        two = 3        # the samples of the first two wingbeats (and the start)
        out.append(f"{name} {'lost (' + r.lost + ')' if r.lost else 'recovered'}, largest roll "
                   f"{_deg(np.max(np.abs(r.states['phi']))):.0f}°"
                   + ("" if not r.metrics["clipped"] else ", commands clipped at the FMU's kinematic limits")
                   + f", |r| up to {np.max(np.abs(r.states['r'][:two])):.0f} rad/s in the first two wingbeats")
    return (f"Their roll-to-yaw gains are large (peak design {roll_to_yaw(pk):.3f} rad of differential AoA per degree "
            f"of roll, the LQR {roll_to_yaw(lq):.3f}), so at 100° of roll they command radians of differential AoA, "
            "and a yaw rate at that roll angle is a pitch rate of the body in space (θ̇ = q cos φ − r sin φ). "
            "Without their virtual limits, from 100° of roll: " + "; ".join(out) + ". With them (the delivered "
            "files): " + ", ".join(f"{n} {_phrase(run(n, 'roll100'))}" for n in ("lmi", "robust", "peak"))
            + ". LQR and H∞ have no such limits (their ranges are Bryson weights, not limits); from 100° of roll: "
            + ", ".join(f"{n} {_phrase(run(n, 'roll100'))}" for n in ("lqr", "hinf", "hinfsyn")) + ".")


def values() -> dict[str, float]:
    """The values docs/design.md marks with <!-- check: design.KEY --> (in the units printed there)."""
    from design import hinf as H, hinfsyn as HS, lqr as L, lqr_delays as LD, robust as R
    from . import analysis
    smp = analysis.sampled_report(SPECIES, delay=DELAY)
    T = period()
    orbit = smp["trim"]["states"] if "states" in smp["trim"] else {}
    lqr_c = design("lqr").certificate
    out = {
        "delay_ms": DELAY * 1e3, "period_ms": T * 1e3,
        "filter_ms": sampled_plant().input_time_constant * 1e3,
        "split_ms": smp["split"] * 1e3, "whole_periods": smp["whole_periods"],
        "gamma_factor": 1 + H.GAMMA_MARGIN, "gamma_margin_percent": 100 * H.GAMMA_MARGIN,
        "hinf_effort": H.DEFAULT_EFFORT, "hinfsyn_gamma_factor": HS.DEFAULT_GAMMA_FACTOR,
        "integral_time_s": L.DEFAULT_INTEGRAL_TIME,
        "lqr_slowest_rate": -math.log(lqr_c["value"]) / T,
        "robust_uncertainty_percent": 100 * R.DEFAULT_UNCERTAINTY, "robust_decay_rate": R.DEFAULT_DECAY_RATE,
        "drift_mm_s": -smp["averaged_trim_orbit_drift_m_s"]["z"] * 1e3,
        "drift_m_s": -smp["averaged_trim_orbit_drift_m_s"]["z"],
        "averaged_amplitude_deg": math.degrees(smp["averaged_trim_inputs"]["stroke_amplitude_left"]),
        "sampled_amplitude_deg": math.degrees(smp["trim"]["inputs"]["stroke_amplitude_left"]),
        "newton_iterations": smp["newton_iterations"], "map_fmu_runs": smp["fmu_runs"],
        "crossover_per_s": HS.SENSOR_NOISE["q"] / HS.SENSOR_NOISE["theta"],
        "crossover_hz": HS.SENSOR_NOISE["q"] / HS.SENSOR_NOISE["theta"] / (2 * math.pi),
        "hinfsyn_order": design("hinfsyn").certificate["controller_order"],
        "delays_effort": LD.DEFAULT_RANGE_EFFORT, "delays_seed": LD.DEFAULT_SEED,
        "delays_remainder": LD.DEFAULT_REMAINDER_SAMPLES, "delays_dominant": LD.DEFAULT_DOMINANT,
        "delays_node_ms": LD.NODE_SPACING * 1e3, "delays_decay_rate": LD.DEFAULT_RANGE_DECAY_RATE,
        "delays_phases": LD.DEFAULT_PHASES[0], "delays_phase_node_ms": LD.PHASE_NODE_SPACING * 1e3,
        "delays_peak_horizon": LD.DEFAULT_HORIZON, "delays_peak_weight": LD.DEFAULT_PEAK_WEIGHT,
        "delays_angle_limit_deg": math.degrees(LD.DEFAULT_ANGLE_LIMIT),
    }
    out.update({"orbit_u_mm_s": orbit["u"] * 1e3, "orbit_theta_deg": math.degrees(orbit["theta"]),
                "orbit_q": orbit["q"], "orbit_w_mm_s": orbit["w"] * 1e3, "wingbeats": WINGBEATS})
    rc = design("robust_averaged").certificate
    out.update({"robust_sample_points": rc["sample"]["points"], "robust_added_points": rc["added_points"]})
    A = averaged_plant()
    aero = [A.states.index(s) for s in ("u", "v", "w", "p", "q", "r")]
    Aa = np.asarray(A.A)[np.ix_(aero, aero)]
    out["robust_nonzero_derivatives"] = int(np.sum(np.abs(Aa) > 1e-9 * np.max(np.abs(Aa))))
    for s, tol in L.STATE_TOLERANCE.items():
        out[f"tolerance_{s}"] = math.degrees(tol) if s in ("phi", "theta", "psi") else (tol * 1e3 if s in "xyz" else tol)
    for v, rng in L.CONTROL_RANGE.items():
        out[f"range_{v}_deg"] = math.degrees(rng)
    for s, sigma in HS.SENSOR_NOISE.items():
        out[f"sigma_{s}"] = math.degrees(sigma) if s in ("phi", "theta", "psi") else (sigma * 1e3 if s in "xyz" else sigma)
    return out


BLOCKS = {"design_perturbations": perturbations_table, "design_lqr": lqr_block, "design_hinf": hinf_block,
          "design_unsteady_bound": unsteady_bound_block, "design_unsteady_fct": unsteady_fct_block,
          "design_unsteady_split": unsteady_split_block,
          "design_lmi": lmi_block, "design_stress": stress_block, "design_at_bound": at_bound_block,
          "design_unsteady_runs": unsteady_block, "design_integral": integral_block,
          "design_continuous_lqr": continuous_lqr_block, "design_hinfsyn": hinfsyn_block,
          "design_hinfsyn_fmu": hinfsyn_fmu_block, "design_blocks": blocks_block, "design_robust": robust_block,
          "design_robust_maps": robust_maps_block, "design_lqr_delays": lqr_delays_block,
          "design_sampled": sampled_block, "design_peak": peak_block, "design_large": large_block}


if __name__ == "__main__":
    import sys
    import time
    for name in sys.argv[1:] or BLOCKS:
        t = time.perf_counter()
        print(f"== {name}", flush=True)
        print(BLOCKS[name]() if name in BLOCKS else values())
        print(f"   ({time.perf_counter() - t:.1f} s)", flush=True)
