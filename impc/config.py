"""The config layer at the bottom of the library: strict typed models read from YAML.

The library (ingest sources, scenarios) and the stages (one section of
``pipeline/params.yaml`` each) share it. Every config is a pydantic model with
``extra="forbid"``; its field descriptions are the documentation that ``--help`` prints.
Unknown keys, wrong types and missing files are :class:`~impc.errors.ConfigError` with a
one-line message naming the file and the key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from impc.errors import ConfigError


class StrictConfig(BaseModel):
    """Base for every config: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


C = TypeVar("C", bound=BaseModel)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, with one-line errors for a missing, unreadable or non-mapping file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"invalid YAML{where}", path) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping at top level, got {type(data).__name__}", path)
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str], source: Path) -> dict[str, Any]:
    """Apply ``key.sub=value`` overrides (values parsed as YAML) to a nested mapping copy."""
    out: dict[str, Any] = _deep_copy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} is not of the form key=value", source)
        key, raw = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(f"override {item!r} has an empty key", source)
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            value = raw
        node = out
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"override {item!r}: {p!r} is not a section", source)
            node = nxt
        node[parts[-1]] = value
    return out


def _deep_copy(data: dict[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy(v) if isinstance(v, dict) else v for k, v in data.items()}


def validate(model: type[C], data: dict[str, Any], source: Path, section: str = "") -> C:
    """Build ``model`` from ``data``; the first validation problem becomes a one-line error."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in ((section,) if section else ()) + tuple(err["loc"]))
        kind = err["type"]
        if kind == "extra_forbidden":
            msg = f"unknown config key {loc!r}"
        elif kind == "missing":
            msg = f"missing config key {loc!r}"
        else:
            msg = f"config key {loc!r}: {err['msg']} (got {err.get('input')!r})"
        raise ConfigError(msg, source) from None


def load_section(
    model: type[C], params_path: Path, section: str, overrides: list[str] | None = None
) -> C:
    """Load ``section`` of ``params_path`` into ``model``, after ``--set`` style overrides.

    Overrides are relative to the section (``duration_s=3``) or absolute with the section
    name first (``generate.duration_s=3``).
    """
    params_path = Path(params_path)
    data = read_yaml(params_path)
    if section not in data:
        raise ConfigError(f"missing section {section!r}", params_path)
    sec = data[section]
    if not isinstance(sec, dict):
        raise ConfigError(f"section {section!r} is not a mapping", params_path)
    rel = [o.removeprefix(f"{section}.") for o in overrides or []]
    merged = apply_overrides(sec, rel, params_path)
    return validate(model, merged, params_path, section)


def describe_fields(model: type[BaseModel], prefix: str = "") -> str:
    """Every key of ``model`` (nested sections as dotted keys) with its default and docs.

    This is what ``--help`` prints under "Config keys", so the config's field descriptions
    are the single source of the CLI's documentation.
    """
    lines = []
    for name, info in model.model_fields.items():
        key = f"{prefix}{name}"
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            lines.append(describe_fields(ann, f"{key}."))
            continue
        default = (
            "required"
            if info.is_required()
            else f"default {info.get_default(call_default_factory=True)!r}"
        )
        lines.append(f"{key} ({default}): {info.description or ''}".rstrip(": "))
    return "\n".join(lines)


__all__ = [
    "StrictConfig",
    "apply_overrides",
    "describe_fields",
    "load_section",
    "read_yaml",
    "validate",
]
