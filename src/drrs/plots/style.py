"""The figures' common parts: matplotlib on first use, labels, scales, titles, saving."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import atomic_write
from drrs.errors import ConfigError
from drrs.runio import Run
from drrs.simulation import Result

FloatArray = NDArray[np.float64]


def _plt() -> Any:
    """``matplotlib.pyplot`` on the Agg backend, imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Labels of the six entries of the estimate, one notation throughout.
THETA_LABELS = tuple(rf"$\hat\Theta_{i}$" for i in range(1, 7))
#: Units of the entries: ``Theta1`` is a ratio of inertias, ``Theta2`` maps
#: ``Omega = w|w|`` to an angular acceleration.
THETA_UNITS = ("[-]", "[-]") + (r"[(rad/s$^2$)/(rad/s)$^2$]",) * 4

#: Note for the inertia and rotor-coefficient sweeps: the closed loop sees the
#: plant only through ``Theta``, and ``Theta2 = diag(1/J2, 1/J3) C`` with ``C``
#: proportional to ``kf`` and ``ktau``, while ``Theta1`` is a ratio of inertias.
SWEEP_NOTE = (
    "Theta depends on the inertias and on kf, ktau only through kf/J and ktau/J: "
    "inertia x alpha and rotor coefficients x 1/alpha give identical runs "
    "(inertia x2 = motor x0.5)."
)
#: Notes of the paper's figures, by file stem (see :func:`figure_note`).
FIGURE_NOTES = {"sweep_inertia": SWEEP_NOTE, "sweep_motor": SWEEP_NOTE}


def figure_note(stem: str) -> str:
    """The note printed under one of the paper's figures (``""``: none)."""
    return FIGURE_NOTES.get(stem, "")


def _as_run(item: Result | Run, label: str = "") -> Run:
    return item if isinstance(item, Run) else Run.from_result(item, label=label)


def drawable_text(text: str) -> str:
    """``text`` as Matplotlib can draw it, each line drawn as mathtext or as written.

    A line whose ``$...$`` is no valid mathtext has its dollar signs escaped,
    so that it is drawn as written rather than failing.
    """
    import matplotlib.cbook
    from matplotlib.mathtext import MathTextParser

    lines = []
    for line in text.split("\n"):
        if matplotlib.cbook.is_math_text(line):
            try:
                MathTextParser("path").parse(line)
            except ValueError:
                line = line.replace("\\$", "$").replace("$", "\\$")
        lines.append(line)
    return "\n".join(lines)


def describe_title(title: str, *, controllers: Sequence[str] = (), plant: str | None = None) -> str:
    """``title`` with a second line naming the controller(s) and the plant model.

    The result is :func:`drawable_text`: a title or a plant name with a malformed
    ``$...$`` (a file name, a user's ``--title``) is drawn as written.
    """
    return drawable_text(_describe_title(title, controllers=controllers, plant=plant))


def _describe_title(
    title: str, *, controllers: Sequence[str] = (), plant: str | None = None
) -> str:
    parts = []
    names = [c for c in dict.fromkeys(controllers) if c]
    if names:
        parts.append(("controller " if len(names) == 1 else "controllers ") + ", ".join(names))
    if plant:
        parts.append(f"plant {plant}")
    extra = "; ".join(parts)
    if title and extra:
        return f"{title}\n{extra}"
    return title or extra


def _linthresh(values: Sequence[FloatArray], floor: float) -> float:
    """A power of ten below the typical magnitude of the traces, at least ``floor``."""
    levels = [float(np.median(np.abs(v))) for v in values if v.size]
    levels = [v for v in levels if v > 0 and math.isfinite(v)]
    if not levels:
        return floor
    return max(floor, 10.0 ** math.floor(math.log10(min(levels) / 2)))


def rotor_scale_for(traces: Sequence[FloatArray]) -> str:
    """``"symlog"`` when the rotor-speed traces span more than a decade, else ``"linear"``.

    The span is the largest ``|w|`` over the typical (median) ``|w|`` of the
    quietest trace: a sweep over rotor coefficients x0.5..x1000 spans 1.5
    decades, a violent transient above a low steady speed too.
    """
    tops = [float(np.max(np.abs(v))) for v in traces if v.size]
    mids = [float(np.median(np.abs(v))) for v in traces if v.size]
    mids = [m for m in mids if m > 0]
    if not tops or not mids:
        return "linear"
    return "symlog" if max(tops) / min(mids) > 10.0 else "linear"


