"""Wind for RotorPy runs: our impulse/step gusts as a RotorPy wind object, Dryden turbulence.

RotorPy's wind interface (``rotorpy/wind/wind_template.py``) is an object with
``update(t, position) -> (3,)`` wind velocity in W, m/s, called once per simulator step; the
vehicle model then sees the airspeed ``v − wind`` in its drag terms (parasitic body drag and
rotor H-force), not our drag equation. :class:`GustWind` is our
:class:`~impc.sim.wind.WindProfile` (impulse, step, constant: same onset, length, speed and
heading-relative direction as in our simulator) in that interface; :func:`dryden` is
RotorPy's own ``DrydenGust`` (Dryden turbulence: a shaped noise process, its draws from
numpy's global generator, hence the flight's :class:`~impc.rotorpy.rng.LegacyStream`).

Neither depends on the vehicle's position, so :func:`sample_wind` samples a flight's whole
wind series before it is flown (the same numbers, in the same order, as stepping it live).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from impc.arrays import F64
from impc.rotorpy.rng import LegacyStream
from impc.sim.wind import WindProfile


class RotorPyWind(Protocol):
    """RotorPy's wind interface."""

    def update(self, t: float, position: F64) -> F64:
        """Wind velocity in W (3,), m/s, at time ``t`` (s) and ``position`` (3,) m."""


class GustWind:
    """Our wind profile as a RotorPy wind object.

    Args:
        profile: the scenario's profile (kind, speed, window, direction).
        heading_rad: the vehicle's initial yaw (the direction is relative to it).
        flight_duration_s: length of the flight (a constant wind blows over all of it).
    """

    def __init__(self, profile: WindProfile, heading_rad: float, flight_duration_s: float) -> None:
        self.t_on_s, self.t_off_s = profile.window_s(flight_duration_s)
        self.velocity_w = profile.velocity_w(heading_rad)

    def update(self, t: float, position: F64) -> F64:
        """The profile's velocity while it blows, zero otherwise."""
        if self.t_on_s <= t < self.t_off_s:
            return self.velocity_w.copy()
        return np.zeros(3)


def dryden(sigma_m_s: float, mean_w_m_s: F64, altitude_m: float, dt_s: float) -> RotorPyWind:
    """RotorPy's ``DrydenGust``: mean wind (3,) in W plus turbulence of intensity σ on every
    axis, length scales of MIL-F-8785C at ``altitude_m``, stepped every ``dt_s``."""
    from rotorpy.wind.dryden_winds import DrydenGust

    wind: RotorPyWind = DrydenGust(
        dt=dt_s,
        avg_wind=np.asarray(mean_w_m_s, dtype=np.float64),
        sig_wind=np.full(3, float(sigma_m_s)),
        altitude=altitude_m,
    )
    return wind


def sample_wind(wind: RotorPyWind, stream: LegacyStream, n_steps: int, dt_s: float) -> F64:
    """Wind velocity (n_steps, 3) at ``t = k · dt_s``, drawn from the flight's own stream."""
    out = np.empty((n_steps, 3))
    origin = np.zeros(3)
    with stream.active():
        for k in range(n_steps):
            out[k] = wind.update(k * dt_s, origin)
    return out


__all__ = ["GustWind", "RotorPyWind", "dryden", "sample_wind"]
