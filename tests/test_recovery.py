"""Oracles for design.recovery.assess: hand-made signals whose settle time and tumble follow on
paper from their closed forms."""
import math

import numpy as np
import pytest

from design.recovery import ANGLE_BAND, VELOCITY_BAND, assess, tilt_deviation, wrap_angle
from pyfmu.simulate import BODY_STATES

T = 1e-3                        # s, sample period of the hand-made runs
TIME = np.arange(0, 0.2 + T / 2, T)


def hover(**signals):
    """All twelve deviations zero except the given ones."""
    out = {s: np.zeros_like(TIME) for s in BODY_STATES}
    out.update({k: np.asarray(v, dtype=float) for k, v in signals.items()})
    return out


def first_sample_at_or_after(t):
    return math.ceil(t / T - 1e-9) * T


def test_bands_are_the_issue_s():
    assert ANGLE_BAND == pytest.approx(math.radians(2.0))
    assert VELOCITY_BAND == 0.02


def test_exponential_pitch_settles_where_the_closed_form_says():
    tau = 0.010
    # 40 deg e^(-t/tau) <= 2 deg  <=>  t >= tau ln 20 = 29.96 ms: the first sample is 30 ms
    r = assess(TIME, hover(theta=math.radians(40) * np.exp(-TIME / tau)))
    assert r.recovered and not r.tumbled and r.reason == ""
    assert r.settle_time == pytest.approx(first_sample_at_or_after(tau * math.log(20)))
    assert r.settle_time >= 0.029          # a lower bound the unperturbed hover (settle 0) fails
    assert r.settle_times["theta"] == r.settle_time and r.settle_times["phi"] == 0.0


def test_the_unperturbed_hover_settles_at_zero_so_a_lower_bound_fails():
    r = assess(TIME, hover())
    assert r.recovered and r.settle_time == 0.0
    assert not r.settle_time >= 0.029


def test_the_slowest_of_the_six_sets_the_settle_time():
    tau = 0.010
    # u: 0.2 e^(-t/tau) <= 0.02 at tau ln 10 = 23.0 ms; phi: 30 deg e^(-t/2tau) <= 2 deg at 2 tau ln 15 = 54.2 ms
    r = assess(TIME, hover(u=0.2 * np.exp(-TIME / tau), phi=math.radians(30) * np.exp(-TIME / (2 * tau))))
    assert r.settle_times["u"] == pytest.approx(first_sample_at_or_after(tau * math.log(10)))
    assert r.settle_time == pytest.approx(first_sample_at_or_after(2 * tau * math.log(15)))
    assert r.recovered


def test_leaving_the_band_again_moves_the_settle_time():
    theta = math.radians(40) * np.exp(-TIME / 0.010)
    theta[(TIME > 0.0795) & (TIME < 0.0905)] = math.radians(3)        # 80..90 ms outside again
    r = assess(TIME, hover(theta=theta))
    assert r.recovered and r.settle_time == pytest.approx(0.091)


def test_a_permanent_offset_is_not_recovered_and_said_in_words():
    r = assess(TIME, hover(theta=math.radians(40) * np.exp(-TIME / 0.010) + math.radians(4)))
    assert not r.recovered and not r.tumbled and r.settle_time == math.inf
    assert "pitch" in r.reason and "2 deg" in r.reason and "end" in r.reason
    r = assess(TIME, hover(w=np.full_like(TIME, 0.03)))
    assert not r.recovered and "w" in r.reason and "0.02 m/s" in r.reason


def test_a_roll_through_180_deg_is_a_tumble_at_the_sample_it_passes_90():
    # phi = 30 deg + 3000 deg/s t passes 90 deg at 20 ms, 180 deg at 50 ms (and wraps)
    phi = wrap_angle(math.radians(30) + math.radians(3000) * TIME)
    r = assess(TIME, hover(phi=phi))
    assert r.tumbled and not r.recovered and r.settle_time == math.inf
    assert r.tumble_time == pytest.approx(0.021)          # first sample beyond 90 deg
    assert r.reason.startswith("tumbled: roll passed 90 deg at 21 ms")
    assert r.peak_tilt == pytest.approx(math.pi, abs=math.radians(3.1))


