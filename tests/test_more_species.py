"""More species through the same analysis; where a published eigen-analysis exists, the mode
structure agrees."""
import pytest

from pyfmu import analysis, paper


@pytest.mark.parametrize("key", ["bumblebee", "hawkmoth"])
def test_species_trims_and_has_modes(key):
    """The trim's commands flown on the tethered CS FMU (not the averaged model the trim solved
    on) hold the weight within 1e-6 and no pitch torque; the modes of each plane are the
    eigenvalues of its block (their sum is the block's trace, which the mode naming must keep)."""
    import numpy as np
    from pyfmu.hover import LATERAL, LONGITUDINAL
    from pyfmu.tethered import stroke_average
    a = analysis.analysis(key)
    sp = a.species
    loads = stroke_average(a.fmu, frequency=a.trim.inputs["frequency"], inputs=a.trim.inputs, steps_per_wingbeat=800)
    assert -loads["Fz"] == pytest.approx(sp.mass * sp.gravity, rel=1e-6)
    assert abs(loads["My"]) < 1e-6 * sp.mass * sp.gravity * sp.wing_length
    rep = analysis.modes_report(key)
    for plane, names in (("longitudinal", LONGITUDINAL), ("lateral", LATERAL)):
        eigs = [complex(*e) if isinstance(e, (list, tuple)) else complex(e) for e in rep[plane]["fmu"]]
        trace = np.trace(a.linear.subsystem(names))
        assert sum(eigs).real == pytest.approx(trace, rel=1e-9)


def test_bumblebee_mode_structure_as_sun_and_xiong_2005():
    """Sun & Xiong 2005 (CFD): longitudinal = unstable oscillatory + fast and slow subsidence.
    The quasi-steady model has the same structure; its time scales are within a factor 2.5
    (printed by `hoverfmu modes --species bumblebee`)."""
    rep = analysis.modes_report("bumblebee")
    ours = {m["name"]: complex(*m["eigenvalue"]) for m in rep["longitudinal"]["fmu_modes"]}
    assert set(ours) == {"fast subsidence", "oscillatory (unstable)", "slow subsidence"}
    published = {m["name"]: complex(*m["eigenvalue"]) for m in paper.published_modes("bumblebee")["longitudinal"]}
    pairs = [("oscillatory (unstable)", "unstable oscillatory"), ("fast subsidence", "fast subsidence"),
             ("slow subsidence", "slow subsidence")]
    for mine, theirs in pairs:
        key = next(k for k in published if theirs.split()[0] in k and theirs.split()[-1] in k)
        ratio = abs(ours[mine]) / abs(published[key])
        assert 0.4 < ratio < 2.5, (mine, ours[mine], published[key])
