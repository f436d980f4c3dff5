"""The kernel of the encoders: noisy, quantized angles.

A rig's encoders report each angle with white Gaussian noise added, then
rounded to the encoder grid (:class:`drrs.effects.RigEffects`'s
``noise_std`` and ``resolution``)::

    y = res * round((phi + noise_std n) / res),   n ~ N(0, 1)

``round`` to the nearest count, halves to even; no rounding without a grid
(``res = 0``). :func:`drrs.effects.measure` and :func:`drrs.effects.quantize`
and the compiled sampled loop call :func:`encoder_angles`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drrs.fast.jit import scalar_kernel

FloatArray = NDArray[np.float64]


@scalar_kernel
def encoder_angles(
    angles: FloatArray, noise_std: float, resolution: float, noise: FloatArray, out: FloatArray
) -> None:
    """What the encoders report for ``angles`` into ``out`` (the same length) [rad].

    ``noise`` holds a standard normal draw per angle (read only when
    ``noise_std > 0``); ``resolution`` is the grid [rad], 0 for none.
    """
    for i in range(out.size):
        v = angles[i]
        if noise_std > 0.0:
            v = v + noise_std * noise[i]
        if resolution != 0.0:
            v = resolution * np.rint(v / resolution)
        out[i] = v
