"""Reports of the hover analysis, as JSON-ready dicts (the CLI prints or dumps them).

Each function takes a species key or file; the FMU is built (or reused) for that species and
every number comes from it, except the paper's published values and, where present, the
analytic model (``pyfmu.analytic``), which are kept beside it for comparison.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from . import analytic, hover, paper, sampled, unsteady
from .averaged import AveragedModel
from .build import build_fmu
from .floquet import ORBIT_STATES, floquet
from .species import Species, load_species
from .tethered import stroke_average


@dataclass
class Analysis:
    species: Species
    fmu: Path
    model: AveragedModel
    trim: hover.Trim
    linear: hover.LinearModel


@lru_cache(maxsize=8)
def _analysis(species_key: str) -> Analysis:
    sp = load_species(species_key)
    fmu = build_fmu(sp)
    model = AveragedModel(fmu)
    tr = hover.trim(model)
    return Analysis(species=sp, fmu=fmu, model=model, trim=tr, linear=hover.linearize(model, tr))


def analysis(species: str | Path = "drosophila") -> Analysis:
    return _analysis(str(species))


def analytic_point(sp: Species) -> dict:
    """The analytic model's own trim: the stroke amplitude for weight at the species' AoA."""
    amplitude = analytic.trim_amplitude(sp, aoa=sp.aoa_down)
    return {"aoa": sp.aoa_down, "amplitude": amplitude, "frequency": sp.frequency}


def analytic_eigenvalues(sp: Species, variant: str) -> dict[str, np.ndarray]:
    pt = analytic_point(sp)
    return analytic.eigenvalues(sp, aoa=pt["aoa"], amplitude=pt["amplitude"], variant=variant)


def name_eigenvalues(eigs) -> dict[str, complex]:
    """Names as in :func:`pyfmu.hover.modes`: real roots by speed, one complex pair."""
    eigs = [complex(e) for e in eigs]
    real = sorted((e for e in eigs if abs(e.imag) <= 1e-9 * abs(e)), key=lambda e: -abs(e))
    out = {}
    for k, e in enumerate(real):
        if e.real > 0:
            out["divergence"] = e
        else:
            out["fast subsidence" if k == 0 else "slow subsidence" if k == len(real) - 1
                else "intermediate subsidence"] = e
    for e in eigs:
        if e.imag > 1e-9 * abs(e):
            out["oscillatory (unstable)" if e.real > 0 else "oscillatory (stable)"] = e
    return out


def _pairs(values) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in values]


def trim_report(species="drosophila") -> dict:
    a = analysis(species)
    return {"species": a.species.name, "inputs": a.trim.inputs, "states": a.trim.states,
            "residuals": a.trim.residuals, "solved_for": list(a.trim.free),
            "units": {"inputs": "FMU units (rad, Hz)", "residuals": "m/s2 (du, dv, dw), rad/s2 (dp, dq, dr)"}}


def linearize_report(species="drosophila") -> dict:
    a = analysis(species)
    return {"species": a.species.name, **a.linear.to_dict()}


def derivatives_report(species="drosophila") -> dict:
    a = analysis(species)
    J = hover.inertia_matrix(a.model)
    m, sp = a.model.parameters["mass"], a.species
    dim = hover.load_derivatives(a.linear, m, J)
    nd = hover.nondimensional(dim, m, a.model.parameters["gravity"], a.model.parameters["wing_length"],
                              a.trim.inputs["frequency"], a.trim.inputs["stroke_amplitude_left"])
    table = {k: {"fmu": dim[k], "fmu_nondimensional": nd[k]} for k in dim}
    try:
        pt = analytic_point(sp)
        for variant, key in (("paper", "analytic"), ("full", "analytic_full")):
            d = analytic.derivatives(sp, aoa=pt["aoa"], amplitude=pt["amplitude"], variant=variant)
            nd_a = hover.nondimensional(d, sp.mass, sp.gravity, sp.wing_length, pt["frequency"], pt["amplitude"])
            for k, val in d.items():
                if k in table:
                    table[k][key] = val
                    table[k][f"{key}_nondimensional"] = nd_a[k]
    except ValueError:
        pass
    return {"species": sp.name, "trim_inputs": a.trim.inputs, "derivatives": table,
            "control_derivatives": hover.control_derivatives(a.linear, m, J),
            "units": "X,Y,Z [N] and L,M,N [N m] per u,v,w [m/s] or p,q,r [rad/s]; controls per rad or Hz",
            "nondimensional_by": "forces m g, torques m g R, velocities 2 Phi R f, rates f"}


def _mode_dict(md: hover.Mode, f: float) -> dict:
    return {"name": md.name, "eigenvalue": [md.eigenvalue.real, md.eigenvalue.imag],
            "nondimensional": [md.eigenvalue.real / f, md.eigenvalue.imag / f],
            "time_constant_s": md.time_constant, "period_s": md.period,
            ("doubling_time_s" if md.unstable else "half_time_s"): md.time_to_double_or_half,
            "eigenvector": {k: [v.real, v.imag] for k, v in md.eigenvector.items()},
            "phase_deg": md.phase_deg}


def modes_report(species="drosophila") -> dict:
    a = analysis(species)
    f = a.trim.inputs["frequency"]
    out = {"species": a.species.name, "frequency": f}
    for plane, names in (("longitudinal", hover.LONGITUDINAL), ("lateral", hover.LATERAL)):
        ms = hover.modes(a.linear, names)
        entry = {"states": list(names), "fmu": _pairs([x for m in ms for x in
                                                      ([m.eigenvalue, m.eigenvalue.conjugate()] if m.period else [m.eigenvalue])]),
                 "fmu_modes": [_mode_dict(m, f) for m in ms]}
        try:
            for variant, key in (("paper", "analytic"), ("full", "analytic_full")):
                entry[key] = _pairs(analytic_eigenvalues(a.species, variant)[plane])
        except ValueError as exc:  # no analytic trim for this species
            entry["analytic_error"] = str(exc)
        others = paper.published_modes(a.species.key).get(plane) if a.species.key != "drosophila" else None
        if others:
            entry["published"] = [{"name": m["name"], "eigenvalue": list(m["eigenvalue"]), "status": m["status"],
                                   "source": m["source"]} for m in others]
        if a.species.key == "drosophila":
            published = []
            for row in paper.TABLE3[plane]:
                re, im = row["eigenvalue"]
                published += [[re, im], [re, -im]] if im else [[re, 0.0]]
            entry["paper"] = published
            entry["paper_source"] = paper.SOURCE
        out[plane] = entry
    return out


def table3_rows(report: dict) -> list[dict]:
    """The paper's Table 3 beside the analytic model (paper variant) and the FMU model, matched
    by mode name, with relative errors of the real and imaginary parts."""
    rows = []
    for plane in ("longitudinal", "lateral"):
        models = {"fmu": {m["name"]: complex(*m["eigenvalue"]) for m in report[plane]["fmu_modes"]}}
        if "analytic" in report[plane]:
            models["analytic"] = name_eigenvalues(complex(*p) for p in report[plane]["analytic"])
        for r in paper.TABLE3[plane]:
            pre, pim = r["eigenvalue"]
            row = {"plane": plane, "mode": r["mode"], "name": r["name"], "paper": [pre, pim]}
            for key, named in models.items():
                got = named.get(r["name"])
                if got is None:
                    continue
                row[key] = [got.real, abs(got.imag)]
                row[f"{key}_error_real"] = (got.real - pre) / abs(pre)
                row[f"{key}_error_imag"] = (abs(got.imag) - pim) / pim if pim else None
            rows.append(row)
    return rows


def floquet_report(species="drosophila") -> dict:
    """Floquet exponents of the flapping orbit beside the averaged model's eigenvalues, per plane
    (the monodromy matrix of the symmetric orbit splits into longitudinal and lateral blocks)."""
    a = analysis(species)
    fl = floquet(a.fmu, a.trim.inputs, a.species.wing_length)
    f = a.trim.inputs["frequency"]
    out = {"species": a.species.name, "period_s": fl.period, "orbit_start": fl.orbit_start,
           "closure": fl.closure, "fmu_runs": fl.runs, "states": list(ORBIT_STATES),
           "multipliers": _pairs(fl.multipliers), "monodromy": fl.monodromy.tolist()}
    for plane, names in (("longitudinal", hover.LONGITUDINAL), ("lateral", hover.LATERAL)):
        idx = [ORBIT_STATES.index(n) for n in names]
        block = fl.monodromy[np.ix_(idx, idx)]
        coupling = np.delete(fl.monodromy[idx, :], idx, axis=1)
        exponents = np.log(np.linalg.eigvals(block).astype(complex)) * f
        averaged = np.linalg.eigvals(a.linear.subsystem(names))
        rows, cols = linear_sum_assignment(np.abs(exponents[:, None] - averaged[None, :]))
        out[plane] = {
            "states": list(names), "coupling_to_other_plane": float(np.max(np.abs(coupling))),
            "comparison": [{"floquet_exponent": [float(exponents[i].real), float(exponents[i].imag)],
                            "averaged_eigenvalue": _pairs([averaged[j]])[0],
                            "relative_difference": float(abs(exponents[i] - averaged[j]) / abs(averaged[j])),
                            "eigenvalue_over_frequency": float(abs(averaged[j]) / f)}
                           for i, j in sorted(zip(rows, cols), key=lambda ij: averaged[ij[1]].real)]}
    return out


def fct_report(species="drosophila", frequencies=None, rates=np.linspace(-60, 60, 9),
               speeds=np.linspace(-0.1, 0.1, 9)) -> dict:
    """The paper's robotic-wing experiments on the tethered FMU at the trim kinematics:
    stroke-averaged torque against angular rate about each axis at several frequencies (FCT),
    the instantaneous torque over one wingbeat at 20 rad/s, and the stroke-averaged force
    against forward, lateral and vertical speed (FCF), with fitted slopes beside the analytic
    model's derivatives at the same kinematics (the FMU's kinematics, not the analytic trim)."""
    from .simulate import simulate
    a = analysis(species)
    base = a.trim.inputs
    if frequencies is None:  # around the trim frequency, which is among them
        frequencies = [round(base["frequency"] * k, 6) for k in (0.7, 0.85, 1.0, 1.15)]
    out = {"species": a.species.name, "trim_frequency": base["frequency"],
           "rates_rad_s": list(map(float, rates)), "axes": {},
           "speeds_m_s": list(map(float, speeds)), "translation": {}, "instantaneous": {}}
    for axis, name in enumerate(("roll", "pitch", "yaw")):
        per_f = {}
        for f in frequencies:
            torque = []
            for w in rates:
                omega = [0.0, 0.0, 0.0]
                omega[axis] = float(w)
                loads = stroke_average(a.fmu, frequency=f, rates=tuple(omega), inputs=base | {"frequency": f})
                torque.append(loads[("Mx", "My", "Mz")[axis]])
            per_f[str(f)] = {"torque_N_m": torque, "slope_N_m_s": float(np.polyfit(rates, torque, 1)[0])}
            for variant, key in (("paper", "analytic_slope_N_m_s"), ("full", "analytic_full_slope_N_m_s")):
                d = analytic.derivatives(a.species, aoa=base["aoa_down_left"], frequency=f,
                                         amplitude=base["stroke_amplitude_left"], variant=variant)
                per_f[str(f)][key] = d[("L_p", "M_q", "N_r")[axis]]
        out["axes"][name] = per_f
        period = 1 / base["frequency"]
        kw = dict(inputs=base, parameters={"tethered": True}, output_interval=period / 200,
                  outputs=[f"aero_torque_{'xyz'[axis]}", "stroke_angle_left"])
        turning = simulate(a.fmu, period, initial={("p", "q", "r")[axis]: 20.0}, **kw)
        still = simulate(a.fmu, period, **kw)
        torque = f"aero_torque_{'xyz'[axis]}"
        out["instantaneous"][name] = {"phase": (turning["time"] / period).tolist(),
                                      "torque_change_N_m": (turning[torque] - still[torque]).tolist(),
                                      "torque_at_rest_N_m": still[torque].tolist(),
                                      "stroke_angle_rad": still["stroke_angle_left"].tolist()}
    for axis, name in enumerate(("forward", "lateral", "vertical")):
        forces = []
        for s in speeds:
            vel = [0.0, 0.0, 0.0]
            vel[axis] = float(s)
            loads = stroke_average(a.fmu, frequency=base["frequency"], velocity=tuple(vel), inputs=base)
            forces.append([loads[k] for k in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")])
        forces = np.array(forces)
        out["translation"][name] = {
            "loads": forces.tolist(), "load_names": ["Fx", "Fy", "Fz", "Mx", "My", "Mz"],
            "slopes": {k: float(np.polyfit(speeds, forces[:, j], 1)[0])
                       for j, k in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz"))}}
        d = analytic.derivatives(a.species, aoa=base["aoa_down_left"], frequency=base["frequency"],
                                 amplitude=base["stroke_amplitude_left"], variant="full")
        s = "uvw"[axis]
        out["translation"][name]["analytic_slopes"] = {"Fx": d.get(f"X_{s}", 0.0), "Fy": d.get(f"Y_{s}", 0.0),
                                                      "Fz": d.get(f"Z_{s}", 0.0), "Mx": d.get(f"L_{s}", 0.0),
                                                      "My": d.get(f"M_{s}", 0.0), "Mz": d.get(f"N_{s}", 0.0)}
    return out


# ---------------------------------------------------------------- sensitivity to estimates

FMU_FIELDS = ("mass", "wing_length", "mean_chord", "r1_hat", "r2_hat", "hinge_height", "hinge_forward",
              "inertia_roll", "inertia_pitch", "inertia_yaw", "body_angle", "rotation_duration", "frequency",
              "stroke_amplitude")


def _eigen_by_mode(sp: Species, fmu: Path, values: dict) -> dict[str, complex]:
    """Eigenvalues by (plane, mode name) of the FMU model for a species with changed values."""
    from dataclasses import replace
    changed = replace(sp, values={**sp.values, **values})
    start = changed.fmu_start_values()
    params = {k: v for k, v in start.items() if not k.startswith(("stroke_", "aoa_", "frequency"))}
    commands = {k: v for k, v in start.items() if k.startswith(("stroke_", "aoa_", "frequency"))}
    with AveragedModel(fmu, parameters=params) as model:
        lin = hover.linearize(model, hover.trim(model, commands))
    out = {}
    for plane, names in (("longitudinal", hover.LONGITUDINAL), ("lateral", hover.LATERAL)):
        for m in hover.modes(lin, names):
            out[f"{plane}: {m.name}"] = m.eigenvalue
    return out


def sensitivity_report(species="drosophila", fields=None, rel_step=0.1) -> dict:
    """How each species value moves the FMU model's eigenvalues: the change of every eigenvalue
    for a change of one value by +-rel_step of itself (+-5% of the wing length for a length of
    0), half the difference of the two runs [1/s].  By default for the values the species
    file marks as estimates, and the uncertain roll inertia."""
    a = analysis(species)
    sp = a.species
    if fields is None:
        fields = sorted((set(sp.estimated) | {"inertia_roll"}) & set(FMU_FIELDS))
    base = _eigen_by_mode(sp, a.fmu, {})
    table = {}
    for name in fields:
        value = sp.values[name]
        step = rel_step * abs(value) if value != 0 else 0.05 * sp.wing_length
        plus = _eigen_by_mode(sp, a.fmu, {name: value + step})
        minus = _eigen_by_mode(sp, a.fmu, {name: value - step})
        table[name] = {"value": value, "step": step,
                       "delta_eigenvalue": {mode: [float((0.5 * (plus[mode] - minus[mode])).real),
                                                   float((0.5 * (plus[mode] - minus[mode])).imag)]
                                            for mode in base if mode in plus and mode in minus}}
    return {"species": sp.name, "fields": list(fields), "estimated": sorted(sp.estimated),
            "eigenvalues": {k: [v.real, v.imag] for k, v in base.items()}, "sensitivity": table}


@lru_cache(maxsize=8)
def _unsteady(species_key: str) -> dict:
    a = analysis(species_key)
    sp = a.species
    weight = sp.mass * sp.gravity
    ref = {k: weight if "force" in k else weight * sp.wing_length for k in unsteady.LOAD_NAMES}
    subsets = [(t,) for t in unsteady.TERMS] + [unsteady.TERMS]
    per_subset = {}
    quasi_steady = unsteady.envelope_loads(a.fmu, a.trim.inputs)
    for terms in subsets:
        rows = unsteady.load_differences(a.fmu, a.trim.inputs, terms, quasi_steady=quasi_steady)
        bound = unsteady.disturbance_bound(rows)
        per_subset[" + ".join(terms)] = {
            "bound": bound, "bound_over_reference": {k: bound[k] / ref[k] for k in bound},
            "worst_point": {k: max(rows, key=lambda r: abs(r[k]))["point"] for k in bound},
            "at_trim": {k: rows[0][k] for k in bound}}
    overall = {k: max(s["bound"][k] for s in per_subset.values()) for k in unsteady.LOAD_NAMES}
    # the counter-torque slopes of the free body (hinges above the CG) and of the paper's
    # robotic wing, whose stroke plane turns about the wing root (hinge_height 0)
    slopes, ratios = {}, {}
    for setup, params in (("body", {}), ("robotic_wing", {"hinge_height": 0.0})):
        s = {"quasi-steady": unsteady.counter_torque_slopes(a.fmu, a.trim.inputs, parameters=params)}
        for terms in subsets:
            s[" + ".join(terms)] = unsteady.counter_torque_slopes(a.fmu, a.trim.inputs, terms, parameters=params)
        slopes[setup] = s
        ratios[setup] = {name: {k: v[k] / s["quasi-steady"][k] for k in v} for name, v in s.items()}
    all_terms = " + ".join(unsteady.TERMS)
    return {"species": sp.name, "trim_inputs": a.trim.inputs,
            "envelope": [p[0] for p in unsteady.envelope(a.trim.inputs)],
            "terms": per_subset, "bound": overall,
            "bound_over_reference": {k: overall[k] / ref[k] for k in overall},
            "reference": {"force": "weight m g [N]", "torque": "weight x wing length [N m]"},
            "counter_torque_slopes_N_m_s": slopes, "slope_over_quasi_steady": ratios,
            "pitch_fct_larger_with_unsteady_terms": {setup: bool(r[all_terms]["M_q"] > 1.0) for setup, r in ratios.items()},
            "units": "bounds in N (forces) and N m (torques); slopes in N m s"}


def unsteady_report(species="drosophila") -> dict:
    """The unsteady terms measured against the quasi-steady model around hover: per term and
    together, the largest stroke-averaged load difference over the envelope
    (``pyfmu.unsteady.envelope``), the overall bound (the largest of them: the disturbance bound
    for ``design``), and the roll, pitch and yaw counter-torque slopes of each model against the
    paper's finding that the quasi-steady model underestimates the pitch FCT."""
    return _unsteady(str(species))


