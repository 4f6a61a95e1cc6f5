"""Scenario files and wind profiles."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from impc.errors import ConfigError
from impc.sim.scenario import load_scenario, load_scenarios
from impc.sim.wind import AeroParams, WindDirection, WindKind, WindProfile, drag_wrench


def test_scenario_file_round_trip(tmp_path: Path) -> None:
    (tmp_path / "gust.yaml").write_text(
        "duration_s: 2.5\ninitial_euler_deg: [10, 15, 20]\n"
        "wind: {kind: step, speed_m_s: 20, start_s: 0.2, duration_s: 0.3,"
        " direction: along_heading}\n"
    )
    sc = load_scenario(tmp_path / "gust.yaml")
    assert sc.name == "gust"
    assert sc.initial_euler_rad[2] == pytest.approx(math.radians(20.0))
    prof = sc.wind.profile()
    assert prof.window_s(2.5) == pytest.approx((0.2, 0.5))
    assert np.allclose(prof.velocity_w(math.pi / 2), [0.0, 20.0, 0.0], atol=1e-12)
    assert [s.name for s in load_scenarios(tmp_path)] == ["gust"]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("duration_s: 2\nwnd: {}\n", "unknown scenario key 'wnd'"),
        ("duration_s: -1\n", "duration_s"),
        ("wind: {kind: tornado}\n", "wind.kind"),
        ("initial_euler_deg: [0, 95, 0]\n", "pitch"),
        ("- 1\n- 2\n", "mapping"),
    ],
)
def test_bad_scenarios_are_one_line_errors(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load_scenario(path)
    assert "bad.yaml" in str(err.value)
    assert "\n" not in str(err.value)


def test_impulse_blows_against_heading_and_drag_formula() -> None:
    prof = WindProfile(WindKind.IMPULSE, 10.0, 0.2, 0.1, WindDirection.AGAINST_HEADING)
    assert np.allclose(prof.velocity_w(0.0), [-10.0, 0.0, 0.0])
    aero = AeroParams()
    f, tau = drag_wrench(aero, prof.velocity_w(0.0), np.zeros(3), np.eye(3))
    assert f[0] == pytest.approx(-0.5 * aero.drag_coeff * aero.air_density_kg_m3
                                 * aero.frontal_area_m2 * 100.0)  # fmt: skip
    assert np.allclose(tau, np.cross(aero.cop_offset_m, f))
    assert WindProfile().window_s(3.0) == (0.0, 0.0)
    with pytest.raises(ValueError, match="speed_m_s"):
        WindProfile(WindKind.STEP, -1.0)
