"""Gain margins of a sampled loop: by what factor the commands' effect on the body may be scaled,
every input at once, before the linear loop on a plant's one-wingbeat map goes unstable.

The one-wingbeat maps (``pyfmu.sampled``) are linearizations at the trim.  Away from it the
wings' torque per command is not the map's: clipped commands act less than asked (a factor
below one), and the stroke-averaged torques grow faster than linearly with the stroke amplitude
(a factor above one at large commands).  The classical gain margins say how much of that a loop
takes: with the plant's inputs multiplied by k (``design.scaled.closed_loop_on_delayed_model``,
``input_gain=``) the loop is stable for every k in (low, high).  For an open-loop unstable hover
low > 0: too little authority loses the loop as surely as too much.

The search scans k from 1 outwards in steps of STEP (a ratio) up to K_MAX and down to K_MIN and
bisects the first step across the boundary to the relative tolerance TOLERANCE.  A narrower
unstable window between two scanned factors would be missed; the stable interval found is the
one that contains k = 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

STEP = 1.05           # ratio between scanned factors
K_MAX = 4.0           # largest factor scanned (+12 dB)
K_MIN = 0.05          # smallest factor scanned (-26 dB)
TOLERANCE = 1e-3      # relative, on each margin


@dataclass(frozen=True)
class GainMargins:
    """The loop is stable for every input gain k with low < k < high (k = 1: the map).  None:
    stable to the end of the scan (low: down to K_MIN, high: up to K_MAX)."""
    low: float | None
    high: float | None
    radius: float            # spectral radius per period at k = 1

    @property
    def high_db(self) -> float:
        """Upper gain margin [dB] (inf when stable up to K_MAX)."""
        return math.inf if self.high is None else 20 * math.log10(self.high)

    @property
    def low_db(self) -> float:
        """Lower gain margin [dB], a negative number (-inf when stable down to K_MIN)."""
        return -math.inf if self.low is None else 20 * math.log10(self.low)


def _boundary(radius, stable_k: float, unstable_k: float) -> float:
    """The factor between a stable and an unstable one where the spectral radius reaches one
    (bisection in log k)."""
    a, b = stable_k, unstable_k
    while abs(math.log(b / a)) > TOLERANCE:
        mid = math.sqrt(a * b)
        if radius(mid) < 1.0:
            a = mid
        else:
            b = mid
    return math.sqrt(a * b)


def _scan(radius, ratio: float, end: float) -> float | None:
    k = 1.0
    while (k < end) if ratio > 1 else (k > end):
        nxt = min(k * ratio, end) if ratio > 1 else max(k * ratio, end)
        if radius(nxt) >= 1.0:
            return _boundary(radius, k, nxt)
        k = nxt
    return None


def gain_margins(controller, plant) -> GainMargins:
    """GainMargins of a discrete controller's law (``design.controller``) on a plant's map
    (``design.plant.DiscretePlant`` or ``Plant``) at the plant's own delay, as the campaign's
    linear check closes it (``design.campaign.linear_radius``).  Raises ValueError, naming the
    plant and the radius, when the loop is unstable at k = 1 (there is no margin to measure)."""
    from .campaign import linear_radius

    def radius(k: float) -> float:
        return linear_radius(controller, plant, input_gain=k)
    rho = radius(1.0)
    if not rho < 1.0:
        name = getattr(plant, "source", "") or "the plant"
        raise ValueError(f"gain margins: the loop on {name} is unstable at its own gain (spectral radius {rho:.4f})")
    return GainMargins(low=_scan(radius, 1 / STEP, K_MIN), high=_scan(radius, STEP, K_MAX), radius=rho)


@dataclass(frozen=True)
class LinearCheck:
    """One design's law closed on one drawn plant's one-wingbeat map."""
    design: str
    sample: int
    delay: float              # [s], the plant's
    sampling_phase: float     # fraction of the wingbeat
    radius: float             # spectral radius per period at the map's own gain
    margins: GainMargins | None   # None: unstable at its own gain

    def row(self) -> dict:
        g = self.margins
        return {"design": self.design, "sample": self.sample, "delay_s": self.delay,
                "sampling_phase": self.sampling_phase, "spectral_radius": self.radius, "stable": self.radius < 1,
                "gain_margin_low": None if g is None else g.low, "gain_margin_high": None if g is None else g.high}


def linear_check(controllers: dict, species, samples: int, seed: int) -> list[LinearCheck]:
    """Each controller ({design name: controller}) closed on the maps of ``samples`` plants drawn
    as the campaign draws them (``design.campaign.draw_samples``, seeded), each at its own trim,
    delay and sampling phase (``pyfmu.polytope.sample_maps``): the spectral radius and, where
    the loop is stable, the gain margins.  No run: a linear check before (or beside) a campaign."""
    from pyfmu.polytope import sample_maps
    from pyfmu.species import Species, load_species
    from .campaign import draw_samples, linear_radius
    sp = species if isinstance(species, Species) else load_species(species)
    delay = next(iter(controllers.values())).delay
    drawn = draw_samples(sp, samples, seed, delay)
    maps = sample_maps(sp, drawn)
    out = []
    for name, c in controllers.items():
        for s, m in zip(drawn, maps):
            rho = linear_radius(c, m)
            out.append(LinearCheck(name, s.index, s.delay, s.sample_phase, rho,
                                   gain_margins(c, m) if rho < 1 else None))
    return out


def summary(checks: list[LinearCheck]) -> dict[str, dict]:
    """Per design: plants, unstable loops, the median and largest spectral radius, and the median
    and worst upper and lower gain margins over the stable ones (a margin not reached in the scan
    counts as the scan's end, K_MAX or K_MIN)."""
    import numpy as np
    out = {}
    for name in dict.fromkeys(c.design for c in checks):
        mine = [c for c in checks if c.design == name]
        radii = np.array([c.radius for c in mine])
        m = [c.margins for c in mine if c.margins is not None]
        high = np.array([K_MAX if g.high is None else g.high for g in m])
        low = np.array([K_MIN if g.low is None else g.low for g in m])
        out[name] = {"plants": len(mine), "unstable": int(np.sum(radii >= 1)), "above_0_99": int(np.sum(radii > 0.99)),
                     "radius_median": float(np.median(radii)), "radius_max": float(radii.max()),
                     **({"gain_margin_high_median": float(np.median(high)), "gain_margin_high_min": float(high.min()),
                         "gain_margin_low_median": float(np.median(low)), "gain_margin_low_max": float(low.max())}
                        if m else {})}
    return out


def summary_table(result: dict[str, dict]) -> list[str]:
    """The markdown table of ``summary``'s result: a row per design (docs/campaign.md's linear
    check and ``hoverfmu campaign --linear`` print it alike)."""
    lines = ["| design | unstable (ρ ≥ 1) | ρ > 0.99 | median ρ | largest ρ | upper gain margin: median (smallest) "
             "| lower gain margin: median (largest) |", "|---|---|---|---|---|---|---|"]
    for name, m in result.items():
        margins = (f"×{m['gain_margin_high_median']:.2f} (×{m['gain_margin_high_min']:.2f}) | "
                   f"×{m['gain_margin_low_median']:.2f} (×{m['gain_margin_low_max']:.2f})"
                   if "gain_margin_high_median" in m else "– | –")
        lines.append(f"| {name} | {m['unstable']}/{m['plants']} | {m['above_0_99']} | {m['radius_median']:.4f} | "
                     f"{m['radius_max']:.4f} | {margins} |")
    return lines