@lru_cache(maxsize=8)
def _wide(species_key: str) -> dict:
    a = analysis(species_key)
    sp = a.species
    ranges = {n: (sp.uncertainty[n].low, sp.uncertainty[n].high) for n in ("wake_capture_gain", "wake_capture_time",
                                                                           "pitch_axis") if n in sp.uncertainty}
    out = unsteady.wide_disturbance_bound(a.fmu, a.trim.inputs, ranges)
    weight = sp.mass * sp.gravity
    out["bound_over_reference"] = {k: v / (weight if "force" in k else weight * sp.wing_length)
                                   for k, v in out["bound"].items()}
    out["gain_ranges"] = {k: list(v) for k, v in ranges.items()}
    out["rates_rad_s"] = dict(unsteady.WIDE_RATES)
    return out


def wide_bound_report(species="drosophila") -> dict:
    """The unsteady terms' disturbance bound over the envelope the verification scenarios reach
    (``pyfmu.unsteady.wide_envelope``) and over the corners of the gains' declared ranges: what
    the designs' bound (``disturbance_bound``, the narrow envelope at the nominal gains) leaves out."""
    return _wide(str(species))


def _gain_ranges(sp: Species) -> dict[str, tuple[float, float]]:
    return {n: (sp.uncertainty[n].low, sp.uncertainty[n].high) for n in ("wake_capture_gain", "wake_capture_time",
                                                                         "pitch_axis") if n in sp.uncertainty}


