"""The Table 3 fit of the Drosophila species file, redone: what was fitted and what it buys.

    python3 -m pyfmu.fit_table3 [--json]

Cheng & Deng (DSCC 2010) do not print their parameter set.  Two estimates of
``models/drosophila.toml`` were fitted to their Table 3: the hinge height h (CG to wing hinge,
normal to the stroke plane) and the mid-stroke angle of attack (aoa_down = aoa_up); every
sourced value is the literature's.  The fit: least squares on the relative errors of the eight
published numbers (the real parts of the six modes and the imaginary parts of the two
oscillatory ones) of the paper's analytic model (``pyfmu.analytic``, variant "paper", the
stroke amplitude trimmed for weight at that AoA), over h in [0.1, 0.6] mm and the AoA in
[25, 60] deg, from the unfitted estimates (h 0.30 mm, AoA 40 deg; docs/species_sources.md).

The report gives the optimum, the values in the file (the optimum rounded), and the largest
relative error against Table 3 of three models -- analytic (paper variant), analytic (full
variant), the FMU-derived averaged model -- at the unfitted estimates and at the file's values.
The FMU model needs an FMU built per parameter set (two builds, cached).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from . import analysis, paper
from .species import Species, load_species

FITTED = ("hinge_height", "aoa")               # aoa: aoa_down = aoa_up
UNFITTED_ESTIMATES = {"hinge_height": 0.30e-3, "aoa": math.radians(40.0)}
BOUNDS = {"hinge_height": (0.1e-3, 0.6e-3), "aoa": (math.radians(25.0), math.radians(60.0))}


def with_values(sp: Species, hinge_height: float, aoa: float) -> Species:
    """The species with this hinge height [m] and mid-stroke AoA [rad] (both half-strokes)."""
    return dataclasses.replace(sp, values={**sp.values, "hinge_height": hinge_height, "aoa_down": aoa, "aoa_up": aoa})


def relative_errors(named: dict[str, dict[str, complex]]) -> np.ndarray:
    """The eight relative errors against Table 3 from {plane: {mode name: eigenvalue}}; a mode
    the model does not have counts as an error of 1 in each of its numbers."""
    out = []
    for plane in ("longitudinal", "lateral"):
        for row in paper.TABLE3[plane]:
            pre, pim = row["eigenvalue"]
            got = named[plane].get(row["name"])
            out.append(1.0 if got is None else (got.real - pre) / abs(pre))
            if pim:
                out.append(1.0 if got is None else (abs(got.imag) - pim) / pim)
    return np.array(out)


def analytic_errors(sp: Species, variant: str = "paper") -> np.ndarray:
    eigs = analysis.analytic_eigenvalues(sp, variant)
    return relative_errors({plane: analysis.name_eigenvalues(eigs[plane]) for plane in ("longitudinal", "lateral")})


def fit(sp: Species | None = None) -> dict:
    """Least squares of the analytic (paper variant) errors over (h, AoA), from the unfitted
    estimates: {"hinge_height" [m], "aoa" [rad], "cost"}."""
    sp = sp or load_species("drosophila")
    scale = np.array([1e-3, math.radians(1.0)])          # solve in mm and deg

    def residual(y):
        h, aoa = y * scale
        try:
            return analytic_errors(with_values(sp, h, aoa))
        except ValueError:                                # no analytic trim there
            return np.full(8, 10.0)

    y0 = np.array([UNFITTED_ESTIMATES["hinge_height"], UNFITTED_ESTIMATES["aoa"]]) / scale
    lo = np.array([BOUNDS["hinge_height"][0], BOUNDS["aoa"][0]]) / scale
    hi = np.array([BOUNDS["hinge_height"][1], BOUNDS["aoa"][1]]) / scale
    res = least_squares(residual, y0, bounds=(lo, hi), x_scale=np.array([0.05, 1.0]), diff_step=1e-4)
    h, aoa = res.x * scale
    return {"hinge_height": float(h), "aoa": float(aoa), "cost": float(res.cost)}


def _species_file_with(sp: Species, hinge_height: float, aoa: float, directory: Path) -> Path:
    """A copy of the species file with these two values (for an FMU build)."""
    text = sp.path.read_text()
    for table, value in (("hinge_height", hinge_height), ("aoa_down", aoa), ("aoa_up", aoa)):
        text, n = re.subn(rf"(\[{table}\]\s*\nvalue\s*=\s*)[^\n]+", rf"\g<1>{value!r}", text)
        if n != 1:
            raise ValueError(f"{sp.path}: no [{table}] value line to replace")
    path = directory / f"{sp.key}.toml"
    path.write_text(text)
    return path


def fmu_errors(sp: Species, hinge_height: float, aoa: float) -> np.ndarray:
    """The errors of the FMU-derived averaged model with these two values (an FMU build)."""
    with tempfile.TemporaryDirectory(prefix="table3-fit-") as d:
        path = _species_file_with(sp, hinge_height, aoa, Path(d))
        rows = analysis.table3_rows(analysis.modes_report(path))
    named = {plane: {r["name"]: complex(r["fmu"][0], r["fmu"][1]) for r in rows if r["plane"] == plane and "fmu" in r}
             for plane in ("longitudinal", "lateral")}
    return relative_errors(named)


def report(species: str = "drosophila", with_fmu: bool = True) -> dict:
    """The fit and the largest relative errors against Table 3 at the unfitted estimates and
    at the file's values (module docstring); errors as fractions."""
    sp = load_species(species)
    points = {"unfitted": dict(UNFITTED_ESTIMATES),
              "file": {"hinge_height": sp.hinge_height, "aoa": sp.aoa_down}}
    if sp.aoa_up != sp.aoa_down:
        raise ValueError(f"{sp.path}: the fit keeps aoa_up = aoa_down; the file has {sp.aoa_up} and {sp.aoa_down}")
    out = {"species": sp.name, "fitted": list(FITTED), "optimum": fit(sp), "points": {}}
    for key, pt in points.items():
        s = with_values(sp, pt["hinge_height"], pt["aoa"])
        errs = {"analytic_paper": analytic_errors(s, "paper"), "analytic_full": analytic_errors(s, "full")}
        if with_fmu:
            errs["fmu"] = fmu_errors(sp, pt["hinge_height"], pt["aoa"])
        out["points"][key] = {**pt, "max_error": {k: float(np.max(np.abs(v))) for k, v in errs.items()},
                              "errors": {k: v.tolist() for k, v in errs.items()}}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m pyfmu.fit_table3", description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--no-fmu", action="store_true", help="the analytic model only (no FMU builds)")
    args = p.parse_args(argv)
    rep = report(with_fmu=not args.no_fmu)
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0
    o = rep["optimum"]
    print(f"# {rep['species']}: fitted to Cheng & Deng 2010 Table 3: hinge height and mid-stroke AoA")
    print(f"  optimum (analytic model, paper variant): h {o['hinge_height'] * 1e3:.3f} mm, "
          f"AoA {math.degrees(o['aoa']):.2f} deg")
    print("# largest relative error against the eight numbers of Table 3")
    models = list(rep["points"]["file"]["max_error"])
    print(f"  {'values':<34}" + "".join(f"{m:>16}" for m in models))
    for key, label in (("unfitted", "unfitted estimates"), ("file", "fitted (species file)")):
        pt = rep["points"][key]
        name = f"{label}: h {pt['hinge_height'] * 1e3:.2f} mm, AoA {math.degrees(pt['aoa']):.0f} deg"
        print(f"  {name:<34}" + "".join(f"{pt['max_error'][m]:16.1%}" for m in models))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