def _set_scale(ax: Any, scale: str, traces: Sequence[FloatArray], floor: float) -> None:
    if scale == "symlog":
        ax.set_yscale("symlog", linthresh=_linthresh(traces, floor), linscale=0.5)
    elif scale == "log":
        ax.set_yscale("log")
    elif scale != "linear":
        raise ConfigError(f"axis scale {scale!r}: choose linear, log or symlog")


def _scale_note(scale: str) -> str:
    """What a panel title adds for a non-linear rotor axis."""
    return {"symlog": " (symlog axis)", "log": " (magnitude, log axis)"}.get(scale, "")


def _omega_label(rotor: str, scale: str) -> str:
    """Axis label of rotor ``rotor``'s speed (its magnitude on a log axis)."""
    w = rf"\omega_{rotor}"
    return rf"$|{w}|$ [rad/s]" if scale == "log" else rf"${w}$ [rad/s]"


def _color(idx: int, multi: bool) -> str:
    return f"C{idx % 10}" if multi else "C0"


def _draw_angles(
    axes: Any, runs: Sequence[tuple[str, Run]], multi: bool, *, shared_reference: bool = False
) -> None:
    """Angles of each run; the reference dashed (once, in black, if ``shared_reference``)."""
    for idx, (label, run) in enumerate(runs):
        c = _color(idx, multi)
        for k in range(2):
            axes[k].plot(run.t, run.phi[:, k], color=c, label=label if multi else "response")
            if run.r is not None and not (shared_reference and idx > 0):
                axes[k].plot(
                    run.t,
                    run.r[:, k],
                    color=c if multi and not shared_reference else "k",
                    ls="--",
                    lw=1,
                    label=None if multi else "command",
                )


def _draw_errors(axes: Any, runs: Sequence[tuple[str, Run]], multi: bool, scale: str) -> None:
    traces: list[FloatArray] = []
    for idx, (label, run) in enumerate(runs):
        if run.r is None:
            continue
        e = run.r - run.phi
        traces += [e[:, 0], e[:, 1]]
        for k in range(2):
            axes[k].plot(run.t, e[:, k], color=_color(idx, multi), lw=1.2, label=label)
    for ax in axes:
        ax.axhline(0.0, color="k", lw=0.6)
        if scale == "symlog":
            # a fixed threshold: errors are compared with the 0.01 rad criteria
            ax.set_yscale("symlog", linthresh=1e-3, linscale=0.5)
        else:
            _set_scale(ax, scale, traces, 1e-3)


def _draw_rotors(axes: Any, runs: Sequence[tuple[str, Run]], multi: bool, scale: str) -> str:
    traces = [run.omega[:, k] for _, run in runs if run.omega is not None for k in range(2)]
    if scale == "auto":
        scale = rotor_scale_for(traces)
    for idx, (label, run) in enumerate(runs):
        if run.omega is None:
            continue
        for k in range(2):
            # a log axis shows the magnitude |w| (a rotor may turn either way)
            w = np.abs(run.omega[:, k]) if scale == "log" else run.omega[:, k]
            axes[k].plot(run.t, w, color=_color(idx, multi), label=label)
    for ax in axes:
        if scale == "log" and not any(line.get_ydata().size for line in ax.lines):
            continue
        _set_scale(ax, scale, traces, 1e-3)
    return scale


def _finish(axes: Sequence[Any], specs: Sequence[tuple[str, str]]) -> None:
    for i, (ax, (ylabel, name)) in enumerate(zip(axes, specs, strict=True)):
        ax.set_ylabel(ylabel, fontsize=9)
        ax.set_title(f"{chr(ord('a') + i)}) {name}", loc="left", fontsize=9)
        ax.grid(True, alpha=0.3)


def _note(fig: Any, note: str) -> None:
    if note:
        fig.text(0.5, 0.005, note, ha="center", va="bottom", fontsize=8, wrap=True, style="italic")


#: Formats :func:`save` writes, by file suffix.
FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def save(fig: Any, path: str | Path, *, dpi: int = 110, format: str | None = None) -> None:
    """Save ``fig`` atomically (PNG, or the format of ``path``'s suffix) and close it.

    ``format`` overrides the suffix; a suffix other than ``.png``, ``.svg`` and
    ``.pdf`` is written as PNG.
    """
    fmt = format or FORMATS.get(Path(path).suffix.lower(), "png")
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))
    finally:
        _plt().close(fig)
