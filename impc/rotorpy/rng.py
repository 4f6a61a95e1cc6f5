"""Per-flight random streams for RotorPy's models, which draw from numpy's global generator.

RotorPy's ``Imu`` and ``DrydenGust`` call ``np.random.normal`` / ``np.random.uniform``,
i.e. the legacy global ``RandomState``. To keep DESIGN §2 (every flight's randomness from its
own seed, a flight reproducible alone, same params → same bytes) each flight owns a
:class:`LegacyStream`: a saved ``RandomState`` state that :meth:`LegacyStream.active`
installs as the global one for the duration of a RotorPy call and takes back afterwards,
restoring whatever the caller's global state was.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from impc.arrays import F64


def stream_seed(seed: int, stream: int) -> int:
    """A 32-bit seed (what ``RandomState`` takes) for stream ``stream`` of flight ``seed``."""
    return int(np.random.SeedSequence([seed, stream]).generate_state(1)[0])


class LegacyStream:
    """numpy's global generator, one flight's own: seeded once, carried between uses.

    Args:
        seed: 32-bit seed of the stream (:func:`stream_seed`).
    """

    def __init__(self, seed: int) -> None:
        self._generator = np.random.RandomState(seed)

    @contextmanager
    def active(self) -> Iterator[None]:
        """Make this stream numpy's global generator inside the ``with`` block."""
        saved = np.random.get_state(legacy=False)  # noqa: NPY002 (RotorPy's generator)
        np.random.set_state(self._generator.get_state(legacy=False))  # noqa: NPY002
        try:
            yield
        finally:
            self._generator.set_state(np.random.get_state(legacy=False))  # noqa: NPY002
            np.random.set_state(saved)  # noqa: NPY002

    def standard_normal(self, n: int) -> F64:
        """The stream's next ``n`` standard normals: what ``np.random.normal`` calls of
        ``n`` values in all would draw from it inside :meth:`active` (legacy Gaussian, the
        cached second value included)."""
        out: F64 = self._generator.standard_normal(n)
        return out


__all__ = ["LegacyStream", "stream_seed"]
