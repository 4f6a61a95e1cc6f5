"""impc-pipeline: Imperative MPC for UAV attitude control, learned offline from flight logs."""

__version__ = "0.1.0"
__all__ = ["__version__"]
