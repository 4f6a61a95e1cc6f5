"""The cross-simulator: our controllers flown in RotorPy (rotorpy is imported only here)."""
