from __future__ import annotations

import math

import numpy as np
import pytest

from corobot_env.envs.kinematics import DiffDriveParams, ModelError
from corobot_env.envs.sensors import (
    EncoderParams,
    GpsParams,
    GpsSim,
    InsParams,
    InsSim,
    WheelEncoderSim,
    due_times,
    encoder_wheel_speeds,
    estimator_params_for,
)
from corobot_env.fusion.noise import GpsNoise, InsNoise


def test_due_times_partition_the_timeline() -> None:
    np.testing.assert_array_equal(
        due_times(0, 100_000_000, 50.0), np.array([20, 40, 60, 80, 100]) * 10**6
    )
    assert due_times(0, 100_000_000, 1.0).size == 0
    steps = [due_times(k * 10**8, (k + 1) * 10**8, 1.0) for k in range(35)]
    np.testing.assert_array_equal(np.concatenate(steps), np.arange(1, 4) * 10**9)
    fifty = np.concatenate([due_times(k * 10**8, (k + 1) * 10**8, 50.0) for k in range(10)])
    assert fifty.size == 50 and np.all(np.diff(fifty) == 20_000_000)
    with pytest.raises(ModelError, match="before"):
        due_times(10, 5, 1.0)


def test_encoders_count_distance_without_slip() -> None:
    enc = WheelEncoderSim(EncoderParams(ticks_per_m_left=9750.0, slip_var_per_m=0.0))
    rng = np.random.default_rng(0)
    for _ in range(50):
        counts = enc.step(0.2, -0.1, 0.1, rng)
    # 1 m forward on the left at 9,750 /m, 0.5 m back on the right at 9,400 /m.
    assert abs(counts[0] - 9750) <= 1 and abs(counts[1] + 4700) <= 1
    assert counts.dtype == np.int64
    speeds = encoder_wheel_speeds(counts, 5.0, (9750.0, 9400.0))
    np.testing.assert_allclose(speeds, [0.2, -0.1], atol=2e-4)
    enc.reset()
    assert enc.counts.tolist() == [0, 0]


def test_encoder_slip_statistics_and_bias() -> None:
    params = EncoderParams(slip_var_per_m=0.02**2, slip_bias=0.02)
    ends = []
    for seed in range(400):
        enc, rng = WheelEncoderSim(params), np.random.default_rng(seed)
        for _ in range(20):
            counts = enc.step(0.25, 0.25, 0.2, rng)  # 1 m of ground travel
        ends.append(counts / 9400.0)
    travel = np.array(ends)
    assert travel.mean() == pytest.approx(1.02, abs=0.003)  # 2 % more wheel travel
    assert travel.std(axis=0) == pytest.approx([0.02, 0.02], rel=0.12)  # σ = sqrt(var · 1 m)


def test_ins_noise_bias_and_walk() -> None:
    params = InsParams()
    biases, errs, walks = [], [], []
    for seed in range(300):
        rng = np.random.default_rng(seed)
        ins = InsSim(params)
        ins.reset(rng)
        b0 = ins.yaw_bias
        s = ins.sample(0, 0.0, 0.0, 0.3, rng)
        errs.append(s.yaw - 0.3 - b0)
        ins.sample(400 * 10**9, 0.0, 0.0, 0.3, rng)  # 400 s later
        biases.append(b0)
        walks.append(ins.yaw_bias - b0)
    assert np.std(biases) == pytest.approx(params.yaw_bias0_sigma_rad, rel=0.12)
    assert np.std(errs) == pytest.approx(params.yaw_sigma_rad, rel=0.12)
    assert np.std(walks) == pytest.approx(params.yaw_bias_walk_rad_per_sqrt_s * 20.0, rel=0.12)


def test_ins_yaw_is_wrapped_and_draws_are_fixed() -> None:
    rng = np.random.default_rng(1)
    ins = InsSim(InsParams(yaw_bias0_sigma_rad=0.0))
    ins.reset(rng)
    for k in range(200):
        s = ins.sample(k * 20_000_000, 0.0, 0.0, math.pi - 1e-4, rng)
        assert -math.pi <= s.yaw < math.pi
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    ins.sample(10**12, 0.1, 0.2, 0.3, a)
    b.standard_normal(4)
    assert a.random() == b.random()
    with pytest.raises(ModelError, match="back"):
        ins.sample(0, 0.0, 0.0, 0.0, rng)


