"""The compiled (numba) loops: the continuous closed loop and the sampled one.

Every law is one kernel beside its concept (the plant's accelerations in
:mod:`drrs.model`, the IOL law in :mod:`drrs.control.iol`, the estimators in
:mod:`drrs.estimation`, ...), which the Python classes and these loops both
call. The loops themselves exist twice: here compiled, for the controllers
that describe a kernel, and in :mod:`drrs.simulation` and
:mod:`drrs.sampled` over the controller contract, for any controller; they
are tested equal on whole runs. :func:`drrs.simulate` uses the compiled loop
by default where it covers the controller and the command.

The kernels are compiled once and cached on disk by numba (``cache=True``).
numba keys each cached function on its own module's source only, so a kernel
that calls into another kernel module would keep running stale code after that
module changed, or after the state layouts it reads its offsets from
(:mod:`drrs.layout`, the effects' :data:`drrs.effects.EFFECTS`) changed.
The cache is therefore keyed on those modules as one unit:
:func:`_refresh_cache` hashes all of them and clears the cached functions
when the hash differs from the one they were compiled under, in the folders
numba caches them in (:func:`kernel_cache_dirs`: the kernels beside their
concepts, in :mod:`drrs.model` or :mod:`drrs.effects.dynamics`, are cached
beside those modules; each module's folder is :func:`numba_cache_dir`: its
``__pycache__``, or a folder under the one named by ``NUMBA_CACHE_DIR``, or
numba's user-wide cache where the package's folder is read-only).

Where the package's folder cannot be written (a read-only install) and
``NUMBA_CACHE_DIR`` is not set, the kernels are cached in the user's cache
folder, ``$XDG_CACHE_HOME/drrs/numba`` or ``~/.cache/drrs/numba``
(:func:`user_cache_dir`), by setting ``numba.config.CACHE_DIR`` before any
kernel is compiled: numba reads the environment variable only when it is
imported, which may be before drrs is, while its cache locators read
``numba.config.CACHE_DIR`` when a kernel module is imported. That setting
applies to the process's other numba functions too. Where no folder can be
written, the kernels are compiled uncached (:data:`CACHE`: False), after one
line on standard error.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from drrs.fast.cache import CACHE, user_cache_dir

#: The modules compiled by numba, which call each other, and the modules whose
#: constants and types they compile in (paths relative to this package).
KERNEL_MODULES = (
    "jit.py",
    "kernels.py",
    "sampled_kernels.py",
    "kinds.py",
    "bundles.py",
    "../layout.py",
    "../effects/__init__.py",
    "../control/iol.py",
    "../control/outer.py",
    "../control/baselines.py",
    "../control/designs.py",
    "../control/robust_kind.py",
    "../control/disturbance.py",
    "../estimation/finite_time.py",
    "../estimation/regression.py",
    "../estimation/least_squares.py",
    "../control/supervisor.py",
    "../effects/dynamics.py",
    "../effects/sensor.py",
    "../model.py",
    "../integrators.py",
    "../sampled/rates.py",
)


def kernel_source_hash(here: Path | None = None) -> str:
    """SHA-256 of the kernel modules' sources in ``here``, in :data:`KERNEL_MODULES` order."""
    here = Path(__file__).parent if here is None else here
    h = hashlib.sha256()
    for name in KERNEL_MODULES:
        h.update(name.encode())
        h.update((here / name).read_bytes())
    return h.hexdigest()


def numba_cache_dir(here: Path | None = None, module: str = "kernels.py") -> Path:
    """The folder numba caches the kernels of ``module`` in (``here`` is this package by default).

    ``module`` is a path relative to ``here``, as in :data:`KERNEL_MODULES`.
    numba's own choice, by its cache locators in their order (a folder given
    by ``NUMBA_CACHE_DIR``, the module's ``__pycache__`` if writable, a
    user-wide cache); the module's ``__pycache__`` where numba cannot say.
    """
    here = Path(__file__).parent if here is None else here
    path = Path(os.path.normpath(here / module))
    try:
        from numba.core import caching

        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # type: ignore[attr-defined]
        for cls in impl._locator_classes:
            loc = cls.from_function(kernel_source_hash, str(path))
            if loc is not None:
                return Path(loc.get_cache_path())
    except Exception:  # a numba without these internals: its default folder
        pass
    return path.parent / "__pycache__"


