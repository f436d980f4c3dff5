"""Compiled controllers: what the compiled loops ask of a controller, and the kinds that answer.

The compiled loops (:mod:`drrs.fast.kernels`, the continuous closed loop, and
:mod:`drrs.fast.sampled_kernels`, one sample of a sampled loop) are written
once, for every controller that describes a kernel
(:meth:`drrs.control.base.Controller.kernel`). Where they need the controller
they call one of the operations below. A controller's *kind* answers them:
a subclass of :class:`~drrs.fast.bundles.ClosedLoop` (the bundle the loops
are given), registered with :func:`register_kind`, and the implementations
it gives with :func:`implements`, kept in the controller's own module. An
operation a kind does not implement takes the default written here (the
oracle's behaviour: the law's fixed ``Theta``, no state of its own to
integrate, no identification phase).

numba compiles a loop once per bundle type, with each operation's
implementation for that type inlined (numba's ``overload``): the loops never
test a controller's kind at run time, and adding a compiled controller
changes no loop. Under ``NUMBA_DISABLE_JIT=1`` the same implementations run
as Python, chosen by the bundle's type.

The operations, each given the bundle ``lp``:

``identifying(t, y, lp, om)``
    True while the controller identifies the plant before closing the loop;
    it has then written the rotor input of that phase into ``om``. Default
    False.
``law_input(t, y, lp, ref, om, s, c, constant)``
    The rotor input of the closed loop into ``om``, given the command's
    ``ref = [r, dr, ddr]``, ``s, c = sin, cos`` of the pitch and whether
    the command is held constant (the servo's command). Default:
    the paper's outer loops (servo or tracking, :func:`~drrs.control.outer.outer_v`)
    and :func:`invert`.
``invert(y, lp, v0, v1, om, s, c)``
    The IOL law (:func:`~drrs.control.iol.iol`) for the outer loop's ``v``
    with the ``Theta`` the controller holds, into ``om``. Default: the fixed
    ``lp.theta_c``.
``law_theta(lp, y, th)``
    That ``Theta`` into ``th`` (6), for a rig law's model of the
    accelerations. Default ``lp.theta_c``. A kind whose ``Theta`` lives in
    its state implements both.
``state_derivative(y, om, lp, out, s, c)``
    The derivative of the controller's own state (after the servo) into
    ``out``. Default: none.
``servo_always(lp)``
    True if the servo integrates under every command, not only a constant
    one. Default False.
``observer_start(lp)``
    Where a rig law's disturbance observer starts in the joint state.
    Default: after the servo.
"""

from __future__ import annotations

import inspect
import types
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import overload
from numpy.typing import NDArray

from drrs.control.iol import iol
from drrs.control.outer import outer_v
from drrs.fast import refresh_for
from drrs.fast.bundles import ClosedLoop
from drrs.layout import ORACLE_Y, Layout

FloatArray = NDArray[np.float64]

#: The servo's offset in every joint state ``[x, q, ...]``.
Q = ORACLE_Y.start("q")
#: Where the state after the servo starts: a rig law's observer by default.
AFTER_SERVO = ORACLE_Y.size


@dataclass(frozen=True)
class CompiledKind:
    """A kind of compiled controller, as :func:`register_kind` records it.

    ``name``: the name a :class:`~drrs.layout.KernelSpec` gives; ``bundle``:
    its :class:`~drrs.fast.bundles.ClosedLoop` subclass; ``layout``: its joint
    state ``[x, z]``; ``size(gains)``: the joint state's size for the packed
    settings (the layout's, unless the settings add states).
    """

    name: str
    bundle: type[ClosedLoop]
    layout: Layout
    size: Callable[[FloatArray], int]


_KINDS: dict[str, CompiledKind] = {}
_IMPLS: dict[str, dict[type, Callable[..., Any]]] = {}


