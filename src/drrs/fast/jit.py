"""The numba decorators of the kernels.

A kernel that allocates nothing is compiled without numba's reference
counting (:data:`scalar_kernel`): numba otherwise counts a reference to every
array it is passed, and to every array inside a bundle
(:mod:`drrs.fast.bundles`), on entry and releases them on return, atomic
operations that cost far more than the few dozen flops of a law, a
derivative or a plant step (measured: a call taking a bundle of eight arrays
went from about 120 ns to 2 ns; a 20 s sampled run at 500 Hz from 40-50 ms to
10-20 ms). The arrays such a kernel works on are owned by its caller, which
keeps them alive for the call; views (slices) of them are allowed, new
arrays are not. A kernel that allocates (``np.empty``) keeps the default
(:data:`allocating_kernel`).

numba's option for this (``_nrt``) is not part of its documented interface:
where a numba release does not have it, the kernels are compiled with
reference counting, slower but the same (:data:`NRT_OFF` says which).

The kernels are cached on disk unless no folder can be written
(:data:`drrs.fast.cache.CACHE`).

A small kernel called several times from a hot one (the estimator's
least-squares solves, four times per ETDRK4 step) is inlined into its caller
(:data:`inline_kernel`): a call of its own costs about as much as its
arithmetic (measured: ``robust``'s derivative 156 -> 137 ns).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from numba import njit
from numba.core import cpu

from drrs.fast.cache import CACHE

#: True if this numba compiles the scalar kernels without reference counting.
NRT_OFF = hasattr(cpu.CPUTargetOptions, "_nrt")

F = TypeVar("F", bound=Callable[..., Any])

_SCALAR: dict[str, Any] = {"cache": CACHE, **({"_nrt": False} if NRT_OFF else {})}

#: The decorator of a kernel that allocates no array (no reference counting).
scalar_kernel: Callable[[F], F] = njit(**_SCALAR)

#: The decorator of a small kernel inlined where it is called (in numba's IR;
#: it is compiled with its caller, so it takes the caller's reference counting).
inline_kernel: Callable[[F], F] = njit(cache=CACHE, inline="always")  # type: ignore[assignment]

#: The decorator of a kernel that allocates arrays.
allocating_kernel: Callable[[F], F] = njit(cache=CACHE)  # type: ignore[assignment]
