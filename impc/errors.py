"""The project's error type: one line that names the file (or parameter) and the problem.

The CLI turns an :class:`ImpcError` into ``error: <message>`` on stderr and exit code 1,
never a traceback.
"""

from __future__ import annotations

from pathlib import Path


class ImpcError(Exception):
    """A user-facing failure with a one-line message."""

    def __init__(self, message: str, path: Path | str | None = None) -> None:
        self.path = None if path is None else Path(path)
        text = " ".join(message.split())  # always one line
        super().__init__(f"{self.path}: {text}" if self.path is not None else text)


class ConfigError(ImpcError):
    """Bad configuration: unknown key, wrong type, missing file, invalid value."""


class LogError(ImpcError):
    """A flight log that cannot be read or is not valid (truncated, missing topic, ...)."""


__all__ = ["ConfigError", "ImpcError", "LogError"]