# The derivatives the split reports as relative changes (load row, coordinate): the stability
# derivatives the robust design's groups scale and the control derivatives on the diagonal.
NAMED_DERIVATIVES = (("X", "u"), ("Y", "v"), ("Z", "w"), ("L", "p"), ("M", "q"), ("N", "r"), ("M", "u"), ("L", "v"),
                     ("X", "q"), ("Y", "p"), ("Z", "collective_amplitude"), ("L", "differential_amplitude"),
                     ("M", "collective_offset"), ("N", "differential_aoa"), ("X", "fore_aft_aoa"))
_LOAD_ROWS = ("X", "Y", "Z", "L", "M", "N")


@lru_cache(maxsize=8)
def _split(species_key: str) -> dict:
    a = analysis(species_key)
    sp = a.species
    ranges = _gain_ranges(sp)
    sets = [{}] + unsteady.gain_corners(ranges)
    out = unsteady.unsteady_split(a.fmu, a.trim.inputs, sets)
    weight = sp.mass * sp.gravity
    ref = np.array([weight] * 3 + [weight * sp.wing_length] * 3)
    coords = out["coordinates"]

    def loads(v):
        return dict(zip(unsteady.LOAD_NAMES, np.asarray(v, float).tolist()))
    J0 = out["J0"]
    relative = []
    for s in out["per_gain_set"]:
        relative.append({f"{r}_{c}": float(s["J"][_LOAD_ROWS.index(r), coords.index(c)]
                                           / J0[_LOAD_ROWS.index(r), coords.index(c)]) for r, c in NAMED_DERIVATIVES})
    largest = {k: max((rel[k] for rel in relative), key=abs) for k in relative[0]}     # signed
    return {"species": sp.name, "gain_ranges": {k: list(v) for k, v in ranges.items()},
            "rates_rad_s": dict(unsteady.WIDE_RATES), "envelope_points": out["envelope_points"],
            "derivative_points": out["derivative_points"], "gain_sets": out["gain_sets"],
            "coordinates": coords, "load_rows": list(_LOAD_ROWS),
            "quasi_steady_J": J0.tolist(),
            "per_gain_set": [{"gains": s["gains"] or "nominal (FMU defaults)", "bias": loads(s["bias"]),
                              "J": s["J"].tolist(), "additive": loads(s["additive"]), "remainder": loads(s["remainder"]),
                              "total": loads(s["total"]), "additive_worst_point": dict(zip(unsteady.LOAD_NAMES,
                                                                                          s["additive_worst_point"])),
                              "relative_derivative_change": rel}
                             for s, rel in zip(out["per_gain_set"], relative)],
            "largest_relative_derivative_change": largest,
            "additive_bound": loads(out["additive_bound"]), "remainder_bound": loads(out["remainder_bound"]),
            "total_bound": loads(out["total_bound"]), "bias_largest": loads(out["bias_largest"]),
            "additive_bound_over_reference": loads(out["additive_bound"] / ref),
            "remainder_bound_over_reference": loads(out["remainder_bound"] / ref),
            "total_bound_over_reference": loads(out["total_bound"] / ref),
            "bias_largest_over_reference": loads(out["bias_largest"] / ref),
            "units": "loads in N and N m; J in N (or N m) per m/s, rad/s or rad of virtual control"}


