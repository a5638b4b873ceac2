"""Shared fixtures: the default (Drosophila) FMU, built once per session."""
import math

import numpy as np
import pytest

from pyfmu import build_fmu, load_species

# tests/mutation/run.py is a script (mutation testing, run by hand), not a test module
collect_ignore = ["mutation"]


@pytest.fixture(scope="session")
def species():
    return load_species("drosophila")


@pytest.fixture(scope="session")
def fmu(species):
    return build_fmu(species)


@pytest.fixture(scope="session")
def plant():
    """The Drosophila linear hover model as design.Plant (hoverfmu linearize)."""
    from design.plant import Plant
    from pyfmu import analysis
    return Plant.from_dict(analysis.linearize_report("drosophila"))


@pytest.fixture(scope="session")
def period(plant):
    """One wingbeat at trim [s]: the controllers' sample time."""
    return 1.0 / plant.trim_inputs["frequency"]


@pytest.fixture(scope="session")
def sampled_plant():
    """The Drosophila hover sampled once per wingbeat with the 5 ms delay, as
    design.DiscretePlant (pyfmu.sampled: trim on the flapping orbit, one-wingbeat map)."""
    from design.plant import DiscretePlant
    from pyfmu import analysis
    return DiscretePlant.from_dict(analysis.sampled_report("drosophila", delay=5e-3))


@pytest.fixture(scope="session")
def lqr_file(sampled_plant, tmp_path_factory):
    """The LQR controller file of Drosophila on sampled_plant (5 ms delay), saved once: the
    controller-FMU and closed-loop tests export and fly it (read-only)."""
    from design.lqr import lqr
    c = lqr(sampled_plant, sampled_plant.sample_time, delay=5e-3)
    c.species = "drosophila"
    return c.save(tmp_path_factory.mktemp("lqr") / "lqr.json")


def dickinson_cl(alpha):
    """Dickinson et al. 1999 lift coefficient, alpha in rad (written out here, independently)."""
    return 0.225 + 1.58 * math.sin(math.radians(2.13 * math.degrees(alpha) - 7.20))


def dickinson_cd(alpha):
    return 1.92 - 1.55 * math.cos(math.radians(2.04 * math.degrees(alpha) - 9.82))


def dickinson_cl_slope(alpha):
    """dC_L/dalpha per radian."""
    return 1.58 * 2.13 * math.cos(math.radians(2.13 * math.degrees(alpha) - 7.20))


def beta_moment(r1, r2, k):
    """k-th moment of the beta chord distribution with mean r1 and second moment r2^2:
    E[r^k] = prod_{j<k} (p + j) / (p + q + j)."""
    s = r1 * (1 - r1) / (r2 ** 2 - r1 ** 2) - 1
    p, q = r1 * s, (1 - r1) * s
    out = 1.0
    for j in range(k):
        out *= (p + j) / (p + q + j)
    return out


@pytest.fixture(scope="session")
def species_fmu():
    """key -> (Species, FMU path) for every species in models/, each built once per session."""
    cache = {}

    def get(key):
        if key not in cache:
            sp = load_species(key)
            cache[key] = (sp, build_fmu(sp))
        return cache[key]
    return get


def check_recovery(run, perturbation, limit_s, band_deg=2.0, band_velocity=0.02):
    """A closed-loop run recovers from its perturbation, measured here from the run's own samples
    (not from its metrics): it starts at the perturbation (so the perturbation was really
    applied), leaves the band (2 deg or 0.02 m/s, design.verify's) only before a settle time
    that is positive and within limit_s, and the run's reported settle time is that one.
    Returns the settle time [s]."""
    (key, value), = perturbation.items()
    y, t = np.asarray(run.states[key]), np.asarray(run.time)
    band = math.radians(band_deg) if key in ("phi", "theta", "psi") else band_velocity
    assert abs(y[0] - value) <= 0.02 * abs(value), (key, y[0], value)
    outside = np.nonzero(np.abs(y) > band)[0]
    assert len(outside) and outside[-1] + 1 < len(y), f"{key} never settles within the band"
    settle = float(t[outside[-1] + 1])
    assert 0 < settle < limit_s, (key, settle, limit_s)
    assert run.metrics[key]["settle_time_s"] == pytest.approx(settle, rel=1e-12)
    return settle
