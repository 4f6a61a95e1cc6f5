"""Vehicle files: the vehicle a stage flies, as data (``pipeline/vehicles/*.yaml``).

A vehicle file names the vehicle and gives its airframe and its IMU grade::

    name: iris
    airframe:                 # VehicleParams: every key but the last three is required
      mass_kg: 1.5
      inertia_kgm2: [[0.029125, 0.0, 0.0], [0.0, 0.029125, 0.0], [0.0, 0.0, 0.055225]]
      arm_length_m: 0.25553864678361277
      arm_angle_rad: 1.0370881351556351
      rotor_thrust_min_n: 0.0
      rotor_thrust_max_n: 7.0664
      yaw_moment_coeff_m: 0.06
      motor_time_constant_s: 0.0   # optional, 0: no motor lag
      control_delay_s: 0.0         # optional, 0: no control delay
      # gravity_m_s2: 9.80665      # optional (the environment's, not the vehicle's)
    imu:                      # ImuNoiseParams: a preset, and any of its keys to override
      preset: epson_g365

The IMU grade is either a preset of :data:`IMU_PRESETS` plus overrides of single keys of
:class:`~impc.sensors.noise.ImuNoiseParams`, or (no ``preset``) every key of it written out, which
is what an identification writes. Unknown keys, missing keys and unphysical values
(non-positive-definite inertia, a negative mass, rotors that cannot lift the vehicle) are
one-line :class:`~impc.errors.ConfigError`\\ s naming the file and the key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field, ValidationError, field_validator

from impc.config import StrictConfig, read_yaml, validate
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ConfigError
from impc.sensors.noise import ImuNoiseParams

IMU_PRESETS: dict[str, ImuNoiseParams] = {"epson_g365": ImuNoiseParams()}
"""IMU grades by name: ``epson_g365`` is the Epson M-G365PDC1 the paper cites (the default)."""

REQUIRED_AIRFRAME_KEYS = (
    "mass_kg",
    "inertia_kgm2",
    "arm_length_m",
    "arm_angle_rad",
    "rotor_thrust_min_n",
    "rotor_thrust_max_n",
    "yaw_moment_coeff_m",
)
"""Keys of ``airframe`` a vehicle file must state (a file never inherits the Iris's values)."""

_MISSING = "missing"


class VehicleFile(StrictConfig):
    """One vehicle file: the name, the airframe and the IMU grade (module docstring)."""

    name: str = Field(min_length=1, description="vehicle name (eval_rotorpy's airframe name)")
    description: str = Field("", description="free text: where the numbers come from")
    airframe: VehicleParams = Field(description="rigid body, rotors, motor lag, control delay")
    imu: ImuNoiseParams = Field(description="IMU grade: {preset: <name>, <key>: <override>}")

    @field_validator("airframe", mode="before")
    @classmethod
    def _stated(cls, v: Any) -> Any:
        if isinstance(v, dict):
            for key in REQUIRED_AIRFRAME_KEYS:
                if key not in v:
                    raise ValueError(f"{key}: {_MISSING}")
        return v

    @field_validator("imu", mode="before")
    @classmethod
    def _preset(cls, v: Any) -> Any:
        if isinstance(v, dict) and "preset" in v:
            rest = {k: x for k, x in v.items() if k != "preset"}
            name = v["preset"]
            if not isinstance(name, str) or name not in IMU_PRESETS:
                raise ValueError(
                    f"preset: unknown IMU preset {name!r} (known: {', '.join(IMU_PRESETS)})"
                )
            return {**IMU_PRESETS[name].model_dump(), **rest}
        return v


IRIS = VehicleFile(
    name="iris",
    description="the Iris of impc.dynamics.vehicle (pipeline/vehicles/iris.yaml)",
    airframe=VehicleParams(),
    imu=IMU_PRESETS["epson_g365"],
)
"""The vehicle of a params file that names none: the Iris, as ``pipeline/vehicles/iris.yaml``."""


def load_vehicle(path: Path | None) -> VehicleFile:
    """Read one vehicle file (None: :data:`IRIS`); errors are one line naming the file and
    the key."""
    if path is None:
        return IRIS
    path = Path(path)
    if not path.is_file():
        raise ConfigError("vehicle file not found", path)
    data = read_yaml(path)
    try:
        return VehicleFile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        if err["type"] != "value_error":
            validate(VehicleFile, data, path, kind="vehicle")  # raises its one-line error
            raise  # pragma: no cover - validate raised above
        raise ConfigError(_value_problem(err["loc"], str(err["msg"])), path) from None


def _value_problem(loc: tuple[int | str, ...], msg: str) -> str:
    """``vehicle key 'airframe.mass_kg': must be ...`` from a model check's message, whose
    first word names the field it is about."""
    key = ".".join(str(p) for p in loc)
    msg = msg.removeprefix("Value error, ")
    field = msg.split(" ", 1)[0].rstrip(":")
    model: type[BaseModel] | None = VehicleFile
    for part in loc:
        info = model.model_fields.get(str(part)) if model is not None else None
        ann = info.annotation if info is not None else None
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    if (model is not None and field in model.model_fields) or field == "preset":
        key = f"{key}.{field}" if key else field
        msg = msg[len(field) :].lstrip(": ")
    if msg == _MISSING:
        return f"missing vehicle key {key!r}"
    return f"vehicle key {key!r}: {msg}"


__all__ = ["IMU_PRESETS", "IRIS", "REQUIRED_AIRFRAME_KEYS", "VehicleFile", "load_vehicle"]
