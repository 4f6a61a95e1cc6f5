"""Type aliases of the numpy arrays the library passes around (for annotations only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
"""float64 array (SI values)."""
F32 = npt.NDArray[np.float32]
"""float32 array."""
I64 = npt.NDArray[np.int64]
"""int64 array (``t_ns`` time stamps, indices)."""
I8 = npt.NDArray[np.int8]
"""int8 array (flags packed for the numba kernels)."""
Mask = npt.NDArray[np.bool_]
"""bool array."""

__all__ = ["F32", "F64", "I8", "I64", "Mask"]
