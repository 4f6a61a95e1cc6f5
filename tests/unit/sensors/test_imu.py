"""IMU noise model: Allan figures of a 1 h static recording, determinism, covariances, biases."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch

from impc.config import problem
from impc.dynamics.rotation import euler_to_matrix
from impc.sensors.allan import (
    FLICKER_FLOOR_FACTOR,
    allan_deviation,
    bias_instability,
    gauss_markov_allan_variance,
    random_walk_coefficient,
    white_allan_variance,
)
from impc.sensors.imu import ImuModel, ImuNoiseParams, specific_force

G0 = 9.80665
RATE_HZ = 200.0
# Datasheet figures converted by hand (independent of the module's properties).
ARW_RAD_SQRT_S = 0.08 * math.pi / 180 / 60  # 0.08 deg/√h
VRW_M_S_SQRT_S = 0.025 / 60  # 0.025 (m/s)/√h
GYRO_BI_RAD_S = 1.2 * math.pi / 180 / 3600  # 1.2 deg/h
ACCEL_BI_M_S2 = 14e-6 * G0  # 14 µG
GYRO_TURN_ON_RAD_S = 0.1 * math.pi / 180
ACCEL_TURN_ON_M_S2 = 2e-3 * G0


def gens(*seeds: int) -> list[np.random.Generator]:
    return [np.random.default_rng(s) for s in seeds]


def rest_inputs(b: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    omega = torch.zeros(b, n, 3, dtype=torch.float64)
    force = torch.zeros(b, n, 3, dtype=torch.float64)
    force[..., 2] = G0
    return omega, force


@pytest.fixture(scope="module")
def static_hour() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One hour at rest, level, 200 Hz: (taus, adev (K, 6), samples (n, 6), initial bias)."""
    model = ImuModel(ImuNoiseParams(), gens(2025), unit_seed=3)
    bias0 = torch.cat(model.bias, -1)[0].numpy()
    gyro, accel = model.measure_sequence(*rest_inputs(1, 720_000))
    samples = torch.cat((gyro, accel), -1)[0].numpy()
    taus, adev = allan_deviation(samples, 1.0 / RATE_HZ, points_per_decade=8)
    return taus, adev, samples, bias0


DATASHEET = {  # Allan-curve read-out -> (the value set per axis: gyro ×3, accel ×3; tolerance)
    "random walk at 1 s":
        (random_walk_coefficient, [ARW_RAD_SQRT_S] * 3 + [VRW_M_S_SQRT_S] * 3, 0.10),
    "bias-instability floor": (bias_instability, [GYRO_BI_RAD_S] * 3 + [ACCEL_BI_M_S2] * 3, 0.30),
}  # fmt: skip


@pytest.mark.parametrize("quantity", sorted(DATASHEET))
def test_allan_readout_matches_datasheet(
    static_hour: tuple[np.ndarray, ...], quantity: str
) -> None:
    readout, expected, atol = DATASHEET[quantity]
    taus, adev, _, _ = static_hour
    ratio = readout(taus, adev) / np.array(expected)
    print(f"{quantity} ratio measured/set:", np.round(ratio, 4))
    np.testing.assert_allclose(ratio, 1.0, atol=atol)


def test_bias_instability_floor_lies_between_10_s_and_6_min(
    static_hour: tuple[np.ndarray, ...],
) -> None:
    taus, adev, _, _ = static_hour
    tau_min = taus[np.argmin(adev, axis=0)]
    assert np.all(tau_min > 10.0)
    assert np.all(tau_min < 360.0)


def test_allan_curve_matches_the_analytic_model(static_hour: tuple[np.ndarray, ...]) -> None:
    taus, adev, _, _ = static_hour
    p = ImuNoiseParams()
    use = taus <= 100.0  # ≥ 36 independent clusters
    for cols, n, sigma, tc in (
        (slice(0, 3), ARW_RAD_SQRT_S, p.gyro_bias_gm_sigma_rad_s, p.gyro_bias_corr_time_s),
        (slice(3, 6), VRW_M_S_SQRT_S, p.accel_bias_gm_sigma_m_s2, p.accel_bias_corr_time_s),
    ):
        model = np.sqrt(
            white_allan_variance(taus, n) + gauss_markov_allan_variance(taus, sigma, tc)
        )
        # RMS over the three axes: one axis alone scatters by up to ~25 % at τ ~ 100 s.
        rms = np.sqrt(np.mean(adev[:, cols] ** 2, axis=1))
        np.testing.assert_allclose(rms[use], model[use], rtol=0.10)


