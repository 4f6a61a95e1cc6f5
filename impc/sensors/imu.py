r"""IMU measurement and noise model (Epson M-G365PDC1 class), batched over flights in torch.

Measurement of each axis at sample k (rate 200 Hz by default):

.. math:: \tilde y_k = y_k + b^{unit} + b^{flight} + b^{GM}_k + \sigma_w\,n_k,\qquad
          b^{GM}_{k+1} = \phi\,b^{GM}_k + \sigma_b\sqrt{1-\phi^2}\,\eta_k,\quad
          \phi = e^{-dt/T},

with n, η standard normal. ``y`` is the body rate ω_B (rad/s) for the gyro and the specific
force f_B = Rᵀ(a_W − g_W) (m/s², +g0 on body z when level at rest) for the accelerometer.

* **White noise** of density N (ARW / VRW) gives a per-sample std σ_w = N·√rate, so the
  covariance a ``sensor_msgs/Imu`` message carries is N²·rate on the diagonal.
* **Bias instability** (flicker floor, IEEE coefficient B, floor 0.664 B, see
  :mod:`impc.sensors.allan`) is modelled as a first-order Gauss–Markov process b^GM of
  correlation time T (a field, default 300 s), started from its stationary law. Its σ_b is
  *derived*, not guessed: the smallest σ_b for which the Allan deviation of white + GM,
  :math:`\sqrt{N^2/\tau + \sigma^2_{GM}(\tau)}`, touches the floor 0.664 B, i.e.
  :math:`\sigma_b^2 = \max_\tau (0.664^2B^2 - N^2/\tau)/g(\tau/T)` with g the unit-σ GM Allan
  variance. At that σ_b the curve has a minimum of exactly 0.664 B (gyro at τ ≈ 80 s,
  accelerometer at τ ≈ 45 s with the defaults), rising towards the GM peak at τ ≈ 1.9 T, as a
  datasheet curve does. A correlation time so short that the GM peak comes before white noise
  has fallen to the floor cannot produce it and is rejected. Where N = 0 the GM peak is set
  to the floor instead (σ_b = 0.664 B / 0.6174).
* **Turn-on bias** is constant over a flight: b^unit from the ``unit_seed`` (the same
  physical IMU in every flight), b^flight from the flight's generator, splitting the
  datasheet 1σ variance as ``turn_on_unit_fraction`` : ``1 - turn_on_unit_fraction``.

Randomness comes only from the generators passed in, one per flight (DESIGN §2). Each flight
draws its own noise in fixed-size blocks of standard normals, so a flight run alone and the
same flight inside a batch see identical numbers bit for bit, and :meth:`ImuModel.measure`
called n times equals one :meth:`ImuModel.measure_sequence` of n samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import torch
from scipy.signal import lfilter
from torch import Tensor

from impc.dynamics.state import GRAVITY_M_S2
from impc.sensors.noise import ImuNoiseParams

_UNIT_SALT = 0x494D55  # 'IMU': separates the unit stream from flight streams
_N_CHANNELS = 12  # gyro white (3), accel white (3), gyro GM drive (3), accel GM drive (3)


def specific_force(R_wb: Tensor, accel_w: Tensor, gravity_m_s2: float = GRAVITY_M_S2) -> Tensor:
    """Specific force in body axes, ``f_B = Rᵀ (a_W − g_W)`` with ``g_W = (0, 0, −g0)``.

    Args:
        R_wb: Attitude, body->world, (..., 3, 3).
        accel_w: Acceleration of the IMU in W, (..., 3), m/s².
        gravity_m_s2: Magnitude of gravity g0, m/s².

    Returns:
        f_B (..., 3), m/s²; (0, 0, +g0) when level and at rest.
    """
    # R_wb: (..., 3, 3); accel_w: (..., 3)
    up = torch.zeros_like(accel_w)
    up[..., 2] = gravity_m_s2
    return ((accel_w + up).unsqueeze(-2) @ R_wb).squeeze(-2)  # row vector times R = Rᵀ a


class ImuModel:
    """A batch of B flights of one IMU unit, each flight with its own ``numpy.random.Generator``.

    Args:
        params: Noise parameters.
        generators: One generator per flight (B of them), seeded from (stage seed, flight).
        unit_seed: Seed of the IMU unit; fixes the per-unit turn-on bias.
        rate_hz: Sample rate, Hz.
        dtype: Floating dtype of outputs; noise is drawn in float64 and then cast, so a
            float32 model sees the same random numbers as a float64 one.
        noise_free: Return the inputs unchanged (no bias, no noise, no random draws).

    The model consumes its generators lazily, in blocks of samples: give it generators of its
    own (derived from the flight seed), not ones shared with wind or actuator noise.
    """

    def __init__(
        self,
        params: ImuNoiseParams,
        generators: Sequence[np.random.Generator],
        unit_seed: int,
        *,
        rate_hz: float = 200.0,
        dtype: torch.dtype = torch.float64,
        noise_free: bool = False,
    ) -> None:
        if len(generators) == 0:
            raise ValueError("generators: need one generator per flight, got none")
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz: must be positive and finite, got {rate_hz}")
        if isinstance(unit_seed, bool) or not isinstance(unit_seed, int) or unit_seed < 0:
            raise ValueError(f"unit_seed: must be a non-negative integer, got {unit_seed!r}")
        if not dtype.is_floating_point:
            raise ValueError(f"dtype: must be a floating dtype, got {dtype}")
        self.params = params
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.dtype = dtype
        self.noise_free = noise_free
        self._gens = list(generators)
        p = params
        f64 = torch.float64
        self._sig_wg = p.gyro_white_rad_sqrt_s * math.sqrt(self.rate_hz)
        self._sig_wa = p.accel_white_m_s_sqrt_s * math.sqrt(self.rate_hz)
        sig_g, sig_a = p.gyro_bias_gm_sigma_rad_s, p.accel_bias_gm_sigma_m_s2
        self._gm: list[tuple[float, float]] = []  # (φ, drive σ) for gyro then accel
        for sigma, tc in ((sig_g, p.gyro_bias_corr_time_s), (sig_a, p.accel_bias_corr_time_s)):
            self._gm.append(
                (math.exp(-self.dt_s / tc), sigma * math.sqrt(-math.expm1(-2 * self.dt_s / tc)))
            )
        # Salted so that a unit seed equal to some flight's seed does not correlate the two.
        salted = int(
            np.random.SeedSequence([_UNIT_SALT, unit_seed]).generate_state(1, np.uint64)[0]
        )
        unit = torch.from_numpy(np.random.default_rng(salted).standard_normal(6))
        scale = torch.tensor(
            [p.gyro_turn_on_bias_rad_s] * 3 + [p.accel_turn_on_bias_m_s2] * 3, dtype=f64
        )
        self._unit_bias = math.sqrt(p.turn_on_unit_fraction) * scale * unit  # (6,)
        # Per flight: turn-on part (6) and the GM state drawn from its stationary law (6).
        if noise_free:
            start = torch.zeros(len(self._gens), 12, dtype=f64)
        else:
            start = torch.from_numpy(np.stack([g.standard_normal(12) for g in self._gens]))
        self._turn_on = (
            self._unit_bias + math.sqrt(1.0 - p.turn_on_unit_fraction) * scale * (start[:, :6])
        )  # (B, 6)
        gm_sigma = torch.tensor([sig_g] * 3 + [sig_a] * 3, dtype=f64)
        self._b_gm = gm_sigma * start[:, 6:]  # (B, 6)

    @property
    def batch_size(self) -> int:
        """Number of flights B."""
        return len(self._gens)

    @property
    def gyro_cov(self) -> Tensor:
        """Per-sample gyro white-noise covariance (3, 3), (rad/s)²: diag(ARW²·rate)."""
        return torch.eye(3, dtype=self.dtype) * self._sig_wg**2

    @property
    def accel_cov(self) -> Tensor:
        """Per-sample accelerometer white-noise covariance (3, 3), (m/s²)²: diag(VRW²·rate)."""
        return torch.eye(3, dtype=self.dtype) * self._sig_wa**2

    @property
    def unit_bias(self) -> tuple[Tensor, Tensor]:
        """Per-unit turn-on bias: gyro (3,) rad/s and accel (3,) m/s², float64."""
        return self._unit_bias[:3].clone(), self._unit_bias[3:].clone()

    @property
    def bias(self) -> tuple[Tensor, Tensor]:
        """Total bias the next sample carries: gyro (B, 3) rad/s, accel (B, 3) m/s², float64.

        Zero when ``noise_free``.
        """
        total = self._turn_on + self._b_gm
        if self.noise_free:
            total = torch.zeros_like(total)
        return total[:, :3].clone(), total[:, 3:].clone()

    def _take(self, n: int) -> Tensor:
        """Next ``n`` rows of standard normals per flight, (B, n, 12), float64.

        Each flight's generator is consumed sequentially (numpy's ziggurat draws do not
        depend on how a stream is split into calls), so the samples do not depend on how
        many are taken at once nor on the batch.
        """
        out = np.empty((len(self._gens), n, _N_CHANNELS))
        for b, g in enumerate(self._gens):
            out[b] = g.standard_normal((n, _N_CHANNELS))
        return torch.from_numpy(out)

    def _check(self, omega_b: Tensor, specific_force_b: Tensor, ndim: int) -> None:
        """Raise unless both inputs are (B, 3) (ndim 2) or (B, n, 3) (ndim 3) and alike."""
        for name, t in (("omega_b", omega_b), ("specific_force_b", specific_force_b)):
            if t.ndim != ndim or t.shape[0] != self.batch_size or t.shape[-1] != 3:
                want = "(B, 3)" if ndim == 2 else "(B, n, 3)"
                raise ValueError(f"{name}: expected {want} with B={self.batch_size}, got {t.shape}")
        if omega_b.shape != specific_force_b.shape:
            raise ValueError(f"specific_force_b: shape {specific_force_b.shape} != omega_b")

    def measure(self, omega_b: Tensor, specific_force_b: Tensor) -> tuple[Tensor, Tensor]:
        """One sample: true inputs plus bias and noise; advances the bias by one period.

        Args:
            omega_b: True body rate, (B, 3), rad/s.
            specific_force_b: True specific force in body axes, (B, 3), m/s².

        Returns:
            ``(gyro, accel)``, each (B, 3) in the model dtype, rad/s and m/s².
        """
        # omega_b, specific_force_b: (B, 3); z: (B, 12)
        self._check(omega_b, specific_force_b, 2)
        if self.noise_free:
            return omega_b.to(self.dtype), specific_force_b.to(self.dtype)
        z = self._take(1)[:, 0]
        white = torch.cat((self._sig_wg * z[:, 0:3], self._sig_wa * z[:, 3:6]), -1)
        noise = self._turn_on + self._b_gm + white  # (B, 6)
        (phi_g, q_g), (phi_a, q_a) = self._gm
        self._b_gm = torch.cat(
            (
                phi_g * self._b_gm[:, :3] + q_g * z[:, 6:9],
                phi_a * self._b_gm[:, 3:] + q_a * z[:, 9:12],
            ),
            -1,
        )
        noise = noise.to(device=omega_b.device, dtype=self.dtype)
        return omega_b.to(self.dtype) + noise[:, :3], specific_force_b.to(self.dtype) + noise[:, 3:]

    def measure_sequence(self, omega_b: Tensor, specific_force_b: Tensor) -> tuple[Tensor, Tensor]:
        """``n`` consecutive samples at once; equal to ``n`` calls of :meth:`measure`.

        The Gauss–Markov recursion runs in :func:`scipy.signal.lfilter` (same arithmetic as
        the step form), so an hour at 200 Hz takes well under a second.

        Args:
            omega_b: True body rates, (B, n, 3), rad/s.
            specific_force_b: True specific forces in body axes, (B, n, 3), m/s².

        Returns:
            ``(gyro, accel)``, each (B, n, 3) in the model dtype.
        """
        # omega_b, specific_force_b: (B, n, 3); z: (B, n, 12); b: (B, n, 6)
        self._check(omega_b, specific_force_b, 3)
        if self.noise_free or omega_b.shape[1] == 0:
            return omega_b.to(self.dtype), specific_force_b.to(self.dtype)
        z = self._take(omega_b.shape[1]).numpy()  # numpy: ~5x faster than torch here
        sig = np.array([self._sig_wg] * 3 + [self._sig_wa] * 3)
        noise_np = self._turn_on.numpy()[:, None, :] + sig * z[..., 0:6]
        b_gm = self._b_gm.numpy()
        last: list[npt.NDArray[np.float64]] = []
        for (phi, q), sl in zip(self._gm, (slice(0, 3), slice(3, 6)), strict=True):
            b0 = b_gm[:, sl]  # (B, 3)
            drive = q * z[..., 6 + sl.start : 6 + sl.stop]
            y = lfilter([1.0], [1.0, -phi], drive, axis=1, zi=(phi * b0)[:, None, :])[0]
            # y[:, j] = bias after sample j; sample j carries the bias before it.
            noise_np[:, 0, sl] += b0
            noise_np[:, 1:, sl] += y[:, :-1]
            last.append(y[:, -1])
        self._b_gm = torch.from_numpy(np.concatenate(last, -1))
        noise = torch.from_numpy(noise_np).to(device=omega_b.device, dtype=self.dtype)
        return (
            omega_b.to(self.dtype) + noise[..., :3],
            specific_force_b.to(self.dtype) + noise[..., 3:],
        )


__all__ = ["ImuModel", "ImuNoiseParams", "specific_force"]
