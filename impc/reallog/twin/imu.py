"""The twin's IMU: noise terms and biases from the raw log's pre-arm stationary segment.

The ingested flight keeps only the in-air part, so the raw ULog (``metadata.source.file``)
is read again with pyulog: ``sensor_combined`` (``gyro_rad``, ``accelerometer_m_s2``) and
the arming state (``actuator_armed.armed``, else ``vehicle_status.arming_state == 2``, the
ARMED value of every PX4 generation). The *pre-arm* part runs from the first arming message
that says disarmed to the first that says armed (the IMU before the first arming message has
no known state); a log that is never armed is pre-arm throughout.

Stationary: 1 s windows whose per-axis gyro standard deviation, mean gyro norm, per-axis
accelerometer standard deviation and ``| |mean a| - g |`` are all below
:class:`ImuIdConfig`'s limits; the longest run of such windows in the pre-arm part is the
segment. It must last ``min_stationary_s`` (10 s: the Allan curve's longest τ is a tenth of
the record, so 10 s is the shortest record that reaches τ = 1 s). Else the datasheet default
(``epson_g365``) and the report says why.

On the segment, per axis (:mod:`impc.sensors.allan`, overlapping Allan deviation; the
jittered samples are taken at their mean interval): white-noise density ``N`` = the curve at
τ = 1 s; bias instability ``B`` = the curve's minimum / 0.664, an *upper bound* where the
minimum is the longest τ (the curve still falls: white noise dominates the whole record).
Intervals: χ² on the Allan variance with the equivalent degrees of freedom of Howe, Allan &
Barnes (1981), the "simple" approximation of Riley's *Handbook of Frequency Stability
Analysis* (NIST SP 1065, Table 12): white FM for ``N``, flicker FM for ``B``. Biases: the
gyro's mean over the segment (interval: ±z·√(N²/T + d²), white noise averaged over the
segment plus the drift d² = σ²(τ_max) − N²/τ_max the curve shows above white noise at its
longest τ); the accelerometer's only along gravity
(``|mean a| - g``; the horizontal components cannot be told from a tilt of the unknown
attitude).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2, norm

from impc.dynamics.state import GRAVITY_M_S2
from impc.reallog.twin.config import ImuIdConfig
from impc.sensors.allan import FLICKER_FLOOR_FACTOR, adev_at, allan_deviation
from impc.sensors.noise import ImuNoiseParams

ARMED_STATE = 2
"""``vehicle_status.arming_state`` of an armed vehicle (PX4 before and after v1.14)."""

_DEG = 180.0 / math.pi
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class RawImu:
    """The raw log's IMU and arming state.

    Attributes:
        t_s: (n,) sample times, s (log clock).
        gyro: (n, 3) rad/s.
        accel: (n, 3) m/s².
        prearm_s: (start, stop) of the known-disarmed part before arming, s, or None.
        arming: what the arming state was read from (or why there is none).
    """

    t_s: NDArray[np.float64]
    gyro: NDArray[np.float64]
    accel: NDArray[np.float64]
    prearm_s: tuple[float, float] | None
    arming: str


def read_raw_imu(path: Path) -> RawImu:
    """``sensor_combined`` and the pre-arm interval of one ULog (module docstring)."""
    from pyulog import ULog

    topics = ["sensor_combined", "actuator_armed", "vehicle_status"]
    log = ULog(str(path), message_name_filter_list=topics)
    data = {d.name: d.data for d in log.data_list if d.multi_id == 0}
    sc = data.get("sensor_combined")
    if sc is None:
        return RawImu(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), None, "no IMU")
    t = sc["timestamp"].astype(np.float64) * 1e-6
    gyro = np.stack([sc[f"gyro_rad[{i}]"] for i in range(3)], 1).astype(np.float64)
    accel = np.stack([sc[f"accelerometer_m_s2[{i}]"] for i in range(3)], 1).astype(np.float64)
    if "actuator_armed" in data:
        src, d = "actuator_armed.armed", data["actuator_armed"]
        armed = d["armed"].astype(bool)
    elif "vehicle_status" in data:
        src, d = "vehicle_status.arming_state", data["vehicle_status"]
        armed = d["arming_state"] == ARMED_STATE
    else:
        return RawImu(t, gyro, accel, None, "the log has no actuator_armed or vehicle_status")
    ts = d["timestamp"].astype(np.float64) * 1e-6
    if armed[0]:
        return RawImu(t, gyro, accel, None, f"{src}: armed at its first message")
    stop = float(ts[np.argmax(armed)]) if armed.any() else float(t[-1]) + 1e-9
    return RawImu(t, gyro, accel, (float(ts[0]), stop), src)


def stationary_segment(raw: RawImu, cfg: ImuIdConfig) -> tuple[int, int]:
    """Sample range [i0, i1) of the longest run of stationary windows in the pre-arm part
    ((0, 0) where there is none)."""
    if raw.prearm_s is None:
        return 0, 0
    lo, hi = np.searchsorted(raw.t_s, raw.prearm_s, side="left")
    if hi - lo < 3:
        return 0, 0
    edges = np.append(np.arange(raw.t_s[lo], raw.prearm_s[1], cfg.window_s), raw.prearm_s[1])
    idx = np.searchsorted(raw.t_s, edges, side="left")
    ok = []
    for a, b in itertools.pairwise(idx):
        g, f = raw.gyro[a:b], raw.accel[a:b]
        ok.append(
            b - a >= 3
            and float(g.std(0).max()) < cfg.gyro_std_max_rad_s
            and float(np.linalg.norm(g, axis=1).mean()) < cfg.gyro_norm_max_rad_s
            and float(f.std(0).max()) < cfg.accel_std_max_m_s2
            and abs(float(np.linalg.norm(f.mean(0))) - GRAVITY_M_S2) < cfg.accel_norm_tol_m_s2
        )
    best, run_start, out = 0, 0, (0, 0)
    for k, good in enumerate([*ok, False]):
        if not good:
            if k - run_start > best:
                best, out = k - run_start, (int(idx[run_start]), int(idx[k]))
            run_start = k + 1
    return out


def edf_white_fm(n_phase: int, m: int) -> float:
    """Equivalent degrees of freedom of the overlapping Allan variance, white FM noise
    (white rate noise), ``n_phase`` integrated points, cluster size ``m`` (Howe et al.)."""
    n = n_phase
    return (3.0 * (n - 1) / (2.0 * m) - 2.0 * (n - 2) / n) * (4.0 * m * m) / (4.0 * m * m + 5)


def edf_flicker_fm(n_phase: int, m: int) -> float:
    """Equivalent degrees of freedom, flicker FM (flicker rate noise, the bias floor)."""
    n = n_phase
    if m == 1:
        return 2.0 * (n - 2) ** 2 / (2.3 * n - 4.9)
    return 5.0 * n * n / (4.0 * m * (n + 3.0 * m))


def chi2_interval(adev: float, edf: float, level: float) -> list[float]:
    """Confidence interval of an Allan deviation with ``edf`` degrees of freedom."""
    hi_q, lo_q = chi2.ppf([(1 + level) / 2, (1 - level) / 2], edf)
    return [adev * math.sqrt(edf / float(hi_q)), adev * math.sqrt(edf / float(lo_q))]


def _terms(y: NDArray[np.float64], dt_s: float, level: float) -> dict[str, Any]:
    """Per axis of ``y`` (n, 3): N and B with intervals, and the mean with its interval."""
    taus, adev = allan_deviation(y, dt_s)
    n_phase, z = y.shape[0] + 1, float(norm.ppf((1 + level) / 2))
    m1 = int(np.argmin(np.abs(taus - 1.0)))
    out: dict[str, Any] = {"white": [], "bias_instability": [], "mean": [], "floor_bound": []}
    n_at_1 = adev_at(taus, adev, 1.0)
    for a in range(3):
        n_a = float(n_at_1[a])
        out["white"].append(
            (n_a, chi2_interval(n_a, edf_white_fm(n_phase, round(taus[m1] / dt_s)), level))
        )
        j = int(np.argmin(adev[:, a]))
        b = float(adev[j, a]) / FLICKER_FLOOR_FACTOR
        m = round(taus[j] / dt_s)
        out["bias_instability"].append((b, chi2_interval(b, edf_flicker_fm(n_phase, m), level)))
        out["floor_bound"].append(j == taus.size - 1)
        mean = float(y[:, a].mean())
        drift2 = max(0.0, float(adev[-1, a]) ** 2 - n_a**2 / float(taus[-1]))
        se = math.sqrt(n_a**2 / (y.shape[0] * dt_s) + drift2)
        out["mean"].append((mean, [mean - z * se, mean + z * se]))
    return out


def _q(value: float, ci: list[float], unit: str, **more: Any) -> dict[str, Any]:
    return {"value": value, "ci": ci, "unit": unit, **more}


def identify_imu(raw: RawImu | None, cfg: ImuIdConfig, why_none: str) -> tuple[
    ImuNoiseParams, dict[str, Any]
]:  # fmt: skip
    """The twin's IMU grade and its report (module docstring); ``raw`` None: no raw log
    (``why_none`` says why)."""
    default = ImuNoiseParams()
    i0, i1 = stationary_segment(raw, cfg) if raw is not None else (0, 0)
    span = float(raw.t_s[i1 - 1] - raw.t_s[i0]) if raw is not None and i1 > i0 else 0.0
    if raw is None or span < cfg.min_stationary_s:
        why = why_none if raw is None else (
            f"no pre-arm stationary segment of >= {cfg.min_stationary_s:g} s in this log "
            f"(arming from {raw.arming}; longest stationary pre-arm run {span:.2f} s)"
        )  # fmt: skip
        return default, {"source": "datasheet default (epson_g365)", "why": why,
                         "gyro_bias": {"identified": False, "why": "no stationary segment"},
                         "accel_bias": {"identified": False,
                                        "why": "no stationary segment"}}  # fmt: skip
    dt_s = span / (i1 - i0 - 1)
    gyro = _terms(raw.gyro[i0:i1], dt_s, cfg.level)
    accel = _terms(raw.accel[i0:i1], dt_s, cfg.level)
    k_gw, k_gb = _DEG * 60.0, _DEG * 3600.0  # rad/√s -> deg/√h; rad/s -> deg/h
    k_aw, k_ab = 60.0, 1e6 / GRAVITY_M_S2  # m/s/√s -> (m/s)/√h; m/s² -> µG
    quantities: dict[str, Any] = {}
    for a, ax in enumerate(AXES):
        (gn, gci), (gb, gbci) = gyro["white"][a], gyro["bias_instability"][a]
        (an, aci), (ab, abci) = accel["white"][a], accel["bias_instability"][a]
        quantities[f"gyro_arw_{ax}"] = _q(gn * k_gw, [c * k_gw for c in gci], "deg/√h")
        quantities[f"gyro_bias_instability_{ax}"] = _q(
            gb * k_gb, [c * k_gb for c in gbci], "deg/h", upper_bound=gyro["floor_bound"][a]
        )
        quantities[f"accel_vrw_{ax}"] = _q(an * k_aw, [c * k_aw for c in aci], "(m/s)/√h")
        quantities[f"accel_bias_instability_{ax}"] = _q(
            ab * k_ab, [c * k_ab for c in abci], "µG", upper_bound=accel["floor_bound"][a]
        )
        mean, mean_ci = gyro["mean"][a]
        quantities[f"gyro_bias_{ax}"] = _q(mean, mean_ci, "rad/s")
    f_mean = raw.accel[i0:i1].mean(0)
    along = float(np.linalg.norm(f_mean)) - GRAVITY_M_S2
    se_along = math.sqrt(sum(float(s[1][1] - s[0]) ** 2 for s in accel["mean"]) / 3.0)
    quantities["accel_bias_along_gravity"] = _q(along, [along - se_along, along + se_along], "m/s²")

    def worst(key: str) -> float:
        return max(float(quantities[f"{key}_{ax}"]["value"]) for ax in AXES)

    B_g, B_a = worst("gyro_bias_instability"), worst("accel_bias_instability")
    N_g, N_a = worst("gyro_arw") / k_gw, worst("accel_vrw") / k_aw
    # The bias model's correlation time must let the Allan curve reach its floor
    # (ImuNoiseParams checks it): the datasheet's 300 s, or 4x the time white noise needs.
    corr = [max(t0, 4.0 * (n / (FLICKER_FLOOR_FACTOR * b)) ** 2) for t0, n, b in (
        (default.gyro_bias_corr_time_s, N_g, B_g / k_gb),
        (default.accel_bias_corr_time_s, N_a, B_a / k_ab))]  # fmt: skip
    params = default.model_copy(update={
        "gyro_arw_deg_sqrt_h": worst("gyro_arw"), "gyro_bias_instability_deg_h": B_g,
        "accel_vrw_m_s_sqrt_h": worst("accel_vrw"), "accel_bias_instability_ug": B_a,
        "gyro_bias_corr_time_s": corr[0], "accel_bias_corr_time_s": corr[1],
    })  # fmt: skip
    report: dict[str, Any] = {
        "source": "Allan deviation of the pre-arm stationary segment",
        "segment_s": [float(raw.t_s[i0]), float(raw.t_s[i1 - 1])],
        "segment_clock": "the log's timestamps (PX4: since boot), s; the ingested flight "
        "keeps only the in-air part, this segment lies before it",
        "segment_samples": i1 - i0,
        "sample_interval_s": dt_s,
        "arming": raw.arming,
        "method": "overlapping Allan deviation (impc.sensors.allan): N at tau = 1 s, B = "
        "minimum / 0.664 (an upper bound where the minimum is at the longest tau); "
        f"{cfg.level:.0%} chi-squared intervals with Howe's equivalent degrees of freedom "
        "(white FM for N, flicker FM for B); the vehicle file takes the largest axis",
        "quantities": quantities,
        "gyro_bias": {"identified": True, "how": "mean of the segment (at rest), per axis"},
        "accel_bias": {"identified": "along gravity only",
                       "why": "at rest only |mean a| - g is observable; the horizontal "
                              "components cannot be told from a tilt of the unknown attitude; "
                              "g is standard gravity 9.80665 m/s², local gravity differs by up "
                              "to about 0.03 m/s², which the interval does not include"},
        "not_from_log": "turn-on bias spread and the bias correlation times keep the "
        "datasheet's (one flight cannot show them); a correlation time is lengthened where "
        "the identified N and B need it",
    }  # fmt: skip
    # validated: a bias model whose Allan curve reaches the identified floor
    return ImuNoiseParams.model_validate(params.model_dump()), report


__all__ = [
    "ARMED_STATE",
    "RawImu",
    "chi2_interval",
    "edf_flicker_fm",
    "edf_white_fm",
    "identify_imu",
    "read_raw_imu",
    "stationary_segment",
]
