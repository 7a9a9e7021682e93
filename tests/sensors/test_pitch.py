"""Pitch Earth sensor + RIGA and the IRU: noise statistics, LSB quantisation, bias, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexctl.errors import ParameterError
from flexctl.sensors import pitch as ps


@pytest.fixture(scope="module")
def params(constants):
    return ps.PitchSensorParams.from_constants(constants)


def test_constants(params):
    assert params.earth_sensor_lsb == pytest.approx(math.radians(6.25e-4), rel=1e-15)
    assert params.riga_lsb == pytest.approx(math.radians(4 / 2048), rel=1e-15)
    assert params.earth_sensor_sigma == pytest.approx(math.radians(0.05) / 3, rel=1e-15)
    assert params.riga_sigma == pytest.approx(math.radians(0.006) / 3, rel=1e-15)


def test_noise_statistics_three_sigma(params):
    n = 200_000
    g = ps.draw_pitch_noise(np.random.default_rng(7), n)
    m = ps.measure_pitch(np.zeros(n), np.zeros(n), g, params)
    ang_deg = np.degrees(m.angle)
    rate_deg = np.degrees(m.rate - params.orbit_rate_rad_s)
    # quantisation adds lsb^2/12 to the variance (uniform error, noise >> lsb)
    s_ang = math.sqrt((0.05 / 3) ** 2 + 6.25e-4**2 / 12)
    s_rate = math.sqrt((0.006 / 3) ** 2 + (4 / 2048) ** 2 / 12)
    tol = 4 / math.sqrt(2 * n)  # 4 standard errors of a sample standard deviation
    assert abs(ang_deg.std() / s_ang - 1) < tol
    assert abs(rate_deg.std() / s_rate - 1) < tol + 0.01  # coarse LSB: the /12 rule is approximate
    # fraction inside 3 sigma of a Gaussian: 0.9973
    inside = np.mean(np.abs(ang_deg) <= 0.05)
    assert abs(inside - 0.99730) < 4 * math.sqrt(0.0027 * 0.9973 / n) + 1e-3
    # zero-mean noise: the RIGA mean is the orbit-rate bias (dithered quantiser is unbiased)
    assert abs(np.mean(m.rate) - params.orbit_rate_rad_s) < 4 * params.riga_sigma / math.sqrt(n)
    assert abs(np.mean(m.angle)) < 4 * params.earth_sensor_sigma / math.sqrt(n)


def test_lsb_quantisation_noise_free(constants):
    p = ps.PitchSensorParams.from_constants(
        constants, earth_sensor_noise_3sigma_deg=0.0, riga_noise_3sigma_deg_s=0.0,
        orbit_rate_rad_s=0.0)
    theta = np.linspace(-0.01, 0.01, 1001)
    m = ps.measure_pitch(theta, theta, np.zeros((1001, 2)), p)
    for x, y, lsb in ((theta, m.angle, p.earth_sensor_lsb), (theta, m.rate, p.riga_lsb)):
        k = y / lsb
        np.testing.assert_allclose(k, np.round(k), atol=1e-9)  # integer multiples of the LSB
        assert np.max(np.abs(y - x)) <= 0.5 * lsb * (1 + 1e-12)
    assert ps.quantize(np.array([0.49, 0.51, -0.51, 1.5, 2.5]), 1.0).tolist() == [
        0.0, 1.0, -1.0, 2.0, 2.0]


def test_orbit_rate_bias_on_riga(constants):
    p = ps.PitchSensorParams.from_constants(
        constants, earth_sensor_noise_3sigma_deg=0.0, riga_noise_3sigma_deg_s=0.0)
    m = ps.measure_pitch(np.zeros(3), np.zeros(3), np.zeros((3, 2)), p)
    # 7.29e-5 rad/s = 4.18e-3 deg/s = 2.14 LSB -> 2 LSB after quantisation
    np.testing.assert_allclose(m.rate, 2 * p.riga_lsb, rtol=1e-15)


def test_same_seed_bit_identical_and_batch(params, rng):
    a = ps.draw_pitch_noise(np.random.default_rng(11), 500)
    b = ps.draw_pitch_noise(np.random.default_rng(11), 500)
    assert np.array_equal(a, b)
    seeds = [1, 2, 3, 4]
    noise = np.stack([ps.draw_pitch_noise(np.random.default_rng(s), 50) for s in seeds])
    truth = rng.normal(0, 1e-3, (4, 50, 2))
    for cycle in range(50):
        batch = ps.measure_pitch(truth[:, cycle, 0], truth[:, cycle, 1], noise[:, cycle], params)
        for n, s in enumerate(seeds):
            g = ps.draw_pitch_noise(np.random.default_rng(s), 50)[cycle]
            one = ps.measure_pitch(truth[n:n + 1, cycle, 0], truth[n:n + 1, cycle, 1],
                                   g[None], params)
            assert one.angle[0] == batch.angle[n] and one.rate[0] == batch.rate[n]


def test_iru_ideal_by_default_optional_noise(params, constants):
    ang = np.array([[0.001, -0.002], [0.0, 0.3]])
    rate = np.array([[1e-4, 0.0], [-2e-4, 5e-5]])
    m = ps.measure_iru(ang, rate, params)
    assert np.array_equal(m.angle, ang) and np.array_equal(m.rate, rate)
    noisy = ps.PitchSensorParams.from_constants(
        constants, iru_angle_noise_3sigma_deg=0.003, iru_rate_noise_3sigma_deg_s=0.0003)
    n = 100_000
    g = ps.draw_iru_noise(np.random.default_rng(5), n)
    out = ps.measure_iru(np.zeros((n, 2)), np.zeros((n, 2)), noisy, g)
    tol = 4 / math.sqrt(2 * n)
    assert np.all(np.abs(np.degrees(out.angle).std(axis=0) / 0.001 - 1) < tol)
    assert np.all(np.abs(np.degrees(out.rate).std(axis=0) / 0.0001 - 1) < tol)
    with pytest.raises(ParameterError, match="iru_noise"):
        ps.measure_iru(ang, rate, noisy)


def test_bad_input_named(constants):
    with pytest.raises(ParameterError, match="sensors.riga_lsb_deg_s"):
        ps.PitchSensorParams.from_constants(constants, riga_lsb_deg_s=0.0)
    with pytest.raises(ParameterError, match="sensors.bogus"):
        ps.PitchSensorParams.from_constants({"sensors": {"bogus": 1.0}})
    with pytest.raises(ParameterError, match="sensors.pitch"):
        ps.measure_pitch(np.array([np.nan]), np.zeros(1), np.zeros((1, 2)),
                         ps.PitchSensorParams())


def test_unchecked_kernels_equal_the_checked_ones(rng):
    # the hot loop's entry points are the same implementation, without the checks and copies
    params = ps.PitchSensorParams()
    th, rt = 1e-3 * rng.standard_normal(5), 1e-4 * rng.standard_normal(5)
    g = rng.standard_normal((5, 2))
    a = ps.measure_pitch(th, rt, g, params)
    b = ps._measure_pitch_unchecked(th, rt, g, params)
    np.testing.assert_array_equal(a.angle, b.angle)
    np.testing.assert_array_equal(a.rate, b.rate)
    # independent: the Earth sensor reads the LSB multiple nearest to pitch + sigma g
    lsb, sig = math.radians(params.earth_sensor_lsb_deg), math.radians(0.05) / 3.0
    want = np.array([lsb * round((t + sig * gi) / lsb) for t, gi in zip(th, g[:, 0], strict=True)])
    np.testing.assert_allclose(a.angle, want, rtol=1e-15, atol=1e-18)
    ang, rat = 1e-3 * rng.standard_normal((5, 2)), 1e-4 * rng.standard_normal((5, 2))
    ideal = ps.measure_iru(ang, rat, params)
    fast = ps._measure_iru_unchecked(ang, rat, params, None)
    np.testing.assert_array_equal(ideal.angle, fast.angle)
    assert ideal.angle is not ang and fast.angle is ang  # the public one copies
    noisy = ps.PitchSensorParams(iru_angle_noise_3sigma_deg=0.003, iru_rate_noise_3sigma_deg_s=1e-4)
    gi = rng.standard_normal((5, 2, 2))
    a2 = ps.measure_iru(ang, rat, noisy, gi)
    b2 = ps._measure_iru_unchecked(ang, rat, noisy, gi)
    np.testing.assert_array_equal(a2.rate, b2.rate)
    np.testing.assert_allclose(a2.angle - ang, math.radians(0.001) * gi[:, 0, :], rtol=1e-12)
    with pytest.raises(ParameterError, match="sensors.iru_noise"):
        ps.measure_iru(ang, rat, noisy)


def test_scalar_sensor_model_is_the_array_model_bit_for_bit(params):
    # the single-run loop senses in Python floats: same bits as the array kernels, including
    # halfway cases (round half to even) and the sign of zero readings
    rng = np.random.default_rng(3)
    lsb = params.earth_sensor_lsb
    x = np.concatenate([rng.standard_normal(2000) * 50 * lsb,
                        (np.arange(-20, 21) + 0.5) * lsb, [0.0, -0.0, -0.2 * lsb, 0.3 * lsb]])
    ref = ps._quantize_unchecked(x, lsb)
    got = np.array([ps._quantize_scalar(float(v), lsb) for v in x])
    assert np.array_equal(ref.view(np.int64), got.view(np.int64))
    pitch, rate = rng.standard_normal(500) * 1e-3, rng.standard_normal(500) * 1e-5
    na, nr = rng.standard_normal(500) * 1e-4, rng.standard_normal(500) * 1e-5
    pm = ps._measure_pitch_scaled(pitch, rate, na, nr, params)
    for i in range(500):
        a, r = ps._measure_pitch_scalar(float(pitch[i]), float(rate[i]), float(na[i]),
                                        float(nr[i]), params)
        assert np.float64(a).view(np.int64) == pm.angle[i].view(np.int64)
        assert np.float64(r).view(np.int64) == pm.rate[i].view(np.int64)