def unsteady_split_report(species="drosophila") -> dict:
    """The unsteady terms' effect split (``pyfmu.unsteady.unsteady_split``) over the wide
    envelope and the nominal gains and the corners of their declared ranges: the trim bias, the
    change of the stability and control derivatives at trim (the part proportional to the state:
    parametric uncertainty, also as relative changes of the named derivatives), and the additive
    remainder; "additive_bound" (bias + remainder) is the disturbance of ``--bound wide``."""
    return _split(str(species))


def derivative_changes(species="drosophila") -> list[dict]:
    """Per gain set of the split (nominal, then the corners): {"gains", "J_x" (6 loads x 12 body
    states: the columns of u, v, w, p, q, r), "J_v" (6 loads x 5 virtual controls)}, SI."""
    from design.plant import Plant
    rep = unsteady_split_report(species)
    lin = Plant.from_dict(linearize_report(species))
    out = []
    for s in rep["per_gain_set"]:
        J = np.asarray(s["J"])
        Jx = np.zeros((6, len(lin.states)))
        for k, name in enumerate(unsteady.SPLIT_STATES):
            Jx[:, lin.states.index(name)] = J[:, k]
        out.append({"gains": s["gains"], "J_x": Jx, "J_v": J[:, len(unsteady.SPLIT_STATES):]})
    return out


