"""Optimal load orientation from activation curves (paper 000, §2.3) and the circular statistics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from shoulder_pin.errors import ShoulderPinError
from shoulder_pin.olo.curves import (
    OLOError,
    circular_mean_and_spread_rows,
    circular_mean_deg,
    circular_moving_average,
    circular_regression,
    circular_spread_deg,
    mean_olo_deg,
    optimal_load_orientation_curve,
)

PHI = np.arange(360.0)


def bump(centre_deg: float, kappa: float = 8.0, amp: float = 0.5, phi=PHI) -> np.ndarray:
    """Von-Mises-shaped activation curve peaking at ``centre_deg`` with height ``amp``."""
    return amp * np.exp(kappa * (np.cos(np.deg2rad(phi - centre_deg)) - 1.0))


def cdiff(a: float, b: float) -> float:
    """Signed circular difference a − b in (−180, 180] [deg]."""
    return float((a - b + 180.0) % 360.0 - 180.0)


def inside(angle: float, region: tuple[float, float], width: float, tol: float = 1e-9) -> bool:
    return (angle - region[0]) % 360.0 <= width + tol or abs(cdiff(angle, region[0])) <= tol


def test_bump_gives_its_centre():
    r = optimal_load_orientation_curve(PHI, bump(123.0))
    assert r.valid and not r.several_regions and not r.insensitive
    assert abs(r.olo_deg - 123.0) < 0.5
    assert abs(r.olo_deg - 123.0) < 1e-6  # symmetric bump centred on a sample: exact
    (start, end), = r.regions
    assert start < 123.0 < end and r.region_widths[0] == pytest.approx(end - start)
    assert r.smoothed.shape == (360,) and r.max_activation == pytest.approx(r.smoothed.max())
    assert r.threshold == pytest.approx(0.9 * r.max_activation)


def test_bump_across_the_seam():
    r = optimal_load_orientation_curve(PHI, bump(355.0))
    assert abs(cdiff(r.olo_deg, 355.0)) < 0.5 and 354.5 < r.olo_deg < 360.0
    (start, end), = r.regions
    assert start > end  # the interval crosses 0°/360°
    assert 330.0 < start < 355.0 and 0.0 < end < 20.0
    assert cdiff(355.0, start) == pytest.approx(cdiff(end, 355.0), abs=1e-6)  # symmetric about 355
    assert r.region_widths[0] == pytest.approx((end - start) % 360.0)
    # same result as the 123° bump, rotated
    ref = optimal_load_orientation_curve(PHI, bump(123.0))
    assert r.region_widths[0] == pytest.approx(ref.region_widths[0], abs=1e-9)


def test_bump_at_zero_and_off_zero_grid():
    r = optimal_load_orientation_curve(PHI, bump(0.0))
    assert r.olo_deg == pytest.approx(0.0, abs=1e-6) or r.olo_deg == pytest.approx(360.0, abs=1e-6)
    phi = np.arange(0.5, 360.0, 5.0)  # 72 samples, grid starting at 0.5°
    r = optimal_load_orientation_curve(phi, bump(200.5, phi=phi), span=3)
    assert r.olo_deg == pytest.approx(200.5, abs=1e-6)


def test_two_equal_bumps_are_several_regions():
    b = bump(60.0, kappa=20.0)
    r = optimal_load_orientation_curve(PHI, b + np.roll(b, 180))  # peaks at 60° and 240°, exactly equal
    assert r.several_regions and len(r.regions) == 2 and r.valid
    assert sorted(r.region_midpoints) == pytest.approx([60.0, 240.0], abs=1.0)
    assert r.olo_deg == r.region_midpoints[0] == pytest.approx(60.0, abs=1e-6)  # tie: first in φ order
    assert r.region_widths[0] == pytest.approx(r.region_widths[1], abs=1e-9)
    assert inside(240.0, r.regions[1], r.region_widths[1])
    assert not inside(240.0, r.regions[0], r.region_widths[0])


def test_main_region_is_the_higher_bump_and_listed_first():
    curve = bump(300.0, kappa=20.0, amp=0.5) + bump(100.0, kappa=20.0, amp=0.48)
    r = optimal_load_orientation_curve(PHI, curve)
    assert r.several_regions
    assert r.region_midpoints[0] == pytest.approx(300.0, abs=0.5) == r.olo_deg
    assert r.region_midpoints[1] == pytest.approx(100.0, abs=0.5)


def test_smoothing_removes_impulse_noise():
    curve = bump(100.0, kappa=10.0, amp=0.5)
    curve[300] = 1.0  # one-sample spike, higher than the bump (paper §2.3.2: impulse noise)
    raw = optimal_load_orientation_curve(PHI, curve, span=1)
    assert raw.olo_deg == pytest.approx(300.0, abs=0.5)
    r = optimal_load_orientation_curve(PHI, curve)
    assert r.olo_deg == pytest.approx(100.0, abs=0.5) and not r.several_regions


def test_flat_curve_is_insensitive_without_olo():
    r = optimal_load_orientation_curve(PHI, np.full(360, 0.3))
    assert r.valid and r.insensitive and not r.several_regions
    assert r.olo_deg is None
    assert r.regions == ((0.0, 360.0),) and r.region_widths == (360.0,)
    assert np.isnan(r.region_midpoints[0])
    assert r.max_activation == pytest.approx(0.3)


def test_broad_curve_with_a_dip_is_insensitive_but_has_an_olo():
    r = optimal_load_orientation_curve(PHI, 0.5 - bump(90.0, kappa=40.0, amp=0.3))
    assert r.insensitive and r.valid and not r.several_regions
    assert 270.0 < r.region_widths[0] < 360.0
    assert r.olo_deg == pytest.approx(270.0, abs=1e-6)  # opposite the dip
    dip = 0.5 - bump(90.0, kappa=40.0, amp=0.3)
    strict = optimal_load_orientation_curve(PHI, dip, insensitive_span_deg=359.0)
    assert not strict.insensitive


def test_small_activation_is_invalid():
    r = optimal_load_orientation_curve(PHI, bump(123.0, amp=0.015))
    assert not r.valid and r.olo_deg is None
    assert r.max_activation < 0.015 and r.max_activation == pytest.approx(r.smoothed.max())
    assert r.region_midpoints[0] == pytest.approx(123.0, abs=1e-6)  # regions are still reported
    # the 0.02 threshold applies to the smoothed maximum; a custom threshold makes it valid
    ok = optimal_load_orientation_curve(PHI, bump(123.0, amp=0.015), min_activation=0.01)
    assert ok.valid and ok.olo_deg == pytest.approx(123.0, abs=1e-6)
    edge = optimal_load_orientation_curve(PHI, np.full(360, 0.02))
    assert edge.valid


@pytest.mark.parametrize("kappa", [8.0, 20.0, 60.0])
def test_interval_width_matches_the_smoothed_bump(kappa):
    """The 90 % interval of the smoothed bump, found by brute force on a 0.001° grid."""
    r = optimal_load_orientation_curve(PHI, bump(123.0, kappa=kappa))
    fine = np.arange(123.0 - 90.0, 123.0 + 90.0, 0.001)
    # the 15-sample moving average of the continuous bump, evaluated anywhere (samples 1° apart)
    g = np.mean([bump(123.0, kappa=kappa, phi=fine + k) for k in range(-7, 8)], axis=0)
    gmax = np.mean([bump(123.0, kappa=kappa, phi=np.array([123.0 + k])) for k in range(-7, 8)])
    expected = np.count_nonzero(g >= 0.9 * gmax) * 0.001
    assert r.max_activation == pytest.approx(gmax, rel=1e-12)
    assert r.region_widths[0] == pytest.approx(expected, abs=0.05)
    # and on the samples alone: the width lies between (count − 1) and (count + 1) steps
    count = np.count_nonzero(r.smoothed >= 0.9 * r.max_activation)
    assert count - 1 <= r.region_widths[0] <= count + 1


def test_moving_average_of_constant_and_direct_sum():
    assert np.allclose(circular_moving_average(np.full(50, 0.7), 15), 0.7, rtol=0, atol=1e-15)
    rng = np.random.default_rng(0)
    v = rng.random(101)
    for span in (1, 3, 15, 101):
        h = span // 2
        direct = np.array([sum(v[(i + k) % 101] for k in range(-h, h + 1)) / span for i in range(101)])
        assert np.allclose(circular_moving_average(v, span), direct, rtol=0, atol=1e-14)
    assert np.array_equal(circular_moving_average(v, 1), v)
    assert np.allclose(circular_moving_average(v, 101), v.mean())
    many = rng.random((4, 60))
    assert np.allclose(circular_moving_average(many, 15)[2], circular_moving_average(many[2], 15))


def test_circular_mean_and_spread():
    assert circular_mean_deg([350.0, 10.0]) == 0.0
    assert circular_mean_deg([350.0, 20.0]) == pytest.approx(5.0)
    assert circular_mean_deg([0.0, 90.0], weights=[3.0, 1.0]) == pytest.approx(np.degrees(np.arctan2(1, 3)))
    assert circular_mean_deg([-30.0, 300.0]) == pytest.approx(315.0)
    assert circular_spread_deg([42.0, 42.0, 42.0]) == pytest.approx(0.0, abs=1e-6)
    # two angles ±d about the mean: R = cos d, spread = sqrt(−2 ln cos d)
    expected = np.degrees(np.sqrt(-2.0 * np.log(np.cos(np.radians(5.0)))))
    assert circular_spread_deg([355.0, 5.0]) == pytest.approx(expected)
    rng = np.random.default_rng(1)
    a = 350.0 + rng.normal(0.0, 3.0, 2000)  # tight cluster across the seam: ≈ the ordinary sd
    assert circular_spread_deg(a) == pytest.approx(np.std(a), rel=0.02)
    with pytest.raises(OLOError, match="undefined"):
        circular_mean_deg([0.0, 180.0])


def test_circular_mean_and_spread_of_rows_equal_the_one_row_functions():
    """The study's vectorised per-posture mean and spread over loads (NaN = no OLO at that load)."""
    rng = np.random.default_rng(3)
    a = rng.uniform(0.0, 360.0, (300, 12))
    a[rng.random(a.shape) < 0.3] = np.nan
    a[0] = np.nan  # no OLO at any load
    a[1] = [0.0, 180.0] + [np.nan] * 10  # the angles cancel: no mean (the one-row function raises)
    a[2] = [350.0, 10.0] + [np.nan] * 10  # across the seam
    mean, spread = circular_mean_and_spread_rows(a)
    assert np.isnan(mean[:2]).all() and np.isnan(spread[:2]).all()
    assert mean[2] == pytest.approx(0.0, abs=1e-12) and 0.0 <= mean[2] < 360.0
    for i in range(2, len(a)):
        row = a[i][np.isfinite(a[i])]
        assert cdiff(mean[i], circular_mean_deg(row)) < 1e-11
        assert spread[i] == pytest.approx(circular_spread_deg(row), abs=1e-11)


