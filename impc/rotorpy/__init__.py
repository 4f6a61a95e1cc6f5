"""The cross-simulator: our controllers flown in RotorPy (rotorpy is imported only here)."""

from __future__ import annotations


def available() -> bool:
    """Whether RotorPy can be imported (the optional ``rotorpy`` dependency)."""
    try:
        import rotorpy  # noqa: F401
    except ImportError:
        return False
    return True


__all__ = ["available"]
