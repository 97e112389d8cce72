"""Print the floating-point environment the chapters run in, and refuse one that did not take.

``.ci/run`` runs nbval twice: once as the machine comes, once with numpy's AVX2/AVX-512 loops
disabled (``NPY_DISABLE_CPU_FEATURES``), OpenBLAS on other kernels (``OPENBLAS_CORETYPE``) and
numba compiling for a generic CPU (``NUMBA_CPU_NAME=generic``). This script runs just before the
second pass: it prints which vector kernels numpy dispatches to, which OpenBLAS core is in use and
which CPU numba compiles for, and exits 1 when a requested setting is not in force, so that the
second pass cannot silently repeat the first.
"""
from __future__ import annotations

import ctypes
import glob
import os
import pathlib
import sys


def openblas_core() -> str:
    """The OpenBLAS core type of the library numpy loaded, or ``"unknown"``."""
    import numpy as np

    libs = pathlib.Path(np.__file__).parent.parent / "numpy.libs"
    for path in glob.glob(str(libs / "libscipy_openblas*.so*")):
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename"):
            if hasattr(lib, name):
                getter = getattr(lib, name)
                getter.restype = ctypes.c_char_p
                return getter().decode()
    return "unknown"


def main() -> int:
    import numba
    import numpy as np
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    dispatched = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    core = openblas_core()
    print(f"numpy {np.__version__}: vector kernels in use {dispatched or 'baseline only'}")
    print(f"OpenBLAS core: {core}")
    print(f"numba {numba.__version__}: compiling for CPU {numba.config.CPU_NAME or 'host'}, "
          f"cache {numba.config.CACHE_DIR or 'beside the sources'}")
    problems = []
    for feature in filter(None, os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()):
        if __cpu_features__.get(feature):
            problems.append(f"numpy still dispatches to {feature}")
    wanted = os.environ.get("OPENBLAS_CORETYPE")
    if wanted and core != "unknown" and core.lower() != wanted.lower():
        problems.append(f"OpenBLAS runs core {core}, not {wanted}")
    if os.environ.get("NUMBA_CPU_NAME") and numba.config.CPU_NAME != os.environ["NUMBA_CPU_NAME"]:
        problems.append("numba ignored NUMBA_CPU_NAME")
    for problem in problems:
        print(f"error: {problem}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