def register_kind(
    name: str,
    bundle: type[ClosedLoop],
    layout: Layout,
    *,
    size: Callable[[FloatArray], int] | None = None,
) -> CompiledKind:
    """Register a compiled controller kind (at the import of the controller's module).

    ``bundle`` must be a subclass of :class:`~drrs.fast.bundles.ClosedLoop`
    of its own (``class MyLoop(ClosedLoop): __slots__ = ()``): its type
    selects the implementations. The compiled loops cached for this kind are
    dropped when the registering module's source changes.
    """
    if not (isinstance(bundle, type) and issubclass(bundle, ClosedLoop)) or bundle is ClosedLoop:
        raise TypeError(f"kind {name!r}: bundle must be a subclass of ClosedLoop of its own")
    kind = CompiledKind(name, bundle, layout, size if size is not None else (lambda g: layout.size))
    _KINDS[name] = kind
    module = inspect.getmodule(bundle)
    source = getattr(module, "__file__", None)
    if source is not None:
        refresh_for(Path(source))
    return kind


def kind_of(name: str) -> CompiledKind:
    """The registered kind ``name`` (its controller's module registers it when imported)."""
    try:
        return _KINDS[name]
    except KeyError:
        known = ", ".join(sorted(_KINDS)) or "none"
        raise KeyError(
            f"no compiled controller kind {name!r} is registered (known: {known}); "
            "its module registers it with drrs.fast.kinds.register_kind"
        ) from None


def implements(operation: Callable[..., Any], bundle: type[ClosedLoop]) -> Callable[[Any], Any]:
    """Decorator: the implementation of ``operation`` (a function of this module) for ``bundle``.

    The function takes the operation's arguments and is written as numba
    compiles it (no allocation: the loops run without reference counting).
    """

    def register(fn: Callable[..., Any]) -> Callable[..., Any]:
        _IMPLS[operation.__name__][bundle] = fn
        return fn

    return register


def _impl(operation: str, bundle: type) -> Callable[..., Any]:
    """The implementation of ``operation`` for ``bundle``, or the default."""
    return _IMPLS[operation].get(bundle, _DEFAULTS[operation])


def _typed(operation: str, lp: Any) -> Callable[..., Any]:
    """:func:`_impl` for numba's type ``lp`` of a bundle (its ``instance_class``)."""
    return _bare(_impl(operation, getattr(lp, "instance_class", type(None))))


