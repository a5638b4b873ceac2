"""A controller checked against the multiplicative part of the unsteady aerodynamics: its
closed loop on plants with the unsteady terms' measured derivative change (the stroke-averaged
plant with A + Bw J, or the FMU's one-wingbeat maps with the terms on), one per gain set (the
nominal gains and the corners of their declared ranges; ``pyfmu.analysis.unsteady_maps``,
``pyfmu.analysis.perturbed_averaged_plants``).

What it shows: closed-loop stability on the linear model at each of those measured plants.  It
proves nothing between them (the plants are not affine in the gains) and nothing about the
guaranteed quantities of the certificate (gamma, a peak bound), which hold on the design model
against the additive bound only.
"""
from __future__ import annotations

from .compare import spectral_radius_on_delayed_model


def unsteady_stability(controller, plants, labels=None, what: str = "") -> dict:
    """{"plants", "what", "spectral_radius": [per plant], "max_spectral_radius", "stable" (all
    below 1), "gain_sets": labels}: the discrete controller's closed loop on each plant."""
    plants = list(plants)
    if not plants:
        raise ValueError("unsteady_stability: no plants")
    radii = [spectral_radius_on_delayed_model(controller, p) for p in plants]
    return {"plants": len(plants), "what": what, "spectral_radius": radii, "max_spectral_radius": max(radii),
            "stable": bool(max(radii) < 1.0),
            "gain_sets": [str(l) for l in (labels if labels is not None else range(len(plants)))],
            "guarantee": "closed-loop stability on the linear model at each measured plant (sampled: the nominal "
                         "gains and the corners of their declared ranges), not proved between them"}
