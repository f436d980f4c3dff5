"""Python side of the compiled sampled loop: one compiled call per chunk of samples.

:func:`run_compiled` runs :func:`drrs.sampled.simulate_sampled`'s loop
(encoders, controller step, input delay, plant with its effects, records)
in :func:`drrs.fast.sampled_kernels.sampled_run`, with no Python per
sample. The measurement noise is drawn from the run's generator in one
block, in the order the reference loop draws it, and the generator is left
where the reference leaves it, so both give the same run. The loop goes in
chunks of :data:`CHUNK_SAMPLES`, so that an interrupt (Ctrl-C) is seen
between two of them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from drrs.effects import RigEffects
from drrs.fast.engine import _interrupts_between_chunks
from drrs.fast.kinds import kind_of
from drrs.fast.notice import compile_notice
from drrs.sampled.controller import INTERVAL_TOLERANCE, SampledController

if TYPE_CHECKING:
    from drrs.effects.plant import PlantIntegrator

FloatArray = NDArray[np.float64]

#: Samples per compiled call (an interrupt is seen between two calls).
CHUNK_SAMPLES = 20_000


class SampledRows(NamedTuple):
    """The rows and the end of a compiled sampled run.

    ``t``, ``x`` (4), ``omega`` (the rotor speeds acting, 2), ``theta_hat``
    (6), ``y`` (the measured angles, 2), ``w_cmd`` (2) per row; ``status``:
    one of the ``RUN_*`` codes of :mod:`drrs.fast.sampled_kernels`; ``stop``:
    its time [s].
    """

    t: FloatArray
    x: FloatArray
    omega: FloatArray
    theta_hat: FloatArray
    y: FloatArray
    w_cmd: FloatArray
    status: int
    stop: float


def run_compiled(
    sc: SampledController,
    integrator: PlantIntegrator,
    effects: RigEffects,
    x0: FloatArray,
    rng: np.random.Generator,
    *,
    n: int,
    times: FloatArray | None,
    nominal: bool,
    every: int,
    phi_v_limit: float,
) -> SampledRows:
    """The ``n`` periods of a sampled run with the compiled engine of ``sc``.

    Arguments as validated by :func:`drrs.sampled.simulate_sampled`; ``x0``
    the plant's initial state (4), the rotors at rest.
    """
    from drrs.fast import sampled_kernels as sk

    kern = sc._kernel
    assert kern is not None
    spec = kern.spec
    layout = kind_of(spec.kind).layout
    theta_at = layout.start("est.theta") if "est.theta" in layout.names(nested=True) else -1

    # the noise of every measurement the run can take (n + 1 samples, and the
    # one at a pitch-limit stop), drawn as the reference draws it, one pair at a time
    noisy = effects.noise_std > 0
    saved = rng.bit_generator.state if noisy else None
    if noisy:
        noise = np.empty((n + 2, 2))
        noise[: n + 1] = rng.standard_normal((n + 1, 2))
        at_end = rng.bit_generator.state  # where a run of all n + 1 samples leaves it
        noise[n + 1] = rng.standard_normal(2)
    else:
        noise = np.zeros((n + 2, 2))

    plant = sk.SampledPlant(
        theta=np.ascontiguousarray(integrator.theta, dtype=float),
        consts=np.ascontiguousarray(integrator.consts, dtype=float),
        max_step=float(integrator.max_step),
        noise_std=float(effects.noise_std),
        resolution=float(effects.resolution),
        lag=float(effects.rotor_lag),
        limit=float(effects.rotor_limit),
        phi_lim=float(phi_v_limit),
    )
    s = np.concatenate([np.asarray(x0, dtype=float), np.zeros(2)])
    y0 = np.empty(2)
    sk._measure(s, plant, noise[0], y0)
    fs = sc.fast_state(sc.init(y0))
    ring = np.zeros((effects.input_delay, 2))
    m_max = n // every + 3
    out = sk.RunRows(
        t=np.empty(m_max),
        x=np.empty((m_max, 4)),
        w=np.empty((m_max, 2)),
        theta=np.empty((m_max, 6)),
        y=np.empty((m_max, 2)),
        w_cmd=np.empty((m_max, 2)),
    )
    state = np.zeros(9)
    state[5] = np.nan
    y = y0.copy()
    tt = np.empty(0) if times is None else np.ascontiguousarray(times, dtype=float)
    k = 0
    with _interrupts_between_chunks() as interrupted:
        while k <= n:
            if interrupted:
                raise KeyboardInterrupt
            k1 = min(n + 1, k + CHUNK_SAMPLES)
            with compile_notice(sk.sampled_run, "the sampled loop's kernels"):
                sk.sampled_run(
                    kern.lp,
                    kern.sl,
                    plant,
                    k,
                    k1,
                    n,
                    tt,
                    bool(nominal),
                    int(every),
                    noise,
                    int(theta_at),
                    float(INTERVAL_TOLERANCE),
                    s,
                    ring,
                    state,
                    fs.arrays,
                    y,
                    out,
                    kern.scratch,
                )
            k = int(state[8])
            if int(state[6]) != sk.RUN_OK:
                break
        if interrupted:
            raise KeyboardInterrupt
    status = int(state[6])
    if noisy:
        # leave the generator where the reference loop leaves it: k + 1 pairs
        # drawn by a run that stopped at sample k, n + 1 by one that completed
        assert saved is not None
        used = k + (status != sk.RUN_OK)
        if used == n + 1:
            rng.bit_generator.state = at_end
        elif used < n + 1:
            rng.bit_generator.state = saved
            rng.standard_normal((used, 2))
    m = int(state[0])
    if m == 0:  # the first command was not finite: the run's one row is its start
        th = fs.xz[theta_at : theta_at + 6] if theta_at >= 0 else kern.lp.theta_c
        return SampledRows(
            np.zeros(1),
            s[None, :4].copy(),
            np.zeros((1, 2)),
            np.array(th, dtype=float)[None, :],
            y[None, :].copy(),
            np.zeros((1, 2)),
            status,
            float(state[7]),
        )
    t, x, w, th, yy, c = (a[:m].copy() for a in out)
    return SampledRows(t, x, w, th, yy, c, status, float(state[7]))