def test_mean_olo_over_loads():
    loads = [(358.0, 0.3), (4.0, 0.5), (1.0, 0.01)]  # (bump centre [deg], height)
    results = [optimal_load_orientation_curve(PHI, bump(c, amp=m)) for c, m in loads]
    assert results[2].olo_deg is None  # invalid, skipped
    assert mean_olo_deg(results) == pytest.approx(1.0, abs=1e-6)
    assert mean_olo_deg(results[2:]) is None


def test_circular_regression_across_360():
    x = np.arange(61.0)
    y = (340.0 + 0.5 * x) % 360.0
    fit = circular_regression(x, y)
    assert fit(0.0) == pytest.approx(340.0) and fit(20.0) == pytest.approx(350.0)
    assert fit(40.0) == 0.0 and fit(60.0) == pytest.approx(10.0)
    assert np.allclose(fit.poly.convert().coef, [340.0, 0.5])
    out = fit(x)
    assert out.shape == x.shape and np.all((out >= 0) & (out < 360))
    assert fit.residual_rms_deg < 1e-9
    rng = np.random.default_rng(2)
    noisy = (340.0 + 0.5 * x + 0.01 * (x - 30) ** 2 + rng.normal(0, 0.5, x.size)) % 360.0
    quad = circular_regression(x, noisy, degree=2)
    assert np.allclose(quad.poly.convert().coef, [349.0, -0.1, 0.01], atol=[0.6, 0.05, 0.001])
    assert 0.3 < quad.residual_rms_deg < 0.7


