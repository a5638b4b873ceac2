"""The family of one-wingbeat maps over the declared uncertainty: the design model of the robust
design (``design.robust.robust_polytope``), built from FMU runs.

Every plant of the family is the flapping FMU with some species values, the unsteady terms on
or off and a sensing-to-wing delay, sampled once per wingbeat at its own trim on the flapping
orbit (``pyfmu.sampled``): the species values are FMU parameters set at instantiation, nothing
is rebuilt.  The declared box (the species file's ``range`` of every value the campaign draws,
``design.campaign.PLANT_FIELDS``; r1_hat follows r2_hat as the campaign draws it; the unsteady
terms off or on; the delay over the file's ``sensing_delay`` range) has too many dimensions for
its 2^n vertices (Drosophila: fourteen values and the terms, times the delay), so

1. *ranking*: each parameter is moved alone to the two ends of its range (the gains of the
   unsteady terms with the terms on), the map built at both ends at the nominal delay, and the
   parameter ranked by how far the map moves: the spectral norm of the change of the scaled
   map [Phi, Gamma] (Bryson scales, ``design.lqr.bryson_weights``; measured, not assumed);
2. *vertices*: the ``dominant`` first parameters of the ranking at both ends of their ranges,
   the others at their nominal values, each at every *delay node* (the ends of the delay range,
   the whole multiples of the period inside it, and points between so that nodes are at most
   ``delay_spacing`` periods apart, by default one: the ends and the multiples);
3. *remainder*: plants drawn from the declared distributions (as the campaign draws them,
   ``design.campaign.draw_samples``: every value, the delay, the unsteady terms on), and the
   one-at-a-time ends of the other parameters from the ranking; each with the convex weights of
   the vertices that interpolate it (multilinear in the dominant parameters, linear between the
   two delay nodes around its delay).  Their distance to the interpolants is measured; the
   robust design certifies each of them (a Lyapunov ellipsoid of its own under the gain, or as a
   further constraint point, ``design.robust_maps``): on these plants, not proved for the box.
4. *phases* (``phases``, by default DEFAULT_PHASES): the campaign samples the state anywhere in
   the wingbeat (``design.campaign.SAMPLING_PHASE``), so the family also carries the maps at
   other sampling phases (``pyfmu.sampled.sampled_linear_model``, phase=: the map from the
   orbit's state at that phase over one wingbeat) as remainder plants: the nominal values at
   every delay node at each phase, and the drawn plants at the phase the campaign draws for
   them.  The phase is no vertex dimension: a phase plant gets the weights of the phase-0 plant
   with its values and delay (the maps at two phases of one orbit are similar matrices, the
   same multipliers in other coordinates, so no interpolation between phases is meant); the
   design holds it only as far as the robust design holds its remainder plants.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import sampled
from .species import Species

UNSTEADY = "unsteady_terms"        # the pseudo-parameter: the FMU's unsteady terms off (0) or on (1)
UNSTEADY_GAINS = ("wake_capture_gain", "wake_capture_time", "pitch_axis")   # act only with the terms on
DEFAULT_DOMINANT = 1            # the LMIs' cost grows fast with the vertices (docs/design.md)
DEFAULT_REMAINDER_SAMPLES = 8
DEFAULT_DELAY_SPACING = 1.0     # [periods]
# Sampling phases [fractions of the wingbeat] of the maps beside phase 0 (here and in
# design.lqr_delays): the campaign draws the phase; an LQR gain made on phase-0 maps alone is
# unstable on the nominal plant near a quarter of the wingbeat, and these three phases were
# enough for stability at sixteen (docs/campaign.md)
DEFAULT_PHASES = (0.25, 0.5, 0.75)


@dataclass
class FamilyPlant:
    """One plant of the family: its species values (the changed ones), the unsteady terms,
    the delay [s], its map (``design.plant.DiscretePlant``) and the sampling phase of the map
    (a fraction of the wingbeat: the body state read at that phase, ``pyfmu.sampled``)."""
    values: dict
    unsteady: bool
    delay: float
    plant: object
    weights: dict = field(default_factory=dict)    # remainder plants: {vertex index: convex weight}
    label: str = ""
    phase: float = 0.0

    def to_dict(self) -> dict:
        return {"values": dict(self.values), "unsteady_terms": self.unsteady, "delay_s": self.delay,
                "sampling_phase": self.phase, "label": self.label, **({"weights": {str(k): v for k, v in self.weights.items()}}
                                        if self.weights else {})}


@dataclass
class MapFamily:
    species: str
    nominal: FamilyPlant                # nominal values, terms off, the nominal delay
    ranking: list[dict]                 # [{name, low, high, effect}], largest effect first
    dominant: list[str]
    delays: list[float]                 # the delay nodes [s]
    vertices: list[FamilyPlant]
    remainder: list[FamilyPlant]
    fmu_runs: int = 0
    phases: list[float] = field(default_factory=list)   # the sampling phases beside 0 (remainder plants)

    def summary(self) -> dict:
        return {"species": self.species, "dominant": list(self.dominant), "ranking": list(self.ranking),
                "delay_nodes_s": list(self.delays), "vertices": [v.to_dict() for v in self.vertices],
                "remainder_plants": len(self.remainder), "sampling_phases": [0.0, *self.phases],
                "remainder_plants_at_other_phases": sum(1 for r in self.remainder if r.phase),
                "fmu_runs": self.fmu_runs}


def with_followers(species: Species, values: dict) -> dict:
    """The values with r1_hat following r2_hat as the campaign draws it (Ellington's regression
    scaled to the file's pair, kept within the declared r1_hat range)."""
    from design.campaign import _ellington_r1
    out = dict(values)
    r1u = species.uncertainty.get("r1_hat")
    if "r2_hat" in out and r1u is not None:
        scale = species.values["r1_hat"] / _ellington_r1(species.values["r2_hat"])
        out["r1_hat"] = min(max(scale * _ellington_r1(out["r2_hat"]), r1u.low), r1u.high)
    return out


def box_parameters(species: Species) -> list[tuple[str, float, float]]:
    """[(name, low, high)] of the declared box: the drawn species values with a range (r1_hat
    follows r2_hat, so it is no dimension of its own) and the unsteady terms (0 off, 1 on)."""
    from design.campaign import PLANT_FIELDS
    out = [(n, species.uncertainty[n].low, species.uncertainty[n].high) for n in PLANT_FIELDS
           if n in species.uncertainty and n != "r1_hat"]
    return out + [(UNSTEADY, 0.0, 1.0)]


def delay_nodes(low: float, high: float, period: float, spacing: float = 0.5) -> list[float]:
    """The delays [s] the vertices are built at: low, high, the whole multiples of the period
    between them (where the delayed map changes layout) and points between so that neighbours
    are at most ``spacing`` periods apart."""
    if not (0 <= low <= high and period > 0):
        raise ValueError(f"delay range [{low}, {high}] s must have 0 <= low <= high")
    if high == low:
        return [float(low)]
    cuts = [low] + [k * period for k in range(math.floor(low / period) + 1, math.ceil(high / period))
                    if low < k * period < high] + [high]
    nodes = [cuts[0]]
    for a, b in zip(cuts, cuts[1:]):
        pieces = max(1, math.ceil((b - a) / (spacing * period) - 1e-9))
        nodes += [a + (b - a) * (i + 1) / pieces for i in range(pieces)]
    return [float(d) for d in nodes]


class _Builder:
    """Maps of the FMU at given species values, unsteady terms and delays (trims cached)."""

    def __init__(self, species: Species, fmu, averaged_inputs, steps_per_wingbeat: int):
        from design.plant import DiscretePlant
        self.sp, self.fmu, self.inputs, self.steps = species, fmu, dict(averaged_inputs), steps_per_wingbeat
        self._plant_type = DiscretePlant
        self.trims = {}
        self.runs = 0

    def parameters(self, values: dict, unsteady: bool) -> dict:
        from design.campaign import fmu_parameters
        from design.verify import UNSTEADY_TERMS
        p = fmu_parameters(self.sp, with_followers(self.sp, values))
        p.update({k: bool(unsteady) for k in UNSTEADY_TERMS})
        return p

    def plants(self, values: dict, unsteady: bool, delays, phase: float = 0.0) -> list:
        """The maps at these delays [s], sampled at ``phase`` (a fraction of the wingbeat; the
        trim is the phase-0 one, the map starts from the orbit's state at that phase)."""
        key = (tuple(sorted(values.items())), bool(unsteady))
        params = self.parameters(values, unsteady)
        if key not in self.trims:
            self.trims[key] = sampled.sampled_trim(self.fmu, self.inputs, self.sp.wing_length,
                                                   steps_per_wingbeat=self.steps, parameters=params)
        tr = self.trims[key]
        out = []
        for d in delays:
            lm = sampled.sampled_linear_model(self.fmu, tr, self.sp.wing_length, self.sp.mass, self.sp.gravity,
                                              None, float(d), steps_per_wingbeat=self.steps, parameters=params,
                                              phase=float(phase))
            self.runs += lm.runs
            out.append(self._plant_type.from_dict(lm.to_dict(), origin=f"map of {self.sp.name} at {values}"
                                                  + (f", phase {phase:g}" if phase else "")))
        return out


def map_distance(a, b, x_scale, v_scale) -> float:
    """Spectral norm of the change of the scaled one-wingbeat map [Phi, Gamma_first + Gamma_second]
    (body rows; the virtual controls through the mixer) between plants a and b."""
    from design.mixer import mixer_matrix
    M = mixer_matrix(a.inputs)
    Sx_inv = np.diag(1 / np.asarray(x_scale))
    dPhi = Sx_inv @ (a.Phi - b.Phi) @ np.diag(x_scale)
    dG = Sx_inv @ ((a.Gamma_first + a.Gamma_second) - (b.Gamma_first + b.Gamma_second)) @ M @ np.diag(v_scale)
    return float(np.linalg.norm(np.hstack([dPhi, dG]), 2))


def _weights(dominant, box, nominal: dict, delays, values: dict, unsteady: bool, delay: float) -> dict[int, float]:
    """{vertex index: weight}: the multilinear interpolation in the dominant parameters (each
    clipped to its range; a value not given is the nominal one) and the linear one between the
    delay nodes around the delay.  Vertex c * len(delays) + k is corner c (bit i: dominant
    parameter i at its high end) at delay node k."""
    t = []
    for name in dominant:
        lo, hi = box[name]
        v = (1.0 if unsteady else 0.0) if name == UNSTEADY else values.get(name, nominal[name])
        t.append(min(max((v - lo) / (hi - lo), 0.0), 1.0))
    if len(delays) == 1:
        dw = [(0, 1.0)]
    else:
        j = min(max(int(np.searchsorted(delays, delay, side="right")) - 1, 0), len(delays) - 2)
        s = min(max((delay - delays[j]) / (delays[j + 1] - delays[j]), 0.0), 1.0)
        dw = [(j, 1 - s), (j + 1, s)]
    out = {}
    for c, corner in enumerate(itertools.product((0, 1), repeat=len(dominant))):
        w = float(np.prod([ti if bit else 1 - ti for bit, ti in zip(corner, t)]))
        for k, wd in dw:
            if w * wd > 0:
                out[c * len(delays) + k] = out.get(c * len(delays) + k, 0.0) + w * wd
    return out


def map_family(species: str | Path | Species = "drosophila", *, dominant: int = DEFAULT_DOMINANT,
               delay_range: tuple[float, float] | None = None, nominal_delay: float | None = None,
               remainder_samples: int = DEFAULT_REMAINDER_SAMPLES, seed: int = 0, steps_per_wingbeat: int = 512,
               include: tuple[str, ...] | None = None, delay_spacing: float = DEFAULT_DELAY_SPACING,
               phases: tuple[float, ...] = DEFAULT_PHASES, nominal_phase_maps: bool = True) -> MapFamily:
    """The family of maps of the module docstring.  delay_range [s]: default the species'
    sensing_delay range (else the nominal delay alone); nominal_delay [s]: default the species'
    sensing_delay value (else 5 ms); include: restrict the box to these parameter names (tests);
    delay_spacing: the largest distance between delay nodes, in periods.

    phases: sampling phases beside 0 (fractions of the wingbeat, each in (0, 1)).  Each adds a
    remainder plant per delay node: the nominal values (terms off) sampled at that phase, with
    the weights of the phase-0 nominal plant at that delay (the phase is no vertex dimension).
    The same switch puts the drawn remainder plants at the phase the campaign draws for them
    (``PlantSample.sample_phase``; a fraction of the controller period, here one wingbeat):
    with phases=() every map is at phase 0, as before the phases were added.  nominal_phase_maps
    False leaves out the nominal plant's phase maps (the drawn plants stay at their phases; for
    ``design.lqr_delays``, which lays out its own)."""
    from design.campaign import draw_samples
    from design.lqr import bryson_weights
    from design.mixer import VIRTUAL
    from . import analysis
    phases = checked_phases(phases)
    a = analysis.analysis(species if not isinstance(species, Species) else species.path)
    sp = a.species if not isinstance(species, Species) else species
    unc = sp.uncertainty.get("sensing_delay")
    d0 = float(nominal_delay if nominal_delay is not None else (unc.nominal if unc is not None else 5e-3))
    lo_d, hi_d = delay_range if delay_range is not None else ((unc.low, unc.high) if unc is not None else (d0, d0))
    if not (0 <= lo_d <= d0 <= hi_d):
        raise ValueError(f"map_family: the nominal delay {d0} s must lie in the delay range [{lo_d}, {hi_d}] s")
    box_list = box_parameters(sp)
    if include is not None:
        unknown = [n for n in include if n not in {b[0] for b in box_list}]
        if unknown:
            raise ValueError(f"map_family: {', '.join(unknown)} not in the declared box of {sp.path}")
        box_list = [b for b in box_list if b[0] in include]
    box = {n: (lo, hi) for n, lo, hi in box_list}
    if not 0 <= dominant <= len(box):
        raise ValueError(f"map_family: dominant = {dominant} must be within 0..{len(box)} (the box's dimensions)")
    builder = _Builder(sp, a.fmu, a.trim.inputs, steps_per_wingbeat)
    nominal = FamilyPlant({}, False, d0, builder.plants({}, False, [d0])[0], label="nominal")
    x_scale, v_scale = bryson_weights(nominal.plant.states, VIRTUAL)
    # 1. ranking, one parameter at a time at the nominal delay
    ranking, ends = [], []
    for name, lo, hi in box_list:
        if name == UNSTEADY:
            pa, pb = nominal.plant, builder.plants({}, True, [d0])[0]
            ends += [FamilyPlant({}, True, d0, pb, label=f"{name} on")]
        else:
            on = name in UNSTEADY_GAINS           # a gain of the unsteady terms acts only with them on
            pa = builder.plants({name: lo}, on, [d0])[0]
            pb = builder.plants({name: hi}, on, [d0])[0]
            ends += [FamilyPlant({name: lo}, on, d0, pa, label=f"{name} low"),
                     FamilyPlant({name: hi}, on, d0, pb, label=f"{name} high")]
        ranking.append({"name": name, "low": lo, "high": hi, "effect": map_distance(pb, pa, x_scale, v_scale)})
    ranking.sort(key=lambda r: -r["effect"])
    chosen = [r["name"] for r in ranking[:dominant]]
    T = nominal.plant.sample_time
    delays = delay_nodes(lo_d, hi_d, T, delay_spacing)
    # 2. vertices: corner c (bits over chosen), delay node k -> index c * len(delays) + k
    vertices = []
    for corner in itertools.product((0, 1), repeat=len(chosen)):
        values, unsteady = {}, False
        for bit, name in zip(corner, chosen):
            if name == UNSTEADY:
                unsteady = bool(bit)
            else:
                values[name] = box[name][bit]
        label = ", ".join(f"{n} {'high' if b else 'low'}" for b, n in zip(corner, chosen)) or "nominal"
        for d, plant in zip(delays, builder.plants(values, unsteady, delays)):
            vertices.append(FamilyPlant(values, unsteady, d, plant, label=f"{label}, delay {d * 1e3:.2f} ms"))
    # 3. remainder: the other parameters' ends and plants drawn as the campaign draws them
    remainder = list(ends)          # the one-at-a-time ends: face centres or beyond the dominant box
    if remainder_samples:
        sp_box = sp if include is None else dataclasses.replace(
            sp, uncertainty={k: u for k, u in sp.uncertainty.items()
                             if k in include or k == "sensing_delay" or (k == "r1_hat" and "r2_hat" in include)})
        if delay_range is not None:
            from .species import Uncertainty
            sp_box = dataclasses.replace(sp_box, uncertainty={**sp_box.uncertainty, "sensing_delay": Uncertainty(
                "sensing_delay", d0, lo_d, hi_d, "uniform", None, "s", "the design's delay range")})
        for s in draw_samples(sp_box, remainder_samples, seed, d0):
            values = {k: v for k, v in s.values.items() if k in box}
            on = s.unsteady and UNSTEADY in box      # the campaign's plants have the terms on
            phase = float(s.sample_phase) if phases else 0.0
            plant = builder.plants(values, on, [s.delay], phase)[0]
            remainder.append(FamilyPlant(values, on, s.delay, plant, label=f"drawn sample {s.index}"
                                         + (f", phase {phase:.3f}" if phase else ""), phase=phase))
    # 4. the nominal plant at the other sampling phases, at every delay node
    for phase in phases if nominal_phase_maps else ():
        for d, plant in zip(delays, builder.plants({}, False, delays, phase)):
            remainder.append(FamilyPlant({}, False, d, plant, label=f"phase {phase:g}, delay {d * 1e3:.2f} ms",
                                         phase=phase))
    for fp in remainder:
        fp.weights = _weights(chosen, box, {**sp.values, UNSTEADY: 0.0}, delays, {**fp.values}, fp.unsteady, fp.delay)
    return MapFamily(species=sp.name, nominal=nominal, ranking=ranking, dominant=chosen, delays=delays,
                     vertices=vertices, remainder=remainder, fmu_runs=builder.runs, phases=list(phases))


def sample_maps(species: str | Path | Species, samples, steps_per_wingbeat: int = 512) -> list:
    """The one-wingbeat map (``design.plant.DiscretePlant``) of each campaign plant
    (``design.campaign.PlantSample``) as the campaign flies it: its species values, the unsteady
    terms as drawn, its delay, read at its sampling phase (a fraction of the wingbeat), at its own
    trim on the flapping orbit.  What the linear check of a controller on drawn plants closes its
    law on (``design.campaign.linear_radius``)."""
    from . import analysis
    a = analysis.analysis(species if not isinstance(species, Species) else species.path)
    sp = a.species if not isinstance(species, Species) else species
    builder = _Builder(sp, a.fmu, a.trim.inputs, steps_per_wingbeat)
    box = {b[0] for b in box_parameters(sp)}
    out = []
    for s in samples:
        values = {k: v for k, v in s.values.items() if k in box}     # r1_hat follows r2_hat
        out.append(builder.plants(values, s.unsteady, [s.delay], float(s.sample_phase))[0])
    return out


def checked_phases(phases, who: str = "map_family") -> list[float]:
    """The sampling phases as floats, each in (0, 1) (phase 0 is the family's own), no repeats;
    else a ValueError that names ``who``."""
    try:
        out = [float(ph) for ph in (phases or ())]
    except (TypeError, ValueError):
        raise ValueError(f"{who}: phases = {phases!r} must be a sequence of fractions of the wingbeat "
                         "in (0, 1)") from None
    bad = [ph for ph in out if not 0.0 < ph < 1.0]
    if bad or len(set(out)) != len(out):
        raise ValueError(f"{who}: phases = {tuple(out)} must be distinct fractions of the wingbeat in (0, 1) "
                         f"(exclusive: phase 0 is the family's own maps){'; not ' + ', '.join(map(str, bad)) if bad else ''}")
    return out