def test_derived_gauss_markov_sigma_puts_the_floor_at_bias_instability() -> None:
    p = ImuNoiseParams()
    taus = np.geomspace(1.0, 1.8926 * 300.0, 20_000)
    for n, sigma, b in (
        (ARW_RAD_SQRT_S, p.gyro_bias_gm_sigma_rad_s, GYRO_BI_RAD_S),
        (VRW_M_S_SQRT_S, p.accel_bias_gm_sigma_m_s2, ACCEL_BI_M_S2),
    ):
        curve = np.sqrt(
            white_allan_variance(taus, n) + gauss_markov_allan_variance(taus, sigma, 300.0)
        )
        assert curve.min() / FLICKER_FLOOR_FACTOR == pytest.approx(b, rel=1e-5)
        assert 0 < np.argmin(curve) < taus.size - 1


def test_white_noise_variance_equals_message_covariance(
    static_hour: tuple[np.ndarray, ...],
) -> None:
    _, _, samples, _ = static_hour
    model = ImuModel(ImuNoiseParams(), gens(0), unit_seed=0)
    var_g = ARW_RAD_SQRT_S**2 * RATE_HZ  # σ² = ARW² · rate
    var_a = VRW_M_S_SQRT_S**2 * RATE_HZ
    torch.testing.assert_close(model.gyro_cov, torch.eye(3, dtype=torch.float64) * var_g)
    torch.testing.assert_close(model.accel_cov, torch.eye(3, dtype=torch.float64) * var_a)
    assert var_g == pytest.approx(1.0831e-7, rel=1e-4)
    # The hour's sample variance: white noise plus the (tiny) GM wander.
    emp = samples.var(axis=0)
    np.testing.assert_allclose(emp, [var_g] * 3 + [var_a] * 3, rtol=0.02)
    f32 = ImuModel(ImuNoiseParams(), gens(0), unit_seed=0, dtype=torch.float32)
    assert f32.gyro_cov.dtype == torch.float32


def test_static_reading_is_plus_g_up(static_hour: tuple[np.ndarray, ...]) -> None:
    _, _, samples, bias0 = static_hour
    mean = samples.mean(axis=0)
    # mean − initial bias = true reading + (GM mean over the hour − GM start): a few σ_b.
    p = ImuNoiseParams()
    tol = 4.0 * np.array([p.gyro_bias_gm_sigma_rad_s] * 3 + [p.accel_bias_gm_sigma_m_s2] * 3)
    assert np.all(np.abs(mean - bias0 - [0, 0, 0, 0, 0, G0]) < tol)
    assert mean[5] == pytest.approx(G0, abs=0.1)


def test_specific_force_frames() -> None:
    level = torch.eye(3, dtype=torch.float64).expand(2, 3, 3)
    rest = torch.zeros(2, 3, dtype=torch.float64)
    torch.testing.assert_close(
        specific_force(level, rest), torch.tensor([[0, 0, G0]] * 2, dtype=torch.float64)
    )
    roll90 = euler_to_matrix(torch.tensor([math.pi / 2, 0.0, 0.0], dtype=torch.float64))
    # Rolled right-wing-down by 90°: body +y (left) points up, so it reads +g.
    torch.testing.assert_close(
        specific_force(roll90, torch.zeros(3, dtype=torch.float64)),
        torch.tensor([0, G0, 0], dtype=torch.float64),
    )
    free_fall = torch.tensor([0.0, 0.0, -G0], dtype=torch.float64)
    torch.testing.assert_close(
        specific_force(roll90, free_fall), torch.zeros(3, dtype=torch.float64)
    )