@pytest.mark.parametrize(
    ("phi", "act", "kw", "match"),
    [
        (PHI[:-1], np.ones(360), {}, "length mismatch"),
        (np.r_[PHI[:100], PHI[101:], 359.5], np.ones(360), {}, "uneven spacing"),
        (np.linspace(0.0, 360.0, 360), np.ones(360), {}, "uneven spacing"),
        (PHI, np.r_[np.ones(359), np.nan], {}, "NaN"),
        (PHI, np.ones(360), {"span": 14}, "odd"),
        (PHI, np.ones(360), {"span": 0}, "odd"),
        (PHI, np.ones(360), {"span": 361}, "span"),
        (PHI, np.ones(360), {"span": 2.5}, "integer"),
        (PHI, np.ones(360), {"ratio": 1.5}, "ratio"),
        (PHI + 360.0, np.ones(360), {}, r"\[0, 360\)"),
    ],
)
def test_bad_input_is_refused(phi, act, kw, match):
    with pytest.raises(OLOError, match=match) as info:
        optimal_load_orientation_curve(phi, act, **kw)
    assert isinstance(info.value, ShoulderPinError) and isinstance(info.value, ValueError)


def test_bad_regression_input_is_refused():
    with pytest.raises(OLOError, match="length mismatch"):
        circular_regression([0, 1, 2], [1, 2])
    with pytest.raises(OLOError, match="distinct"):
        circular_regression([1, 1, 1], [1, 2, 3], degree=1)
    with pytest.raises(OLOError, match="NaN"):
        circular_mean_deg([1.0, np.nan])


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_olo_lies_in_main_region_and_rotates_with_the_curve(data):
    n = data.draw(st.sampled_from([12, 36, 72, 90]))
    act = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)))
    span = data.draw(st.sampled_from([s for s in (1, 3, 5, 15) if s <= n]))
    k = data.draw(st.integers(0, n - 1))
    phi = np.arange(n) * (360.0 / n)
    r = optimal_load_orientation_curve(phi, act, span=span)
    sm = r.smoothed
    assume(np.count_nonzero(sm == sm.max()) == 1)  # a tie between regions has no unique main region
    imax_deg = phi[np.argmax(sm)]
    assert inside(imax_deg, r.main_region, r.region_widths[0])
    assert sum(r.region_widths) <= 360.0 + 1e-9
    if r.olo_deg is not None:
        assert 0.0 <= r.olo_deg < 360.0 and inside(r.olo_deg, r.main_region, r.region_widths[0])
    rot = optimal_load_orientation_curve(phi, np.roll(act, k), span=span)
    assert len(rot.regions) == len(r.regions)
    assert np.allclose(rot.region_widths, r.region_widths, rtol=0, atol=1e-9)
    assert (rot.olo_deg is None) == (r.olo_deg is None)
    if r.olo_deg is not None:
        assert abs(cdiff(rot.olo_deg, r.olo_deg + k * 360.0 / n)) < 1e-9
        for m_rot, m in zip(rot.region_midpoints, r.region_midpoints):
            assert abs(cdiff(m_rot, m + k * 360.0 / n)) < 1e-9
