"""Process set-up that must happen before numpy, torch or numba are imported.

``import impc`` (the package's ``__init__``) calls :func:`pin_code_paths` before it sets
numba's cache folder, so the CLI, the stages and every library module get the pins first.

**Code-path pins** (:data:`PINS`): numba, torch (ATen, MKL, oneDNN), numpy and OpenBLAS
otherwise choose machine code per host CPU at run time (numba compiles for the host; ATen
takes AVX-512 kernels on a Zen 4; numpy 2.x has AVX-512 float64 exp/log/sin; OpenBLAS and
MKL pick GEMM kernels per core type), and torch's reductions split their work by the
thread count. Each code-path pin fixes one choice to the x86-64-v3 (AVX2 + FMA) level
that every AMD EPYC and every Intel Xeon since Haswell runs, so the same params give the
same bytes on any such machine. One more variable, ``OMP_WAIT_POLICY``, decides only how
idle OpenMP threads wait (it moves no byte); it is set here because it too must be set
before torch loads. A variable the user has set wins over the pin.

Opt out of the pins (native code paths, outputs that may differ from machine to machine)
with ``IMPC_PIN_CPU=0`` in the environment.
"""

from __future__ import annotations

import os
import sys

#: Environment variable that turns the pins off when set to ``0``.
OPT_OUT_VAR = "IMPC_PIN_CPU"

#: Threads for torch's intra-op pool, MKL, OpenBLAS and polars (reductions split by this
#: count); two, the core count of the machines the project runs on, so pinning costs nothing.
PINNED_THREADS = 2

#: What each pin selects (``variable: value``); applied with ``os.environ.setdefault``.
PINS: dict[str, str] = {
    # numba: compile for the x86-64-v3 level, not the host (``-mcpu=native``). The empty
    # feature list matters: with only the name set, numba adds the host's features
    # (+avx512f on a Zen 4) to it.
    "NUMBA_CPU_NAME": "x86-64-v3",
    "NUMBA_CPU_FEATURES": "",
    # torch ATen: vectorised kernels at AVX2 even where AVX-512 is present.
    "ATEN_CPU_CAPABILITY": "avx2",
    # MKL (torch's BLAS/LAPACK): conditional numerical reproducibility. On AMD processors
    # MKL honours only the COMPATIBLE branch (AVX2 reads back as CNR:AUTO); STRICT makes the
    # result independent of the operands' memory alignment; no dynamic thread count.
    "MKL_CBWR": "COMPATIBLE,STRICT",
    "MKL_DYNAMIC": "FALSE",
    # oneDNN (torch's mkldnn convolutions / matmul): no AVX-512 or AMX kernels.
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "DNNL_MAX_CPU_ISA": "AVX2",
    # numpy 2.4 SIMD dispatch: stop at X86_V3 (AVX2/FMA); the AVX-512 groups are off.
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    # OpenBLAS bundled with numpy/scipy: the Haswell kernels on any core type.
    "OPENBLAS_CORETYPE": "Haswell",
    # Thread counts that reductions split their work by.
    "OMP_NUM_THREADS": str(PINNED_THREADS),
    "MKL_NUM_THREADS": str(PINNED_THREADS),
    "OPENBLAS_NUM_THREADS": str(PINNED_THREADS),
    # polars (tables, group-by means): its thread pool splits float aggregations.
    "POLARS_MAX_THREADS": str(PINNED_THREADS),
    # Not a numerics pin: how torch's idle OpenMP threads wait (sleep, not spin). It moves no
    # byte; on cores shared with another process spinning threads made training iterations
    # 13-20x slower (benchmarks/omp_wait_bench.py, benchmarks/RESULTS.md).
    "OMP_WAIT_POLICY": "PASSIVE",
}

#: Libraries that read their pins once, when they are imported (or first used).
_PINNED_LIBRARIES = ("numpy", "torch", "numba")
_late: list[str] = []  # those already imported when the pins were set


def pins_enabled() -> bool:
    """Whether the code-path pins apply (``IMPC_PIN_CPU`` is unset or not ``0``)."""
    return os.environ.get(OPT_OUT_VAR, "1").strip() != "0"


def pin_code_paths() -> dict[str, str]:
    """Set every pin in :data:`PINS` the user has not set; return the ones this call set.

    Returns:
        ``variable: value`` for each variable written (empty when opted out or all were
        already set by the user).
    """
    if not pins_enabled():
        return {}
    _late[:] = [name for name in _PINNED_LIBRARIES if name in sys.modules]
    written: dict[str, str] = {}
    for name, value in PINS.items():
        if name not in os.environ:
            os.environ[name] = value
            written[name] = value
    return written


def late_imports() -> list[str]:
    """Libraries already imported when the pins were last set (theirs may not apply)."""
    return list(_late)


__all__ = [
    "OPT_OUT_VAR",
    "PINNED_THREADS",
    "PINS",
    "late_imports",
    "pin_code_paths",
    "pins_enabled",
]