def test_gps_gauss_markov_error() -> None:
    params = GpsParams(white_sigma_m=0.0)
    gps, rng = GpsSim(params), np.random.default_rng(3)
    gps.reset(rng)
    err = np.array([gps.sample(k * 10**9, [0.0, 0.0], rng).ne for k in range(40_000)])
    assert err.std(axis=0) == pytest.approx([2.0, 2.0], rel=0.1)
    x = err[:, 0] - err[:, 0].mean()
    lag = 60
    rho = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.07)  # correlation time 60 s
    step = np.diff(err[:, 1])
    assert step.std() == pytest.approx(2.0 * math.sqrt(1 - math.exp(-2 / 60)), rel=0.05)


def test_gps_white_noise_dropouts_and_fixed_draws() -> None:
    params = GpsParams(markov_sigma_m=0.0, white_sigma_m=0.5, dropout_prob=0.3)
    gps, rng = GpsSim(params), np.random.default_rng(4)
    gps.reset(rng)
    fixes = [gps.sample(k * 10**9, [5.0, -1.0], rng) for k in range(4000)]
    got = [f for f in fixes if f is not None]
    assert len(got) / len(fixes) == pytest.approx(0.7, abs=0.025)
    ne = np.array([f.ne for f in got])
    assert ne.mean(axis=0) == pytest.approx([5.0, -1.0], abs=0.03)
    assert ne.std(axis=0) == pytest.approx([0.5, 0.5], rel=0.06)
    assert got[0].sigma_m == 0.5
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    gps.sample(10**13, [0.0, 0.0], a)
    b.standard_normal(4)
    b.random()
    assert a.random() == b.random()


def test_gps_off_indoors_draws_nothing() -> None:
    gps, rng = GpsSim(GpsParams(enabled=False)), np.random.default_rng(2)
    state = rng.bit_generator.state
    gps.reset(rng)
    assert gps.sample(10**9, [0.0, 0.0], rng) is None
    assert rng.bit_generator.state == state


def test_estimator_params_follow_the_sensors() -> None:
    drive = DiffDriveParams(skid_factor=1.5)
    ep = estimator_params_for(drive, EncoderParams(), InsParams(), GpsParams(markov_tau_s=30.0))
    assert ep.track_m == pytest.approx(0.238 * 1.5)
    assert ep.gps_markov_tau_s == 30.0 and ep.pose_walk == (0.0, 0.0, 0.0)
    ep2 = estimator_params_for(drive, EncoderParams(), InsParams(), GpsParams(), track_m=0.3)
    assert ep2.track_m == 0.3


def test_params_validation() -> None:
    with pytest.raises(ModelError, match="ticks_per_m_left"):
        EncoderParams(ticks_per_m_left=0.0)
    with pytest.raises(ModelError, match="rate_hz"):
        InsParams(rate_hz=-1.0)
    with pytest.raises(ModelError, match="markov_tau_s"):
        GpsParams(markov_tau_s=0.0)
    with pytest.raises(ModelError, match="dropout_prob"):
        GpsParams(dropout_prob=2.0)
    with pytest.raises(ModelError, match=r"InsParams\.yaw_sigma_rad must be a finite number ≥ 0"):
        InsParams(yaw_sigma_rad=-0.1)
    with pytest.raises(ModelError, match="finite"):
        WheelEncoderSim(EncoderParams()).step(float("nan"), 0.0, 0.1, np.random.default_rng(0))


def test_sensor_params_extend_the_fusion_noise_classes() -> None:
    # One parameter class per error model (fusion.noise), shared with the synthetic-log generator.
    gps, ins = GpsParams(), InsParams()
    assert isinstance(gps, GpsNoise) and isinstance(ins, InsNoise)
    assert (gps.markov_sigma_m, gps.markov_tau_s, gps.white_sigma_m) == (2.0, 60.0, 0.5)
    assert gps.total_sigma_m == pytest.approx(math.hypot(2.0, 0.5))
    assert ins.roll_pitch_sigma_rad == pytest.approx(math.radians(0.2))
