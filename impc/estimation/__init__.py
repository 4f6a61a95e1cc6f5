"""State estimation from IMU samples: the classic strapdown integrator."""

from impc.estimation.strapdown import StrapdownIntegrator, integrate

__all__ = ["StrapdownIntegrator", "integrate"]
