"""Controllers by name: the built-in table, entry points, and run-time registration.

A name resolves, in this order, to

1. a factory registered in this process with :func:`register_controller`;
2. a built-in (:data:`BUILTIN`: ``ctc``, ``lqr``, ``oracle``, ``paper``,
   ``pid``, ``robust``), declared by the module that holds it (a literal
   ``CONTROLLERS = {"name": "factory"}``, read without importing it), so
   that a source tree works without being installed;
3. an entry point of the group :data:`ENTRY_POINT_GROUP` (``drrs.controllers``)
   of an installed distribution: ``name = "module:callable"``. A package
   declares its controllers in its ``pyproject.toml``::

       [project.entry-points."drrs.controllers"]
       detuned = "my_package.controllers:make_detuned"

   Entry points are listed lazily, the first time a name is looked up, and a
   factory is imported only when it is used. An entry point with the name of
   a built-in is ignored.

A factory is ``factory(params, plant=...)`` or ``factory(params)``: ``params``
is the plant the controller may know (only an oracle, or a baseline tuned on a
nominal plant, reads it), ``plant`` the model it runs on (``"gimbal"`` or
``"paper"``), passed when the factory takes a ``plant`` argument.

Worker processes
----------------
Built-ins and entry points are found by name in any process that can import
them, so spawned pool workers and Dask workers find them too. A factory
registered at run time lives in one process only; :func:`worker_reference`
gives the ``"module:qualname"`` under which a worker imports it and
:func:`ensure_registered` registers it there. A lambda or a function defined
inside another function has no such address: a study over several processes
refuses it with a :class:`~drrs.errors.ConfigError` saying so.
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from drrs.control.base import Controller
from drrs.errors import ConfigError
from drrs.model import DEFAULT_PLANT, check_plant
from drrs.params import PlantParams
from drrs.validate import check_arguments

#: ``factory(params, plant) -> Controller``; ``plant`` names the model it runs on.
ControllerFactory = Callable[..., Controller]

#: Entry-point group of third-party controllers (``name = "module:callable"``).
ENTRY_POINT_GROUP = "drrs.controllers"


def declared_controllers(
    folder: Path | None = None, package: str = "drrs.control"
) -> dict[str, str]:
    """The controllers the modules of ``package`` declare: ``name -> "module:factory"``.

    A module declares its controllers in a module-level literal
    ``CONTROLLERS = {"name": "factory_function", ...}``. The modules are read,
    not imported (a controller's module is imported only when it is used);
    the names come out sorted.
    """
    folder = Path(__file__).parent if folder is None else folder
    found: dict[str, str] = {}
    for path in sorted(folder.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in tree.body:
            target = node.targets[0] if isinstance(node, ast.Assign) else None
            if isinstance(node, ast.AnnAssign):
                target = node.target
            value = getattr(node, "value", None)
            if not (isinstance(target, ast.Name) and target.id == "CONTROLLERS") or value is None:
                continue
            declared = ast.literal_eval(value)
            for name, factory in declared.items():
                found[str(name)] = f"{package}.{path.stem}:{factory}"
    return dict(sorted(found.items()))


#: The built-in controllers: ``name -> "module:callable"`` of the factory, as
#: the modules of :mod:`drrs.control` declare them (:func:`declared_controllers`).
BUILTIN: dict[str, str] = declared_controllers()

# Factories registered at run time, and the ones already imported (by name).
_REGISTERED: dict[str, ControllerFactory] = {}
_LOADED: dict[str, ControllerFactory] = {}
_ENTRY_POINTS: dict[str, EntryPoint] | None = None


def _entry_points() -> dict[str, EntryPoint]:
    """The entry points of :data:`ENTRY_POINT_GROUP` by name (listed once, then kept)."""
    global _ENTRY_POINTS
    if _ENTRY_POINTS is None:
        found: dict[str, EntryPoint] = {}
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            if ep.name not in BUILTIN:
                found.setdefault(ep.name, ep)
        _ENTRY_POINTS = found
    return _ENTRY_POINTS


def refresh_entry_points() -> None:
    """Forget the listed entry points (after installing a distribution in this process)."""
    global _ENTRY_POINTS
    _ENTRY_POINTS = None
    for name in [n for n in _LOADED if n not in BUILTIN]:
        del _LOADED[name]


def controller_names() -> tuple[str, ...]:
    """Names accepted by :func:`make_controller`: built-ins, then registered, then entry points."""
    names = dict.fromkeys(BUILTIN)
    names.update(dict.fromkeys(_REGISTERED))
    names.update(dict.fromkeys(sorted(_entry_points())))
    return tuple(names)


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Add (or replace) a named controller factory in this process.

    ``factory(params, plant=...)`` or ``factory(params)``: ``params`` is the
    plant the controller may know (only an oracle reads it), ``plant`` the
    model it runs on (``"gimbal"`` or ``"paper"``), passed when the factory
    takes a ``plant`` argument.

    Worker processes do not see this call. A study over several processes
    registers the factory again in each worker from its module path, which
    needs a module-level function (see :func:`worker_reference`); to make a
    controller available everywhere, declare it as an entry point of the group
    ``drrs.controllers`` instead.
    """
    _REGISTERED[name] = factory


def _import(reference: str) -> object:
    """The object at ``"module:qualname"``."""
    module, _, qualname = reference.partition(":")
    obj: object = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _factory(name: str) -> ControllerFactory | None:
    """The factory of ``name``, imported if needed, or ``None`` for an unknown name."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    if name in _LOADED:
        return _LOADED[name]
    if name in BUILTIN:
        factory = _import(BUILTIN[name])
    else:
        ep = _entry_points().get(name)
        if ep is None:
            return None
        try:
            factory = ep.load()
        except Exception as exc:
            raise ConfigError(
                f"controller {name!r} (entry point {ep.value!r} of {ENTRY_POINT_GROUP}) "
                f"cannot be loaded: {type(exc).__name__}: {exc}"
            ) from None
    if not callable(factory):
        raise ConfigError(f"controller {name!r}: {factory!r} is not a callable factory")
    _LOADED[name] = factory
    return factory


def _takes_plant(factory: ControllerFactory) -> bool:
    """True if ``factory`` has a ``plant`` parameter (kept per factory: a study asks per run)."""
    try:
        return _takes_plant_cached(factory)
    except TypeError:  # an unhashable callable: read its signature each time
        return _has_plant_parameter(factory)


@functools.lru_cache(maxsize=64)
def _takes_plant_cached(factory: ControllerFactory) -> bool:
    return _has_plant_parameter(factory)


def _has_plant_parameter(factory: ControllerFactory) -> bool:
    try:
        return "plant" in inspect.signature(factory).parameters
    except (TypeError, ValueError):
        return False


def make_controller(
    name: str | Controller, params: PlantParams, *, plant: str = DEFAULT_PLANT
) -> Controller:
    """Build a controller by name for a run on ``plant`` (an instance is returned as is).

    ``params`` is the plant a controller may know: the ``oracle`` inverts it,
    the ``pid`` and ``lqr`` baselines are tuned on it as the nominal model;
    ``paper`` and ``robust`` do not read it.

    Raises
    ------
    ConfigError
        If the name or the plant is unknown.

    """
    check_arguments(controller=name, params=params)
    check_plant(plant)
    if isinstance(name, Controller):
        return name
    factory = _factory(name) if isinstance(name, str) else None
    if factory is None:
        raise ConfigError(
            f"unknown controller {name!r}; choose one of {', '.join(controller_names())}"
        )
    return factory(params, plant=plant) if _takes_plant(factory) else factory(params)


def worker_reference(name: str) -> str | None:
    """How a worker process finds the controller ``name``.

    Returns
    -------
    str or None
        ``None`` when the name alone finds it in any process (a built-in or an
        entry point, not replaced at run time); else the ``"module:qualname"``
        of the factory registered with :func:`register_controller`, for
        :func:`ensure_registered`.

    Raises
    ------
    ConfigError
        If the name is unknown, or its run-time factory cannot be imported by
        module path (a lambda, a function defined inside another, a callable
        object, or a function of ``__main__``).

    """
    if name not in _REGISTERED:
        if name in BUILTIN or name in _entry_points():
            return None
        raise ConfigError(
            f"unknown controller {name!r}; choose one of {', '.join(controller_names())}"
        )
    factory = _REGISTERED[name]
    module = getattr(factory, "__module__", None)
    qualname = getattr(factory, "__qualname__", None)
    fix = (
        f"declare it as an entry point of the group {ENTRY_POINT_GROUP!r} or register "
        "a module-level function of an importable module"
    )
    if not isinstance(module, str) or not isinstance(qualname, str):
        raise ConfigError(
            f"controller {name!r} was registered as {factory!r}, which worker processes "
            f"cannot import by module path; {fix}"
        )
    reference = f"{module}:{qualname}"
    if "<" in qualname or module == "__main__":
        raise ConfigError(
            f"controller {name!r} was registered as {reference}, which worker processes "
            f"cannot import (a lambda, a local function, or one of __main__); {fix}"
        )
    try:
        same = _import(reference) is factory
    except (ImportError, AttributeError):
        same = False
    if not same:
        raise ConfigError(
            f"controller {name!r}: its factory is not importable as {reference}; {fix}"
        )
    return reference


def worker_registrations() -> tuple[tuple[str, str], ...]:
    """``(name, reference)`` of every run-time registration a worker can import.

    What :func:`drrs.batch.run_batch` hands its workers, which register each
    with :func:`ensure_registered`; registrations that cannot be imported by
    module path are left out (a study refuses those up front, see
    :func:`worker_reference`).
    """
    out = []
    for name in _REGISTERED:
        try:
            reference = worker_reference(name)
        except ConfigError:
            continue
        if reference is not None:
            out.append((name, reference))
    return tuple(out)


def ensure_registered(name: str, reference: str | None) -> None:
    """In a worker: register ``name`` from ``reference`` (of :func:`worker_reference`).

    ``None`` does nothing (the name finds a built-in or an entry point). A
    name already registered with the factory at ``reference`` is left as it is.
    """
    if reference is None:
        return
    factory = _import(reference)
    if _REGISTERED.get(name) is not factory:
        if not callable(factory):
            raise ConfigError(f"controller {name!r}: {reference} is not a callable factory")
        _REGISTERED[name] = factory