def kernel_cache_dirs(here: Path | None = None) -> list[Path]:
    """The folders numba caches the kernels of every :data:`KERNEL_MODULES` module in.

    ``kernels.py``'s first (it holds the stamp of :func:`_refresh_cache`),
    each folder once: the kernels beside their concepts (``drrs/model.py``,
    ``drrs/effects/dynamics.py``, ...) are cached beside those modules.
    """
    dirs: list[Path] = []
    for name in ("kernels.py", *KERNEL_MODULES):
        d = numba_cache_dir(here, name)
        if d not in dirs:
            dirs.append(d)
    return dirs


def _restamp(stamp: Path, digest: str, patterns: tuple[str, ...], others: list[Path]) -> bool:
    """Clear the cached files ``patterns`` and stamp ``digest``, unless the stamp holds it.

    The stamp's folder is cleared, then each of ``others`` where it can be
    (a folder numba could not write either keeps no cache). Returns True when
    the files were cleared.
    """
    if stamp.exists() and stamp.read_text().strip() == digest:
        return False
    for folder in others:
        try:
            if folder.is_dir():
                for pattern in patterns:
                    for f in folder.glob(pattern):
                        f.unlink(missing_ok=True)
        except OSError:
            pass
    cache = stamp.parent
    if cache.is_dir():
        for pattern in patterns:
            for f in cache.glob(pattern):
                f.unlink(missing_ok=True)
    cache.mkdir(parents=True, exist_ok=True)
    stamp.write_text(digest + "\n")
    return True


def _refresh_cache(here: Path | None = None, cache: Path | None = None) -> bool:
    """Drop numba's cached kernels if any kernel module changed since they were compiled.

    The kernels are cleared in every folder of :func:`kernel_cache_dirs`;
    ``cache`` is the folder that holds the stamp (default the first of them,
    ``kernels.py``'s). Returns True when the cache was cleared (or started).
    """
    here = Path(__file__).parent if here is None else here
    folders = kernel_cache_dirs(here)
    if cache is not None:
        folders = [cache, *(f for f in folders if f != cache)]
    cache = folders[0]
    stamp = cache / "drrs-kernels.sha256"
    try:
        return _restamp(stamp, kernel_source_hash(here), ("*.nbi", "*.nbc"), folders[1:])
    except OSError:
        # a folder numba could not write either: it then keeps no cache there
        return False


def refresh_for(source: Path, here: Path | None = None) -> bool:
    """Drop the compiled loops' cache if ``source``, a module of a compiled kind, changed.

    The loops (:mod:`drrs.fast.kernels`, :mod:`drrs.fast.sampled_kernels`)
    compile in the implementations a controller's kind gives
    (:mod:`drrs.fast.kinds`). A kind's module that is one of
    :data:`KERNEL_MODULES` is covered by :func:`_refresh_cache`; any other
    (a controller added to the package, or one of another package) is
    stamped on its own, beside the loops' cache, and the loops' cached
    functions are cleared when its source differs from the stamp. Returns
    True when they were.
    """
    here = Path(__file__).parent if here is None else here
    if not CACHE:
        return False
    source = Path(os.path.realpath(source))
    if any(Path(os.path.realpath(here / name)) == source for name in KERNEL_MODULES):
        return False
    cache = numba_cache_dir(here, "kernels.py")
    key = hashlib.sha256(str(source).encode()).hexdigest()[:16]
    stamp = cache / f"drrs-kind-{key}.sha256"
    loops = ("kernels.*.nb[ic]", "sampled_kernels.*.nb[ic]")
    try:
        return _restamp(stamp, hashlib.sha256(source.read_bytes()).hexdigest(), loops, [])
    except OSError:
        return False


if CACHE:
    _refresh_cache()

# The engine (drrs.fast.engine) is not imported here: the concept modules
# that hold kernels (drrs.model, drrs.effects, ...) import drrs.fast.jit,
# which runs this package first, and the engine imports those modules.

__all__ = [
    "CACHE",
    "KERNEL_MODULES",
    "kernel_cache_dirs",
    "kernel_source_hash",
    "numba_cache_dir",
    "refresh_for",
    "user_cache_dir",
]
