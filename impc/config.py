"""The config layer at the bottom of the library: strict typed models read from YAML.

The library (ingest sources, scenarios) and the stages (one section of
``pipeline/params.yaml`` each) share it. Every config model of the
project derives from :class:`StrictConfig` (the one idiom: unknown keys are errors, values are
frozen); its field descriptions are the documentation that ``--help`` prints.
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
    """Base for every config model: unknown keys are errors and a built config is frozen.

    Frozen, one choice for all: nothing assigns to a config after validation (a changed copy
    is ``model_copy(update=...)``, revalidated where it matters), and a frozen model is
    hashable, so a config can key a cache or a set like the values it replaced.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)


C = TypeVar("C", bound=BaseModel)


MAX_CONFIG_BYTES = 4 << 20
"""Largest config file read (bytes): a config is a few kB; more is not a config."""


class _NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses anchors and aliases: no config needs them, and an
    alias bomb (a few lines that expand to billions of nodes) would exhaust whoever walks
    the result (validation, ``--set`` copies, dumps)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event: Any = self.peek_event()  # type: ignore[no-untyped-call]
            raise yaml.composer.ComposerError(
                None, None, "aliases are not allowed in config files", event.start_mark
            )
        return super().compose_node(parent, index)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, with one-line errors for a missing, unreadable or non-mapping file.

    Refused as well: files over :data:`MAX_CONFIG_BYTES`, text that is not UTF-8, anchors
    and aliases, nesting deeper than the parser's recursion limit.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", path)
    if path.stat().st_size > MAX_CONFIG_BYTES:
        raise ConfigError(f"larger than {MAX_CONFIG_BYTES} bytes: not a config file", path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start})", path) from None
    try:
        data = yaml.load(text, Loader=_NoAliasLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or ""
        detail = f": {problem}" if "alias" in problem else ""
        raise ConfigError(f"invalid YAML{where}{detail}", path) from None
    except RecursionError:
        raise ConfigError("invalid YAML: nested too deeply", path) from None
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


def problem(exc: ValueError) -> str:
    """One line for a rejected value: a model's first validation message, or the error's text.

    A config model's own check (``model_validator``) raises through pydantic, whose message
    spans several lines; callers that turn a built-in-code config error into a user-facing
    one-line error use this.
    """
    if isinstance(exc, ValidationError):
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        msg = str(err["msg"]).removeprefix("Value error, ")
        return f"{loc}: {msg}" if loc else msg
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def validate(
    model: type[C], data: dict[str, Any], source: Path, section: str = "", kind: str = "config"
) -> C:
    """Build ``model`` from ``data``; the first validation problem becomes a one-line error.

    ``kind`` names what the keys are in the message (``unknown scenario key 'wnd'``).
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in ((section,) if section else ()) + tuple(err["loc"]))
        err_type = err["type"]
        if err_type == "extra_forbidden":
            msg = f"unknown {kind} key {loc!r}"
        elif err_type == "missing":
            msg = f"missing {kind} key {loc!r}"
        else:
            got = repr(err.get("input"))
            got = got if len(got) <= 80 else f"{got[:77]}..."
            msg = f"{kind} key {loc!r}: {err['msg']} (got {got})"
        raise ConfigError(msg, source) from None


def load_section(
    model: type[C], params_path: Path, section: str, overrides: list[str] | None = None
) -> C:
    """Load ``section`` of ``params_path`` into ``model``, after ``--set`` style overrides.

    Overrides are relative to the section (``duration_s=3``) or absolute with the section
    name first (``generate.duration_s=3``). A dotted ``section`` (``generate.noise``) is a
    mapping inside a section.
    """
    params_path = Path(params_path)
    sec: Any = read_yaml(params_path)
    for part in section.split("."):
        if part not in sec:
            raise ConfigError(f"missing section {section!r}", params_path)
        sec = sec[part]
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
    "problem",
    "read_yaml",
    "validate",
]
