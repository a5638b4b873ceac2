"""The family's maps at other sampling phases (pyfmu.polytope.map_family, phases=), against
oracles: the maps of one periodic orbit read at two phases are similar matrices (Floquet: the
monodromy from phase phi is Psi M(0) Psi^-1, Psi the transition from 0 to phi), so the
multipliers of a phase-phi map equal those of the phase-0 map with the same values and delay;
yet the maps themselves differ (else the feature adds nothing); the phase is no vertex
dimension, so the weights are the phase-0 plant's, here the closed form of the nominal roll
inertia's place in its declared range.  One parameter, two delay nodes, one drawn plant."""
import dataclasses

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from design.campaign import draw_samples
from design.lqr import bryson_weights
from design.mixer import VIRTUAL
from pyfmu.polytope import map_distance, map_family
from pyfmu.species import Uncertainty, load_species

PARAMETER = "inertia_roll"
DELAYS = (5e-3, 9e-3)
PHASES = (0.25, 0.5)


@pytest.fixture(scope="module")
def family():
    return map_family("drosophila", dominant=1, include=(PARAMETER,), remainder_samples=1, delay_range=DELAYS,
                      phases=PHASES)


def phase_plants(fam):
    return [r for r in fam.remainder if r.label.startswith("phase ")]


def multipliers_apart(a, b) -> float:
    """The largest distance between the eigenvalues of a and b, paired one to one (the pairing
    that minimizes the total distance)."""
    ea, eb = np.linalg.eigvals(a), np.linalg.eigvals(b)
    cost = np.abs(ea[:, None] - eb[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


def test_a_plant_per_phase_and_delay_node_labelled_and_recorded(family):
    plants = phase_plants(family)
    assert [(p.phase, p.delay) for p in plants] == [(ph, d) for ph in PHASES for d in family.delays]
    assert family.delays == list(DELAYS)
    assert plants[1].label == "phase 0.25, delay 9.00 ms"
    assert all(p.values == {} and not p.unsteady for p in plants)       # the nominal plant
    assert all(v.phase == 0.0 for v in [*family.vertices, family.nominal])
    summary = family.summary()
    assert summary["sampling_phases"] == [0.0, *PHASES]
    assert summary["remainder_plants_at_other_phases"] == len(plants) + 1   # and the drawn plant
    assert plants[0].to_dict()["sampling_phase"] == 0.25


def test_multipliers_do_not_depend_on_the_phase(family):
    """The body block of Phi at phase phi and at phase 0 (the family's nominal plant: the same
    values and delay): the same multipliers (0.47 to 1.07 in modulus; four at 1, the positions
    and the heading).  Measured apart by 1e-9 (the central differences' noise); 1e-7 asked."""
    nominal = family.nominal.plant
    mods = np.sort(np.abs(np.linalg.eigvals(nominal.Phi)))
    assert mods[0] < 0.5 and mods[-1] > 1.05          # the multipliers are not all alike: pairing means something
    for p in phase_plants(family):
        if p.delay == family.nominal.delay:
            assert multipliers_apart(p.plant.Phi, nominal.Phi) < 1e-7, p.label


def test_the_phase_maps_differ_from_the_phase_0_map(family):
    """Not the phase-0 map again: the scaled map [Phi, Gamma] moves by 0.92 (phase 0.25) and
    1.42 (0.5) in spectral norm, a third and a half of what the ends of the roll inertia's range
    move it (3.06, docs/design.md), the state block alone by 0.33 and 0.23."""
    nominal = family.nominal.plant
    x_scale, v_scale = bryson_weights(nominal.states, VIRTUAL)
    Sx = np.diag(x_scale)
    moved = {}
    for p in phase_plants(family):
        if p.delay == family.nominal.delay:
            moved[p.phase] = (map_distance(p.plant, nominal, x_scale, v_scale),
                              np.linalg.norm(np.linalg.solve(Sx, (p.plant.Phi - nominal.Phi) @ Sx), 2))
    assert moved[0.25][0] > 0.5 and moved[0.5][0] > 0.5
    inertia = next(r["effect"] for r in family.ranking if r["name"] == PARAMETER)
    assert 0.25 < moved[0.25][0] / inertia < 0.55 and 0.25 < moved[0.5][0] / inertia < 0.55
    assert moved[0.25][1] > 0.1 and moved[0.5][1] > 0.1


def test_weights_are_the_phase_0_nominal_plants(family):
    """The nominal roll inertia at t = (nominal - low) / (high - low) of its declared range: at
    delay node k, weight 1 - t on the low corner's vertex k and t on the high corner's
    (vertex index corner * nodes + k)."""
    unc = load_species("drosophila").uncertainty[PARAMETER]
    t = (unc.nominal - unc.low) / (unc.high - unc.low)
    assert 0 < t < 1
    nodes = len(family.delays)
    for p in phase_plants(family):
        k = family.delays.index(p.delay)
        assert set(p.weights) == {k, nodes + k}, p.label
        assert p.weights[k] == pytest.approx(1 - t, abs=1e-12)
        assert p.weights[nodes + k] == pytest.approx(t, abs=1e-12)


def test_drawn_plants_at_the_drawn_phase(family):
    """The drawn plant is sampled at the phase the campaign draws for it (its sample of the
    restricted box, the delay over the design's range); without phases, at phase 0."""
    sp = load_species("drosophila")
    box = dataclasses.replace(sp, uncertainty={
        PARAMETER: sp.uncertainty[PARAMETER],
        "sensing_delay": Uncertainty("sensing_delay", DELAYS[0], *DELAYS, "uniform", None, "s", "test")})
    sample = draw_samples(box, 1, 0, DELAYS[0])[0]
    drawn = [r for r in family.remainder if r.label.startswith("drawn")]
    assert len(drawn) == 1
    assert drawn[0].phase == sample.sample_phase and 0 < sample.sample_phase < 1
    assert drawn[0].delay == sample.delay and drawn[0].values == {PARAMETER: sample.values[PARAMETER]}


@pytest.mark.parametrize("phases", [(0.0,), (1.0,), (-0.25,), (0.25, 1.5), (float("nan"),), (0.5, 0.5), ("quarter",)])
def test_bad_phases_are_refused(phases):
    with pytest.raises(ValueError, match=r"phases = .*\(0, 1\)"):
        map_family("drosophila", include=(PARAMETER,), phases=phases)


def test_cli_robust_passes_the_phases(monkeypatch, capsys):
    """`design robust --model sampled --phases ...` reaches map_family (a stand-in that stops
    there); none given: the default; a bad phase: exit 2 with map_family's message."""
    import pyfmu.polytope
    from pyfmu.cli import main
    seen = []

    def stop(species, **kwargs):
        seen.append(kwargs)
        raise ValueError("stand-in family")
    real = pyfmu.polytope.map_family
    monkeypatch.setattr(pyfmu.polytope, "map_family", stop)
    for extra in (["--phases", "0.25", "0.5"], ["--phases"], []):
        assert main(["design", "robust", "--model", "sampled", "--decay-rate", "2", *extra]) == 2
    assert "stand-in family" in capsys.readouterr().err
    assert seen[0]["phases"] == (0.25, 0.5) and seen[1]["phases"] == () and "phases" not in seen[2]
    monkeypatch.setattr(pyfmu.polytope, "map_family", real)
    assert main(["design", "robust", "--model", "sampled", "--phases", "1.5"]) == 2
    err = capsys.readouterr().err
    assert "phases = (1.5,)" in err and "Traceback" not in err


def test_sample_maps_of_the_nominal_sample_is_the_sampled_models_map():
    """``sample_maps`` of the campaign's nominal plant (nominal values set as FMU parameters,
    phase 0, terms off) against the sampled model of the species' own FMU at its start values
    (``pyfmu.analysis.sampled_report``, another path to the trim and the map): the same map."""
    from design.campaign import nominal_sample
    from design.plant import DiscretePlant
    from pyfmu import analysis
    from pyfmu.polytope import sample_maps
    delay = 7e-3
    got = sample_maps("drosophila", [nominal_sample(load_species("drosophila"), delay)])[0]
    ref = DiscretePlant.from_dict(analysis.sampled_report("drosophila", got.sample_time, delay))
    assert got.delay == ref.delay == delay and got.states == ref.states and got.inputs == ref.inputs
    for name in ("Phi", "Gamma_first", "Gamma_second"):
        a, b = getattr(got, name), getattr(ref, name)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), name


def test_without_the_nominal_phase_maps_the_drawn_plants_keep_their_phase(family):
    """nominal_phase_maps=False (design.lqr_delays lays out its own): no nominal plant at another
    phase, and the drawn plant is the same map at the same phase as with them."""
    bare = map_family("drosophila", dominant=1, include=(PARAMETER,), remainder_samples=1, delay_range=DELAYS,
                      phases=PHASES, nominal_phase_maps=False)
    assert phase_plants(bare) == []
    (with_maps,) = [r for r in family.remainder if r.label.startswith("drawn")]
    (without,) = [r for r in bare.remainder if r.label.startswith("drawn")]
    assert without.phase == with_maps.phase > 0 and without.label == with_maps.label
    assert np.array_equal(without.plant.Phi, with_maps.plant.Phi)