def perturbed_averaged_plants(species="drosophila") -> list:
    """The stroke-averaged linear plant (``linearize_report``) with the unsteady terms' measured
    derivative change added, per gain set of the split: A + Bw J_x, B + Bw J_v M^+ (M the mixer,
    M^+ M = I, so that the virtual controls see Bw J_v).  Linear in J: the multiplicative part."""
    import dataclasses as dc
    from design.mixer import mixer_matrix
    from design.plant import Plant
    lin = Plant.from_dict(linearize_report(species))
    pinv = np.linalg.pinv(mixer_matrix(list(lin.inputs)))
    return [dc.replace(lin, A=lin.A + lin.Bw @ c["J_x"], B=lin.B + lin.Bw @ c["J_v"] @ pinv)
            for c in derivative_changes(species)]


@lru_cache(maxsize=8)
def _unsteady_maps(species_key: str, sample_time: float | None, delay: float) -> tuple:
    from design.plant import DiscretePlant
    from design.verify import UNSTEADY_TERMS
    a = analysis(species_key)
    sp = a.species
    out = []
    for gains in [{}] + unsteady.gain_corners(_gain_ranges(sp)):
        params = {**{k: True for k in UNSTEADY_TERMS}, **gains}
        tr = sampled.sampled_trim(a.fmu, a.trim.inputs, sp.wing_length, parameters=params)
        lm = sampled.sampled_linear_model(a.fmu, tr, sp.wing_length, sp.mass, sp.gravity, sample_time, delay,
                                          parameters=params)
        out.append((gains or "nominal (FMU defaults)",
                    DiscretePlant.from_dict(lm.to_dict(), origin=f"unsteady map of {sp.name} at {gains}")))
    return tuple(out)