def test_a_full_roll_that_ends_level_is_still_a_tumble():
    # one whole turn by 100 ms, then level: within the bands at the end, but it tumbled
    phi = wrap_angle(np.where(TIME < 0.1, 2 * math.pi * TIME / 0.1, 0.0))
    r = assess(TIME, hover(phi=phi))
    assert r.tumbled and not r.recovered


def test_roll_100_that_recovers_is_no_tumble():
    tau = 0.010
    r = assess(TIME, hover(phi=math.radians(100) * np.exp(-TIME / tau)))
    assert not r.tumbled and r.recovered
    assert r.settle_time == pytest.approx(first_sample_at_or_after(tau * math.log(50)))


def test_roll_100_that_grows_or_swings_through_past_90_is_a_tumble():
    grows = math.radians(100) + math.radians(400) * TIME          # 105 deg at 12.5 ms: beyond from 13 ms
    r = assess(TIME, hover(phi=wrap_angle(grows)))
    assert r.tumbled and r.tumble_time == pytest.approx(0.013)
    # up to 103 deg over the first 10 ms (within the 5 deg margin), then back: no tumble
    phi = np.where(TIME <= 0.01, math.radians(100) + math.radians(3) * np.sin(math.pi * TIME / 0.01),
                   math.radians(100) * np.exp(-(TIME - 0.01) / 0.01))
    r = assess(TIME, hover(phi=phi))
    assert not r.tumbled and r.recovered
    swings = math.radians(100) * np.cos(2 * math.pi * 5 * TIME) * np.exp(-TIME / 1.0)   # to about -90.5 deg at 100 ms
    r = assess(TIME, hover(phi=swings))
    assert r.tumbled and 0.09 < r.tumble_time < 0.11


def test_pitch_past_90_deg_through_the_euler_flip_is_a_tumble():
    # a pitch-up of 60 + 1000 deg/s t deg: past 90 deg at 30 ms the ZYX angles turn into
    # theta = 180 deg - pitch, phi = psi = 180 deg
    pitch = math.radians(60) + math.radians(1000) * TIME
    flipped = pitch > math.pi / 2
    theta = np.where(flipped, math.pi - pitch, pitch)
    phi = np.where(flipped, math.pi, 0.0)
    psi = np.where(flipped, -math.pi, 0.0)
    r = assess(TIME, hover(theta=theta, phi=phi, psi=psi))
    assert r.tumbled and r.tumble_time == pytest.approx(0.031)
    # the reason names the axis that tipped over, not the roll the flip makes of it
    assert r.reason.startswith("tumbled: pitch passed 90 deg at 31 ms")
    assert np.max(np.abs(theta)) <= math.pi / 2 + 1e-12      # theta alone never showed it


def test_yaw_deviation_across_the_wrap_is_small():
    # the heading sits 1 deg on the other side of +-180: the deviation is -1 deg, not 359 deg
    r = assess(TIME, hover(psi=np.full_like(TIME, math.radians(359))))
    assert r.recovered and r.settle_time == 0.0


def test_tilt_is_the_closed_form():
    assert tilt_deviation(math.radians(30), 0.0) == pytest.approx(math.radians(30))
    assert tilt_deviation(math.radians(60), math.radians(60)) == pytest.approx(math.acos(0.25))
    assert tilt_deviation(math.pi, 0.0) == pytest.approx(math.pi)


def test_non_finite_samples_are_not_recovered():
    theta = np.zeros_like(TIME)
    theta[-1] = np.nan
    r = assess(TIME, hover(theta=theta))
    assert not r.recovered and "non-finite" in r.reason and "theta" in r.reason


def test_hold_asks_for_time_inside_before_the_end():
    theta = np.where(TIME < 0.195, math.radians(5), 0.0)      # inside only from 195 ms
    assert assess(TIME, hover(theta=theta)).recovered
    r = assess(TIME, hover(theta=theta), hold=0.010)
    assert not r.recovered and "before the end" in r.reason


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="lack w"):
        s = hover()
        del s["w"]
        assess(TIME, s)
    with pytest.raises(ValueError, match="'theta'"):
        assess(TIME, hover(theta=np.zeros(3)))
    with pytest.raises(ValueError, match="increasing"):
        assess(TIME[::-1], hover())
