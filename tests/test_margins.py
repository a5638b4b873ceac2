"""Gain margins of the sampled loop (design.margins): the input gain against two independent
constructions of the same loop, and the margins found against the loop built those ways."""
import dataclasses
import math

import numpy as np
import pytest

from design.campaign import linear_radius
from design.controller import load_controller
from design.lqr import lqr
from design.margins import TOLERANCE, gain_margins


def commands_scaled(plant, k):
    """The map with every command's effect on the body (and on nothing else) times k."""
    return dataclasses.replace(plant, Phi_lag=plant.Phi_lag * k, Gamma_first=plant.Gamma_first * k,
                               Gamma_second=plant.Gamma_second * k)


def gain_moved_into_controller(controller, k):
    """The same loop with the factor in the controller: v' = k v, and the internal states fed
    v'/k, so they follow the same sequence (any state feedback with internal states)."""
    c = dataclasses.replace(controller, K=controller.K * k, G_internal=controller.G_internal / k)
    return c


@pytest.fixture(scope="module")
def controller(lqr_file):
    return load_controller(lqr_file)


@pytest.mark.parametrize("k", [0.4, 0.8, 1.3, 2.5])
def test_input_gain_is_the_commands_scaled_in_the_map_or_in_the_controller(controller, sampled_plant, k):
    """Three constructions of one loop give one spectral radius: the input gain, the map's
    command matrices scaled, and the factor moved into the controller."""
    rho = linear_radius(controller, sampled_plant, input_gain=k)
    assert linear_radius(controller, commands_scaled(sampled_plant, k)) == pytest.approx(rho, rel=1e-9)
    assert linear_radius(gain_moved_into_controller(controller, k), sampled_plant) == pytest.approx(rho, rel=1e-9)
    assert linear_radius(controller, sampled_plant, input_gain=1.0) != pytest.approx(rho, rel=1e-6)


def test_the_margins_are_where_the_scaled_map_turns_unstable(controller, sampled_plant):
    """Just inside each margin the loop on the map with its commands scaled is stable, just
    outside unstable; the hover is open-loop unstable, so there is a lower margin above zero."""
    g = gain_margins(controller, sampled_plant)
    assert g.low is not None and g.high is not None
    assert 0 < g.low < 1 < g.high
    assert g.radius == pytest.approx(linear_radius(controller, sampled_plant), rel=1e-12)
    step = 3 * TOLERANCE
    for edge, inside, outside in ((g.low, g.low * (1 + step), g.low * (1 - step)),
                                  (g.high, g.high * (1 - step), g.high * (1 + step))):
        assert linear_radius(controller, commands_scaled(sampled_plant, inside)) < 1
        assert linear_radius(controller, commands_scaled(sampled_plant, outside)) >= 1
    assert g.high_db == pytest.approx(20 * math.log10(g.high))
    assert g.low_db < 0 < g.high_db
    # stable at every factor scanned between them
    for k in np.geomspace(g.low * (1 + step), g.high * (1 - step), 25):
        assert linear_radius(controller, commands_scaled(sampled_plant, k)) < 1


def test_no_margin_on_a_loop_already_unstable(sampled_plant):
    """The 5 ms LQR on the 12 ms map is unstable (test_lqr_delays): the error names the plant
    and the radius."""
    from design.plant import DiscretePlant
    from pyfmu import analysis
    long = DiscretePlant.from_dict(analysis.sampled_report("drosophila", sampled_plant.sample_time, 12e-3))
    single = lqr(sampled_plant, sampled_plant.sample_time, delay=5e-3)
    with pytest.raises(ValueError, match=r"gain margins: the loop on .* unstable at its own gain \(spectral radius 1\.\d+"):
        gain_margins(single, long)