def _bare(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` without its annotations.

    numba holds an overload's typing and implementation signatures equal,
    annotations included.
    """
    bare = types.FunctionType(
        fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__
    )
    bare.__qualname__ = fn.__qualname__
    return bare


# The operations as Python calls them (NUMBA_DISABLE_JIT, or a call from
# Python) and, below each, the overload numba compiles in its place. An
# implementation takes the same parameter names (numba checks them).


def identifying(t: float, y: FloatArray, lp: Any, om: FloatArray) -> bool:
    """True while the controller identifies the plant (the phase's input is then in ``om``)."""
    return bool(_impl("identifying", type(lp))(t, y, lp, om))


def _identifying_typed(t: Any, y: Any, lp: Any, om: Any) -> Any:
    return _typed("identifying", lp)


def law_input(
    t: float,
    y: FloatArray,
    lp: Any,
    ref: FloatArray,
    om: FloatArray,
    s: float,
    c: float,
    constant: bool,
) -> None:
    """The closed loop's rotor input into ``om`` (``constant``: the command is held)."""
    _impl("law_input", type(lp))(t, y, lp, ref, om, s, c, constant)


def _law_input_typed(
    t: Any, y: Any, lp: Any, ref: Any, om: Any, s: Any, c: Any, constant: Any
) -> Any:
    return _typed("law_input", lp)


def law_theta(lp: Any, y: FloatArray, th: FloatArray) -> None:
    """The ``Theta`` the law inverts into ``th`` (6)."""
    _impl("law_theta", type(lp))(lp, y, th)


def _law_theta_typed(lp: Any, y: Any, th: Any) -> Any:
    return _typed("law_theta", lp)


def invert(
    y: FloatArray, lp: Any, v0: float, v1: float, om: FloatArray, s: float, c: float
) -> None:
    """The IOL law for the outer loop's ``v`` with the controller's ``Theta``, into ``om``."""
    _impl("invert", type(lp))(y, lp, v0, v1, om, s, c)


def _invert_typed(y: Any, lp: Any, v0: Any, v1: Any, om: Any, s: Any, c: Any) -> Any:
    return _typed("invert", lp)


def state_derivative(
    y: FloatArray, om: FloatArray, lp: Any, out: FloatArray, s: float, c: float
) -> None:
    """The derivative of the controller's state after the servo into ``out``."""
    _impl("state_derivative", type(lp))(y, om, lp, out, s, c)


def _state_derivative_typed(y: Any, om: Any, lp: Any, out: Any, s: Any, c: Any) -> Any:
    return _typed("state_derivative", lp)


def servo_always(lp: Any) -> bool:
    """True if the servo integrates under every command."""
    return bool(_impl("servo_always", type(lp))(lp))


def _servo_always_typed(lp: Any) -> Any:
    return _typed("servo_always", lp)


def observer_start(lp: Any) -> int:
    """Where a rig law's disturbance observer starts in the joint state."""
    return int(_impl("observer_start", type(lp))(lp))


def _observer_start_typed(lp: Any) -> Any:
    return _typed("observer_start", lp)


# The defaults: the oracle's behaviour.


def _default_identifying(t: float, y: FloatArray, lp: Any, om: FloatArray) -> bool:
    return False


def _default_law_input(
    t: float,
    y: FloatArray,
    lp: Any,
    ref: FloatArray,
    om: FloatArray,
    s: float,
    c: float,
    constant: bool,
) -> None:
    # the paper's outer loops (no lag, no integral while tracking, no observer):
    # k6 stands in for the unused K8, no (ref[2]) for the unused rig inputs
    k6 = lp.k6
    no = ref[2]
    v0, v1 = outer_v(
        y,
        y[Q : Q + 2],
        ref,
        constant,
        k6,
        lp.k4,
        True,  # from_zero: the paper's v = 0 - K6 [x; q]
        0.0,  # lag
        k6,
        False,  # integral_tracking
        no,
        no,
        no,
        1.0,
        False,  # observer
        no,
    )
    invert(y, lp, v0, v1, om, s, c)


def _default_law_theta(lp: Any, y: FloatArray, th: FloatArray) -> None:
    for i in range(6):
        th[i] = lp.theta_c[i]


def _default_invert(
    y: FloatArray, lp: Any, v0: float, v1: float, om: FloatArray, s: float, c: float
) -> None:
    iol(y, lp.theta_c, v0, v1, om, lp.law, s, c)


def _default_state_derivative(
    y: FloatArray, om: FloatArray, lp: Any, out: FloatArray, s: float, c: float
) -> None:
    return None


def _default_servo_always(lp: Any) -> bool:
    return False


def _default_observer_start(lp: Any) -> int:
    return AFTER_SERVO


_DEFAULTS: dict[str, Callable[..., Any]] = {
    "identifying": _default_identifying,
    "law_input": _default_law_input,
    "law_theta": _default_law_theta,
    "invert": _default_invert,
    "state_derivative": _default_state_derivative,
    "servo_always": _default_servo_always,
    "observer_start": _default_observer_start,
}
_IMPLS.update({name: {} for name in _DEFAULTS})

# numba's pedantic check of its own inlined IR reports the inlined kernels'
# renamed locals as out of scope; the compiled code computes the same (the
# loops' whole runs are tested against closed forms and the Python loops),
# so the check's warnings are not shown.
warnings.filterwarnings(
    "ignore", message=r"variable '.*' is not in scope", category=NumbaIRAssumptionWarning
)

for _op, _typer in (
    (identifying, _identifying_typed),
    (law_input, _law_input_typed),
    (law_theta, _law_theta_typed),
    (invert, _invert_typed),
    (state_derivative, _state_derivative_typed),
    (servo_always, _servo_always_typed),
    (observer_start, _observer_start_typed),
):
    overload(_op, inline="always")(_bare(_typer))


__all__ = [
    "CompiledKind",
    "identifying",
    "implements",
    "invert",
    "kind_of",
    "law_input",
    "law_theta",
    "observer_start",
    "register_kind",
    "servo_always",
    "state_derivative",
]
