"""The ``executor`` settings: where the flights of a stage are flown.

``kind: local`` (the default when the section is absent) flies every shard in this
process, in order, without importing Ray. ``kind: processes`` flies ``workers`` shards at
once on spawned processes of this machine (:mod:`impc.scale.processes`; the pipeline's
``params.yaml`` names it). ``kind: ray`` submits each shard as a Ray task: ``address:
auto`` joins the cluster started on this machine by ``ray start``, ``host:port`` its GCS
address, ``ray://host:port`` a Ray Client server, and ``address: null`` starts an embedded
Ray on this machine for the run. The executor never changes what is flown: outputs are the
same bytes under every setting.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator

from impc.config import StrictConfig

_ADDRESS = re.compile(r"^(auto|(ray://)?[A-Za-z0-9_.\-]+:[0-9]{1,5})$")


class ExecutorConfig(StrictConfig):
    """Top-level section ``executor`` of ``params.yaml``."""

    kind: Literal["local", "processes", "ray"] = Field(
        "local", description="local (this process) | processes (workers on this machine) | ray"
    )
    workers: int = Field(2, ge=1, description="processes only: worker processes")
    address: str | None = Field(
        "auto",
        description="ray only: auto | host:port (GCS) | ray://host:port (Ray Client) | "
        "null (start an embedded Ray on this machine)",
    )
    num_cpus: float = Field(1.0, gt=0, description="ray only: CPUs reserved per shard task")
    embedded_cpus: int | None = Field(
        None, ge=1, description="ray only, address null: CPUs of the embedded Ray (null: all)"
    )
    connect_timeout_s: float = Field(
        30.0, gt=0, description="ray only: give up connecting to the head after this, s"
    )
    max_retries: int = Field(
        3, ge=0, description="ray only: reruns of a shard whose worker process died"
    )
    max_pending: int = Field(
        64, ge=1, description="ray, processes: shards submitted ahead of the results collected"
    )

    @field_validator("address")
    @classmethod
    def _address_form(cls, v: str | None) -> str | None:
        if v is not None and not _ADDRESS.match(v):
            raise ValueError("expected auto, host:port, ray://host:port or null")
        return v


__all__ = ["ExecutorConfig"]
