"""State estimation from IMU samples: the classic strapdown integrator.

The package's names load on first use (PEP 562), so a config module can import
``impc.estimation.ahrs.config`` without torch (the command line's ``--help`` stays light).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from impc.estimation.strapdown import StrapdownIntegrator, integrate

__all__ = ["StrapdownIntegrator", "integrate"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from impc.estimation import strapdown

        return getattr(strapdown, name)
    raise AttributeError(f"module 'impc.estimation' has no attribute {name!r}")