def test_same_seed_same_samples_and_other_seed_differs() -> None:
    omega, force = rest_inputs(1, 300)
    a = ImuModel(ImuNoiseParams(), gens(42), unit_seed=1).measure_sequence(omega, force)
    b = ImuModel(ImuNoiseParams(), gens(42), unit_seed=1).measure_sequence(omega, force)
    c = ImuModel(ImuNoiseParams(), gens(43), unit_seed=1).measure_sequence(omega, force)
    assert torch.equal(a[0], b[0])
    assert torch.equal(a[1], b[1])
    assert not torch.equal(a[0], c[0])


def test_batch_equals_single_runs_bit_for_bit() -> None:
    seeds = (10, 11, 12)
    rng = torch.Generator().manual_seed(99)
    omega = torch.randn(3, 1100, 3, generator=rng, dtype=torch.float64)
    force = torch.randn(3, 1100, 3, generator=rng, dtype=torch.float64)
    batch = ImuModel(ImuNoiseParams(), gens(*seeds), unit_seed=5)
    out_b = [batch.measure(omega[:, k], force[:, k]) for k in range(1100)]  # crosses a block
    gyro_b = torch.stack([o[0] for o in out_b], 1)
    accel_b = torch.stack([o[1] for o in out_b], 1)
    for i, s in enumerate(seeds):
        single = ImuModel(ImuNoiseParams(), gens(s), unit_seed=5)
        out_s = [single.measure(omega[i : i + 1, k], force[i : i + 1, k]) for k in range(1100)]
        assert torch.equal(gyro_b[i], torch.stack([o[0][0] for o in out_s]))
        assert torch.equal(accel_b[i], torch.stack([o[1][0] for o in out_s]))
    seq = ImuModel(ImuNoiseParams(), gens(*seeds), unit_seed=5).measure_sequence(omega, force)
    one = ImuModel(ImuNoiseParams(), gens(seeds[1]), unit_seed=5).measure_sequence(
        omega[1:2], force[1:2]
    )
    assert torch.equal(seq[0][1], one[0][0])
    assert torch.equal(seq[1][1], one[1][0])


def test_step_and_sequence_forms_agree() -> None:
    rng = torch.Generator().manual_seed(5)
    omega = torch.randn(2, 1500, 3, generator=rng, dtype=torch.float64)
    force = torch.randn(2, 1500, 3, generator=rng, dtype=torch.float64)
    stepper = ImuModel(ImuNoiseParams(), gens(1, 2), unit_seed=9)
    steps = [stepper.measure(omega[:, k], force[:, k]) for k in range(1500)]
    gyro_s = torch.stack([s[0] for s in steps], 1)
    accel_s = torch.stack([s[1] for s in steps], 1)
    seq = ImuModel(ImuNoiseParams(), gens(1, 2), unit_seed=9)
    g1, a1 = seq.measure_sequence(omega[:, :700], force[:, :700])
    g2, a2 = seq.measure_sequence(omega[:, 700:], force[:, 700:])
    torch.testing.assert_close(torch.cat((g1, g2), 1), gyro_s, rtol=0.0, atol=1e-15)
    torch.testing.assert_close(torch.cat((a1, a2), 1), accel_s, rtol=0.0, atol=1e-14)
    torch.testing.assert_close(
        torch.cat(seq.bias, -1), torch.cat(stepper.bias, -1), rtol=0.0, atol=1e-16
    )


def test_float32_sees_the_same_noise_and_gradients_flow() -> None:
    omega = torch.zeros(1, 3, dtype=torch.float32, requires_grad=True)
    force = torch.tensor([[0.0, 0.0, G0]], dtype=torch.float32)
    g32, _ = ImuModel(ImuNoiseParams(), gens(8), unit_seed=2, dtype=torch.float32).measure(
        omega, force
    )
    g64, _ = ImuModel(ImuNoiseParams(), gens(8), unit_seed=2).measure(
        omega.double(), force.double()
    )
    assert g32.dtype == torch.float32
    torch.testing.assert_close(g32, g64.float())
    (grad,) = torch.autograd.grad(g32.sum(), omega)
    assert torch.equal(grad, torch.ones(1, 3))