def unsteady_maps(species="drosophila", sample_time: float | None = None, delay: float = 5e-3) -> list:
    """[(gains, DiscretePlant)]: the FMU's one-wingbeat map with every unsteady term on, at the
    gains' nominal values and at each corner of their declared ranges, each at its own trim on
    the flapping orbit (``pyfmu.sampled``): the multiplicative part of the unsteady terms on the
    sampled design model, measured (the trim shift is the bias, in the additive bound)."""
    return list(_unsteady_maps(str(species), None if sample_time is None else float(sample_time), float(delay)))


BOUNDS = ("narrow", "wide", "wide-total")


def disturbance_bound(species="drosophila", fraction: float | None = None, bound: str = "narrow") -> dict[str, float]:
    """The disturbance bound [N, N m] for the robust designs: measured from the FMU's unsteady
    terms, or, given a fraction, that fraction of the weight (forces) and of weight x wing
    length (torques), an assumption.  bound "narrow": the largest whole load difference over the
    narrow envelope at the nominal gains (:func:`unsteady_report`); "wide": the additive part
    (trim bias and remainder) over the wide envelope and the gains' corners
    (:func:`unsteady_split_report`), the derivative change being parametric uncertainty;
    "wide-total": the whole load difference over the wide envelope and the gains' corners as one
    additive bound (for a design that cannot take the derivative change as uncertainty)."""
    if bound not in BOUNDS:
        raise ValueError(f"bound '{bound}': one of {', '.join(BOUNDS)}")
    if fraction is None:
        if bound == "wide":
            return dict(unsteady_split_report(species)["additive_bound"])
        if bound == "wide-total":
            return dict(unsteady_split_report(species)["total_bound"])
        return dict(unsteady_report(species)["bound"])
    from design.hinf import default_disturbance_bound
    sp = analysis(species).species
    return default_disturbance_bound(sp.mass, sp.gravity, sp.wing_length, fraction)


