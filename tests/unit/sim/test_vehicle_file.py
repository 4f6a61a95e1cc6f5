"""Vehicle files (issue 15): the Iris as data, what params.yaml names, one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from impc.dynamics.vehicle import VehicleParams
from impc.errors import ConfigError
from impc.rotorpy.vehicle import airframe
from impc.sensors.noise import ImuNoiseParams
from impc.sim.vehicle_file import IRIS, VehicleFile, load_vehicle
from impc.stages.sections import load_paths

ROOT = Path(__file__).resolve().parents[3]
IRIS_FILE = ROOT / "pipeline" / "vehicles" / "iris.yaml"


def _iris() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load(IRIS_FILE.read_text(encoding="utf-8"))
    return data


def _write(tmp_path: Path, data: dict[str, Any]) -> Path:
    path = tmp_path / "quad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def test_the_iris_file_is_the_iris_of_the_code() -> None:
    vf = load_vehicle(IRIS_FILE)
    assert vf.name == IRIS.name == "iris"
    assert vf.airframe == IRIS.airframe == VehicleParams()
    assert vf.imu == IRIS.imu == ImuNoiseParams()
    # the metadata bytes: no motor-lag or delay keys for a vehicle without them
    assert vf.airframe.model_dump(mode="json") == VehicleParams().model_dump(mode="json")
    assert "motor_time_constant_s" not in vf.airframe.model_dump()
    assert load_vehicle(None) is IRIS


@pytest.mark.parametrize("params", ["params.yaml", "params-smoke.yaml"])
def test_the_params_files_name_the_iris_file(params: str) -> None:
    assert load_paths(ROOT / "pipeline" / params).vehicle_file == Path(
        "pipeline/vehicles/iris.yaml"
    )


def test_a_written_vehicle_reads_back_equal_and_records_its_lag() -> None:
    twin = VehicleFile(
        name="twin",
        airframe=VehicleParams(motor_time_constant_s=0.015, control_delay_s=0.008).scaled(0.4, 0.3),
        imu=ImuNoiseParams(gyro_turn_on_bias_deg_s=0.2),
    )
    dumped = twin.model_dump(mode="json")
    assert dumped["airframe"]["motor_time_constant_s"] == 0.015
    assert dumped["airframe"]["control_delay_s"] == 0.008
    assert VehicleFile.model_validate(dumped) == twin


def test_an_imu_preset_with_overrides(tmp_path: Path) -> None:
    data = _iris()
    data["imu"] = {"preset": "epson_g365", "gyro_turn_on_bias_deg_s": 0.2}
    imu = load_vehicle(_write(tmp_path, data)).imu
    assert imu == ImuNoiseParams(gyro_turn_on_bias_deg_s=0.2)


def _set(data: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    *parents, last = key.split(".")
    node = data
    for p in parents:
        node = node[p]
    if value is _DROP:
        del node[last]
    else:
        node[last] = value
    return data


_DROP = object()


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("airframe.mass_kg", -1.0, "vehicle key 'airframe.mass_kg': must be positive"),
        (
            "airframe.inertia_kgm2",
            [[0.03, 0.0, 0.0], [0.0, -0.03, 0.0], [0.0, 0.0, 0.05]],
            "vehicle key 'airframe.inertia_kgm2': inertia is not positive definite",
        ),
        ("airframe.rotor_thrust_max_n", 3.0, "'airframe.rotor_thrust_max_n': four rotors cannot"),
        ("airframe.rotor_thrust_min_n", 8.0, "'airframe.rotor_thrust_max_n': rotor thrust limits"),
        ("airframe.motor_time_constant_s", -0.01, "'airframe.motor_time_constant_s': must be"),
        ("airframe.mas_kg", 1.0, "unknown vehicle key 'airframe.mas_kg'"),
        ("colour", "red", "unknown vehicle key 'colour'"),
        ("airframe.mass_kg", _DROP, "missing vehicle key 'airframe.mass_kg'"),
        ("name", _DROP, "missing vehicle key 'name'"),
        ("airframe.mass_kg", "heavy", "vehicle key 'airframe.mass_kg': Input should be a valid"),
        ("imu.preset", "mems_cheap", "vehicle key 'imu.preset': unknown IMU preset 'mems_cheap'"),
        ("imu.gyro_arw_deg_sqrt_h", -0.1, "vehicle key 'imu.gyro_arw_deg_sqrt_h': must be >= 0"),
        ("imu.gyro_arw_deg_sqr_h", 0.1, "unknown vehicle key 'imu.gyro_arw_deg_sqr_h'"),
    ],
)
def test_bad_vehicles_are_one_line_errors_naming_the_file_and_key(
    tmp_path: Path, key: str, value: Any, message: str
) -> None:
    path = _write(tmp_path, _set(_iris(), key, value))
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"{path}: ")
    assert message in text


def test_a_missing_vehicle_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="vehicle file not found"):
        load_vehicle(tmp_path / "none.yaml")


def test_rotorpy_flies_our_vehicle_under_its_name_with_its_lag() -> None:
    iris = airframe("iris")
    ours = airframe("iris", "iris", VehicleParams())
    assert ours.vehicle == iris.vehicle
    assert repr(ours.quad_params) == repr(iris.quad_params)
    assert iris.quad_params["tau_m"] == 0.0125  # RotorPy always lags: the sdf's constant
    quad = VehicleParams(motor_time_constant_s=0.02).scaled(0.5, 0.5)
    assert airframe("quad", "quad", quad).quad_params["tau_m"] == 0.02
    with pytest.raises(ValueError, match="no control delay"):
        airframe("quad", "quad", VehicleParams(control_delay_s=0.004))