def test_noise_free_returns_inputs() -> None:
    omega, force = rest_inputs(2, 5)
    generators = gens(1, 2)
    model = ImuModel(ImuNoiseParams(), generators, unit_seed=0, noise_free=True)
    g, a = model.measure_sequence(omega, force)
    untouched = np.random.default_rng(1).bit_generator.state
    assert generators[0].bit_generator.state == untouched  # no draws
    assert torch.equal(g, omega)
    assert torch.equal(a, force)
    assert torch.equal(model.bias[0], torch.zeros(2, 3, dtype=torch.float64))


def test_turn_on_bias_statistics() -> None:
    p = ImuNoiseParams()
    frac = p.turn_on_unit_fraction
    # Many flights of one unit: the spread is the per-flight part √(1-f)·σ.
    model = ImuModel(p, gens(*range(4000)), unit_seed=77)
    unit_g, unit_a = model.unit_bias
    bg, ba = model.bias
    flight_sd_g = (bg - unit_g).std().item() / (math.sqrt(1 - frac) * GYRO_TURN_ON_RAD_S)
    flight_sd_a = (ba - unit_a).std().item() / (math.sqrt(1 - frac) * ACCEL_TURN_ON_M_S2)
    assert flight_sd_g == pytest.approx(1.0, abs=0.04)
    assert flight_sd_a == pytest.approx(1.0, abs=0.04)
    torch.testing.assert_close(
        bg.mean(0), unit_g, rtol=0.0, atol=4 * GYRO_TURN_ON_RAD_S / math.sqrt(8000)
    )
    # One flight on each of many units: the total spread is the datasheet σ. The unit seed
    # equals the flight seed on purpose: the salted unit stream must stay independent.
    totals = torch.cat([torch.cat(ImuModel(p, gens(u), unit_seed=u).bias, -1) for u in range(1500)])
    total_sd_g = totals[:, :3].std().item() / GYRO_TURN_ON_RAD_S
    total_sd_a = totals[:, 3:].std().item() / ACCEL_TURN_ON_M_S2
    print(f"turn-on sd / set: flight {flight_sd_g:.3f} {flight_sd_a:.3f}", end=" ")
    print(f"total {total_sd_g:.3f} {total_sd_a:.3f}")
    assert total_sd_g == pytest.approx(1.0, abs=0.06)
    assert total_sd_a == pytest.approx(1.0, abs=0.06)
    # All of it fixed per unit: every flight of a unit starts with the same turn-on bias.
    fixed = ImuModel(
        p.model_copy(update={"turn_on_unit_fraction": 1.0}), gens(*range(50)), unit_seed=3
    )
    spread = fixed.bias[0].std(0).max().item()
    assert spread < 3 * p.gyro_bias_gm_sigma_rad_s  # only the GM start remains


@pytest.mark.parametrize("name", list(ImuNoiseParams.model_fields))
def test_negative_or_nan_parameter_raises_naming_it(name: str) -> None:
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match=name) as caught:
            ImuNoiseParams(**{name: bad})
        assert re.match(f"{name}: must be", problem(caught.value))  # one line, naming it


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"gyro_bias_corr_time_s": 0.0}, "gyro_bias_corr_time_s"),
        ({"gyro_bias_corr_time_s": 20.0}, "gyro_bias_corr_time_s"),  # GM cannot make the floor
        ({"accel_bias_corr_time_s": 5.0}, "accel_bias_corr_time_s"),
        ({"turn_on_unit_fraction": 1.5}, "turn_on_unit_fraction"),
    ],
)
def test_inconsistent_parameters_raise(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=name) as caught:
        ImuNoiseParams(**kwargs)
    assert problem(caught.value).startswith(f"{name}:")


def test_model_argument_errors() -> None:
    with pytest.raises(ValueError, match=r"^generators:"):
        ImuModel(ImuNoiseParams(), [], unit_seed=0)
    with pytest.raises(ValueError, match=r"^rate_hz:"):
        ImuModel(ImuNoiseParams(), gens(0), unit_seed=0, rate_hz=0.0)
    with pytest.raises(ValueError, match=r"^unit_seed:"):
        ImuModel(ImuNoiseParams(), gens(0), unit_seed=-1)
    model = ImuModel(ImuNoiseParams(), gens(0, 1), unit_seed=0)
    with pytest.raises(ValueError, match=r"^omega_b:"):
        model.measure(torch.zeros(3, 3), torch.zeros(3, 3))
