"""The top-level ``executor`` section of ``params.yaml``, shared by every stage that flies."""

from __future__ import annotations

from pathlib import Path

from impc.config import load_section, read_yaml
from impc.scale.config import ExecutorConfig

SECTION = "executor"


def load_executor(params: Path) -> ExecutorConfig:
    """Section ``executor`` of ``params`` (absent: local, today's single-process path)."""
    if SECTION not in read_yaml(params):
        return ExecutorConfig()
    return load_section(ExecutorConfig, params, SECTION)


__all__ = ["SECTION", "load_executor"]