@lru_cache(maxsize=16)
def _sampled(species_key: str, sample_time: float | None, delay: float, phase: float = 0.0) -> dict:
    a = analysis(species_key)
    sp = a.species
    tr = sampled.sampled_trim(a.fmu, a.trim.inputs, sp.wing_length)
    lm = sampled.sampled_linear_model(a.fmu, tr, sp.wing_length, sp.mass, sp.gravity, sample_time, delay,
                                      phase=phase)
    out = lm.to_dict()
    if phase:
        out["sampling_phase"] = float(phase)
    T = lm.sample_time
    mu = np.linalg.eigvals(np.asarray(out["Phi"]))
    f = a.trim.inputs["frequency"]
    # the orbit at the averaged trim (Floquet) drifts by this much per wingbeat
    fl = floquet(a.fmu, a.trim.inputs, sp.wing_length)
    step = sampled.WingbeatMap(a.fmu, a.trim.inputs)
    try:
        x0 = np.array([fl.orbit_start.get(s, 0.0) for s in sampled.BODY_STATES])
        u0 = np.array([a.trim.inputs[n] for n in sampled.KINEMATIC])
        x1, _ = step.advance(x0, u0, u0, u0, 1 / f, np.zeros(len(sampled.DISTURBANCES)), 1 / f)
    finally:
        step.close()
    drift = dict(zip(("x", "y", "z"), ((x1[:3] - x0[:3]) * f).tolist()))
    out.update({
        "species": sp.name, "averaged_trim_inputs": dict(a.trim.inputs), "trim_closure": tr.closure,
        "newton_iterations": tr.iterations, "fmu_runs": lm.runs, "whole_periods": lm.info["whole_periods"],
        "averaged_trim_orbit_drift_m_s": drift,
        "multipliers": _pairs(sorted(mu, key=lambda z: -abs(z))),
        "exponents": _pairs(sorted(np.log(mu.astype(complex)) / T, key=lambda z: -z.real)),
        "units": "SI: states as BODY_STATES (m, m/s, rad, rad/s), inputs rad, disturbances N and N m; "
                 "split and sample_time in s"})
    return out


def sampled_report(species="drosophila", sample_time: float | None = None, delay: float = 5e-3,
                   phase: float = 0.0) -> dict:
    """The hover sampled once per wingbeat (``pyfmu.sampled``): the trim on the flapping orbit
    (amplitude and offset with the body back where it started after each wingbeat) beside the
    averaged trim and the drift of the orbit there, and the one-period map linearized at it for
    a controller at ``sample_time`` (default one wingbeat) with ``delay`` [s] -- the fields of
    ``design.plant.DiscretePlant`` -- with the map's multipliers and exponents ln(mu)/T."""
    return _sampled(str(species), None if sample_time is None else float(sample_time), float(delay), float(phase))
