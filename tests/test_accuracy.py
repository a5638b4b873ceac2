"""pyfmu.accuracy: the relative time-step error the benchmarks and docs/model.md quote."""
import numpy as np
import pytest

from pyfmu import accuracy
from pyfmu.simulate import BODY_STATES


def test_relative_error_by_hand():
    """e_i = |x_i(t*) - x_ref,i(t*)| / max(max_{t<=t*} |x_ref,i|, floor_i): worked by hand for x
    (range 2 m beats its floor), psi (a zero reference: the 1e-5 rad floor) and q."""
    ref = np.zeros((3, 12))
    test = np.zeros((3, 12))
    ix, ipsi, iq = (BODY_STATES.index(n) for n in ("x", "psi", "q"))
    ref[:, ix] = [0.5, -2.0, 1.0]
    test[1, ix] = -1.5           # |(-1.5) - (-2.0)| / 2 = 0.25 at k = 1
    test[1, ipsi] = 3e-5         # 3e-5 / 1e-5 = 3
    ref[:, iq] = [0.0, 10.0, 40.0]
    test[1, iq] = 11.0           # 1 / 10 at k = 1 (the sample at k = 2 is beyond t*)
    e = accuracy.relative_errors(test, ref, 1)
    assert e[ix] == pytest.approx(0.25) and e[ipsi] == pytest.approx(3.0) and e[iq] == pytest.approx(0.1)
    assert np.count_nonzero(e) == 3
    over = accuracy.relative_errors_over_time(test, ref, 1)      # k = 0: |0 - 0.5| / 2 = 0.25 as well
    assert over[ix] == pytest.approx(0.25) and over[ipsi] == pytest.approx(3.0)


def test_error_sample_is_the_first_output_after_the_wingbeats():
    """t* = k 1 ms is the first output time at or after 20 periods: 20 / 218 Hz = 91.74 ms -> 92."""
    assert accuracy.error_sample(218.0) == 92
    assert accuracy.error_sample(200.0) == 100      # exactly 100 ms: that sample, not the next


def test_errors_fall_with_the_steps(fmu, species):
    """The benchmark's start and a lateral one: at 4 N steps per wingbeat the error is at least
    ten times smaller than at N (slower than the methods' orders, docs/model.md, but it
    converges; the symmetric starts' 1e-6 at the default is tests/test_standards.py's).  The
    error is erratic in N (for the sideslip start it changes several-fold between N = 68, 72
    and 76), so the largest at N = 68, 72, 76 is compared with the largest at four times each."""
    near = [68, 72, 76]
    for name in ("bench", "sideslip"):
        e = [x.max() for x in accuracy.step_errors(fmu, species, accuracy.STARTS[name], near + [4 * n for n in near])]
        assert max(e[3:]) < max(e[:3]) / 10, (name, e)
