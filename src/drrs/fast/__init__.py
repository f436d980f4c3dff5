"""Compiled (numba) fast path of the closed loop.

The readable modules (:mod:`drrs.model`, :mod:`drrs.control`,
:mod:`drrs.estimation`, :mod:`drrs.simulation`) are the reference; this
package re-implements the same equations and the same integrator as compiled
kernels and is tested equal to them. :func:`drrs.simulate` uses it by default
where it covers the controller and the command.
"""

from drrs.fast.engine import fast_supported, simulate_fast

__all__ = ["fast_supported", "simulate_fast"]
