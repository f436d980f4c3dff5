r"""Figures of runs, each a function of results.

Response figures (:func:`plot_response`) have panels of the angles ``phi_v``
and ``phi_h`` against the command (dashed), of the tracking error ``r - y``
(on a symmetric-log axis, so that a 0.03 rad steady error shows beside a
1 rad transient), and of the rotor speeds ``w_a, w_b`` (on a symmetric-log
axis when the traces span more than a decade). Estimate figures
(:func:`plot_estimates`) have one panel per entry of the estimate
:math:`\hat\Theta_i`, ``i = 1..6`` (``Theta = [Theta1 (2), Theta2 row by row
(4)]``), the true value dotted. :func:`plot_run` draws every panel of one run
read from a file (``drrs plot``), :func:`plot_comparison` several controllers
on the same command, and :func:`plot_montecarlo` the success map of a
Monte-Carlo study.

Titles name the controller (from the results) and, when given the ``plant``
keyword, the plant model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import atomic_write
from drrs.errors import ConfigError
from drrs.montecarlo.distribution import MIN_GEOMETRY_SINE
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

#: Failure reasons of a Monte-Carlo run, in the order a plant's reason is chosen.
FAILURE_STYLES = {
    "nonfinite": ("X", "tab:red", "diverged (nonfinite)"),
    "phi_v_limit": ("^", "tab:orange", "pitch limit reached (phi_v_limit)"),
    "error": ("o", "tab:purple", "error too large"),
}


def figure_note(stem: str) -> str:
    """The note printed under one of the paper's figures (``""``: none)."""
    return FIGURE_NOTES.get(stem, "")


def _as_run(item: Result | Run, label: str = "") -> Run:
    return item if isinstance(item, Run) else Run.from_result(item, label=label)


def describe_title(title: str, *, controllers: Sequence[str] = (), plant: str | None = None) -> str:
    """``title`` with a second line naming the controller(s) and the plant model."""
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


def plot_response(
    runs: Sequence[tuple[str, Result]],
    *,
    title: str = "",
    fig: Any = None,
    plant: str | None = None,
    errors: bool = True,
    rotor_scale: str = "auto",
    error_scale: str = "symlog",
    note: str = "",
) -> Any:
    """Response figure (angles, tracking errors, rotor speeds) of one or more runs.

    Parameters
    ----------
    runs : sequence of (label, Result)
        One line per run in each panel; labels appear in the legend when there
        is more than one run. A :class:`~drrs.runio.Run` may stand for a Result.
    title : str
        Figure title; a second line names the controller(s) and ``plant``.
    fig : matplotlib Figure, optional
        Drawn into if given.
    plant : str, optional
        Name of the plant model (``"gimbal"``, ``"paper"``) for the title.
    errors : bool
        Draw the tracking-error panels ``r - y`` (where the command is known).
    rotor_scale : {"auto", "linear", "symlog", "log"}
        Axis of the rotor speeds; ``"auto"``: symlog when the traces span more
        than a decade (:func:`rotor_scale_for`).
    error_scale : {"symlog", "linear"}
        Axis of the errors; symlog (linear within 1e-3 rad) shows a steady
        error of a few hundredths beside the initial transient.
    note : str
        A line printed under the panels.

    Returns
    -------
    matplotlib Figure

    """
    rs = [(label, _as_run(res, label)) for label, res in runs]
    multi = len(rs) > 1
    with_errors = errors and any(r.r is not None for _, r in rs)
    nrows = 3 if with_errors else 2
    fig = (
        fig if fig is not None else _plt().figure(figsize=(10, 3.0 * nrows + (0.4 if note else 0)))
    )
    axes = np.asarray(fig.subplots(nrows, 2, sharex=True))
    _draw_angles(axes[0], rs, multi)
    specs = [(r"$\phi_v$ [rad]", "pitch"), (r"$\phi_h$ [rad]", "yaw")]
    if with_errors:
        _draw_errors(axes[1], rs, multi, error_scale)
        specs += [(r"$r_v - \phi_v$ [rad]", "pitch error"), (r"$r_h - \phi_h$ [rad]", "yaw error")]
    used = _draw_rotors(axes[-1], rs, multi, rotor_scale)
    tail = _scale_note(used)
    what = rs[0][1].omega_label if rs else "rotor speed"
    specs += [
        (_omega_label("a", used), f"{what} a{tail}"),
        (_omega_label("b", used), f"{what} b{tail}"),
    ]
    _finish(list(axes.ravel()), specs)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    if multi:
        axes[0, 0].text(
            0.99, 0.02, "dashed: command", transform=axes[0, 0].transAxes,
            ha="right", va="bottom", fontsize=8,
        )  # fmt: skip
    full = describe_title(title, controllers=[r.controller for _, r in rs], plant=plant)
    if full:
        fig.suptitle(full, fontsize=11)
    _note(fig, note)
    fig.tight_layout(rect=(0, 0.03 if note else 0, 1, 1))
    return fig


def _draw_estimates(axes: Sequence[Any], run: Run, *, legend: bool = True) -> None:
    assert run.theta_hat is not None
    for i, ax in enumerate(axes):
        ax.plot(run.t, run.theta_hat[:, i], label="estimate")
        if run.theta_true is not None:
            ax.axhline(run.theta_true[i], color="k", ls=":", lw=1, label="true")
        ax.set_ylabel(THETA_LABELS[i] + " " + THETA_UNITS[i], fontsize=8)
        ax.grid(True, alpha=0.3)
    if legend:
        axes[0].legend(loc="best", fontsize=8)


def plot_estimates(
    res: Result, *, title: str = "", fig: Any = None, plant: str | None = None
) -> Any:
    r"""Six panels of :math:`\hat\Theta_i(t)` with the true values dotted.

    ``plant`` names the plant model in the title.
    """
    run = _as_run(res)
    fig = fig if fig is not None else _plt().figure(figsize=(10, 7))
    axes = np.asarray(fig.subplots(3, 2, sharex=True)).ravel()
    _draw_estimates(list(axes), run)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    full = describe_title(title, controllers=[run.controller], plant=plant)
    if full:
        fig.suptitle(full, fontsize=11)
    fig.text(
        0.5, 0.005,
        r"$\Theta = [\Theta_1, \Theta_2]$: $\hat\Theta_1, \hat\Theta_2$ the inertia ratios, "
        r"$\hat\Theta_3, \ldots, \hat\Theta_6$ the input matrix $\Theta_2$ row by row",
        ha="center", va="bottom", fontsize=8,
    )  # fmt: skip
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def plot_run(
    run: Run | Result,
    *,
    title: str = "",
    plant: str | None = None,
    rotor_scale: str = "auto",
    error_scale: str = "symlog",
    fig: Any = None,
) -> Any:
    r"""Every panel of one run: angles, error, rates, rotor speeds, :math:`\hat\Theta_i`.

    The error panels need the reference (:attr:`Run.r`), the rate, rotor and
    estimate panels the columns that hold them; panels without data are left
    out. This is the figure of ``drrs plot``.
    """
    run = _as_run(run)
    groups: list[str] = ["angles"]
    if run.r is not None:
        groups.append("errors")
    if run.dphi is not None:
        groups.append("rates")
    if run.omega is not None:
        groups.append("rotors")
    if run.theta_hat is not None:
        groups.append("estimates")
    nrows = len(groups)
    fig = fig if fig is not None else _plt().figure(figsize=(11, 2.6 * nrows + 0.6))
    axes = np.asarray(fig.subplots(nrows, 2, sharex=True)).reshape(nrows, 2)
    rs = [(run.label, run)]
    specs: list[tuple[str, str]] = []
    flat: list[Any] = []
    for row, g in zip(axes, groups, strict=True):
        flat += list(row)
        if g == "angles":
            _draw_angles(row, rs, False)
            row[0].legend(loc="best", fontsize=8)
            meas = "measured " if run.kind == "recording" else ""
            specs += [(r"$\phi_v$ [rad]", f"{meas}pitch"), (r"$\phi_h$ [rad]", f"{meas}yaw")]
        elif g == "errors":
            _draw_errors(row, rs, False, error_scale)
            specs += [
                (r"$r_v - \phi_v$ [rad]", "pitch error"),
                (r"$r_h - \phi_h$ [rad]", "yaw error"),
            ]
        elif g == "rates":
            assert run.dphi is not None
            for k in range(2):
                row[k].plot(run.t, run.dphi[:, k], color="C2")
            est = "estimated " if run.kind == "recording" else ""
            specs += [
                (r"$\dot\phi_v$ [rad/s]", f"{est}pitch rate"),
                (r"$\dot\phi_h$ [rad/s]", f"{est}yaw rate"),
            ]
        elif g == "rotors":
            used = _draw_rotors(row, rs, False, rotor_scale)
            tail = _scale_note(used)
            specs += [
                (_omega_label("a", used), f"{run.omega_label} a{tail}"),
                (_omega_label("b", used), f"{run.omega_label} b{tail}"),
            ]
        else:
            assert run.theta_hat is not None
            for i in range(2):
                row[0].plot(run.t, run.theta_hat[:, i], color=f"C{i}", label=THETA_LABELS[i])
            for i in range(2, 6):
                row[1].plot(run.t, run.theta_hat[:, i], color=f"C{i}", label=THETA_LABELS[i])
            if run.theta_true is not None:
                for i in range(6):
                    row[0 if i < 2 else 1].axhline(run.theta_true[i], color=f"C{i}", ls=":", lw=1)
            for ax in row:
                ax.legend(loc="best", fontsize=7, ncol=2)
            specs += [
                (THETA_UNITS[0], r"estimates $\hat\Theta_1, \hat\Theta_2$ (inertia ratios)"),
                (r"[(rad/s$^2$)/(rad/s)$^2$]", r"estimates $\hat\Theta_3, \ldots, \hat\Theta_6$"),
            ]
    _finish(flat, specs)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    head = title or run.label
    if run.command and not title:
        head = f"{head}: {run.command}"
    full = describe_title(head, controllers=[run.controller], plant=plant or run.plant)
    if full:
        fig.suptitle(full, fontsize=11)
    fig.tight_layout()
    return fig


def plot_comparison(
    results: Mapping[str, Result],
    *,
    title: str = "",
    plant: str | None = None,
    rotor_scale: str = "auto",
    fig: Any = None,
) -> Any:
    r"""Several controllers on the same command: angles, errors, rotors, estimate error.

    Parameters
    ----------
    results : mapping of label to Result
        E.g. ``{"paper": ..., "robust": ..., "oracle": ...}``, runs of the same
        plant and command.
    title : str
        Figure title (default: the command); a second line names the
        controllers and ``plant``.
    plant : str, optional
        The plant model, for the title.
    rotor_scale : {"auto", "linear", "symlog", "log"}
        Axis of the rotor speeds.
    fig : matplotlib Figure, optional
        Drawn into if given.

    Returns
    -------
    matplotlib Figure
        Four rows of two panels; the last row is the relative error of the
        estimate, :math:`\|\hat\Theta_2 - \Theta_2\| / \|\Theta_2\|` (log axis;
        a controller that uses the true value draws none and says so).

    """
    rs = [(label, _as_run(res, label)) for label, res in results.items()]
    fig = fig if fig is not None else _plt().figure(figsize=(11, 11))
    axes = np.asarray(fig.subplots(4, 2))
    for row in axes[:3]:
        row[1].sharex(row[0])
    _draw_angles(axes[0], rs, True, shared_reference=True)
    _draw_errors(axes[1], rs, True, "symlog")
    used = _draw_rotors(axes[2], rs, True, rotor_scale)
    exact = []
    for idx, (label, run) in enumerate(rs):
        if run.theta_hat is None or run.theta_true is None:
            continue
        th2 = run.theta_true[2:]
        err = np.linalg.norm(run.theta_hat[:, 2:] - th2, axis=1) / np.linalg.norm(th2)
        th1 = run.theta_true[:2]
        err1 = np.linalg.norm(run.theta_hat[:, :2] - th1, axis=1) / max(np.linalg.norm(th1), 1e-12)
        if np.all(err == 0) and np.all(err1 == 0):
            exact.append(label)
            continue
        axes[3, 0].plot(run.t, np.where(err1 > 0, err1, np.nan), color=f"C{idx % 10}", label=label)
        axes[3, 1].plot(run.t, np.where(err > 0, err, np.nan), color=f"C{idx % 10}", label=label)
    for ax in axes[3]:
        if ax.lines:
            ax.set_yscale("log")
        if exact:
            ax.text(
                0.01, 0.03, f"exact (uses the true Theta): {', '.join(exact)}",
                transform=ax.transAxes, ha="left", va="bottom", fontsize=8,
                bbox={"fc": "white", "ec": "0.7", "alpha": 0.9},
            )  # fmt: skip
    tail = _scale_note(used)
    _finish(
        list(axes.ravel()),
        [
            (r"$\phi_v$ [rad]", "pitch (dashed: command)"),
            (r"$\phi_h$ [rad]", "yaw (dashed: command)"),
            (r"$r_v - \phi_v$ [rad]", "pitch error"),
            (r"$r_h - \phi_h$ [rad]", "yaw error"),
            (_omega_label("a", used), f"rotor speed a{tail}"),
            (_omega_label("b", used), f"rotor speed b{tail}"),
            (
                r"relative error [-]",
                r"estimate error $\hat\Theta_1, \hat\Theta_2$ (inertia ratios)",
            ),
            (
                r"relative error [-]",
                r"estimate error $\hat\Theta_3, \ldots, \hat\Theta_6$ (input matrix)",
            ),
        ],
    )
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes[2]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    head = title or (rs[0][1].command if rs else "")
    full = describe_title(head, controllers=[r.controller or label for label, r in rs], plant=plant)
    if full:
        fig.suptitle(full, fontsize=11)
    fig.tight_layout()
    return fig


def plot_plant_overlay(
    rows: Sequence[tuple[str, Result, Result]],
    *,
    title: str = "",
    fig: Any = None,
    controller: str | None = None,
) -> Any:
    """The same runs on the paper's model and on the physical gimbal, overlaid.

    Parameters
    ----------
    rows : sequence of (label, result on the paper's model, result on the gimbal)
        One row of panels per pair: ``phi_v`` and ``phi_h`` with the command
        dotted, and a third panel with the difference gimbal minus paper.
    title : str
        Figure title; a second line names the controller.
    fig : matplotlib Figure, optional
        Drawn into if given.
    controller : str, optional
        The controller to name in the title (default: the results').

    Returns
    -------
    matplotlib Figure

    """
    fig = fig if fig is not None else _plt().figure(figsize=(12, 3.2 * len(rows) + 0.6))
    axes = np.asarray(fig.subplots(len(rows), 3, sharex=True)).reshape(len(rows), 3)
    for i, (label, paper, gimbal) in enumerate(rows):
        for k, name in enumerate((r"$\phi_v$ [rad]", r"$\phi_h$ [rad]")):
            ax = axes[i, k]
            ax.plot(paper.t, paper.x[:, k], color="C0", label="paper's model")
            ax.plot(gimbal.t, gimbal.x[:, k], color="C3", ls="-.", label="gimbal (physical)")
            ax.plot(paper.t, paper.r[:, k], color="k", ls=":", lw=1, label="command")
            ax.set_ylabel(name)
            ax.set_title(f"{label}: {name.split(' ')[0]}", loc="left", fontsize=9)
            ax.grid(True, alpha=0.3)
        ax = axes[i, 2]
        n = min(paper.t.size, gimbal.t.size)
        for k, name in enumerate((r"$\phi_v$", r"$\phi_h$")):
            ax.plot(paper.t[:n], gimbal.x[:n, k] - paper.x[:n, k], color=f"C{k}", label=name)
        ax.set_ylabel("gimbal - paper [rad]")
        ax.set_title(f"{label}: difference", loc="left", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    names = [controller] if controller else [r[1].controller for r in rows]
    full = describe_title(title, controllers=names, plant="paper's model and gimbal")
    if full:
        fig.suptitle(full, fontsize=11)
    fig.tight_layout()
    return fig


def failure_reason(record: Mapping[str, Any]) -> str | None:
    """Why a Monte-Carlo run failed: ``nonfinite``, ``phi_v_limit``, ``error`` or None (success)."""
    if record.get("success"):
        return None
    status = str(record.get("status", ""))
    return status if status in ("nonfinite", "phi_v_limit") else "error"


def plant_failure_reason(runs: Sequence[Mapping[str, Any]]) -> str | None:
    """The reason of a plant's failure from its runs, the most severe first."""
    reasons = {failure_reason(r) for r in runs} - {None}
    for key in FAILURE_STYLES:
        if key in reasons:
            return key
    return None


def plot_montecarlo(
    report: Mapping[str, Any],
    *,
    title: str = "",
    plant: str | None = None,
    fig: Any = None,
) -> Any:
    """Plant success of a Monte-Carlo study over the ``(beta_a, beta_b)`` plane.

    The band ``|sin(beta_a - beta_b)| < 0.25``, which the study's distribution
    excludes (rotors nearly parallel: the allocation is close to singular), is
    shaded. Failed plants are marked by reason: the run diverged
    (``nonfinite``), reached the pitch limit (``phi_v_limit``), or ended with
    an error above the criterion; a plant with several failed runs shows the
    most severe. Infeasible plants (the oracle fails them too) have a marker
    of their own; the title gives the sample rate and effects of a rig study.

    Parameters
    ----------
    report : mapping
        The report of :func:`drrs.montecarlo.run_study`.
    title : str
        Figure title (default: controller, success rate with its 95 % interval, n).
    plant : str, optional
        The plant model, for the title (default the report's ``plant``, if any).
    fig : matplotlib Figure, optional
        Drawn into if given.

    """
    plant = plant or report.get("plant")
    runs = report["runs"]
    n = int(report["n"])
    ba = np.array([runs[2 * i]["plant"]["beta_a"] for i in range(n)])
    bb = np.array([runs[2 * i]["plant"]["beta_b"] for i in range(n)])
    ok = np.array(report["plant_success"], dtype=bool)
    reasons = [plant_failure_reason(runs[2 * i : 2 * i + 2]) for i in range(n)]
    infeasible = np.array(report.get("plant_infeasible") or [False] * n, dtype=bool)
    for i in np.flatnonzero(infeasible):
        reasons[i] = "infeasible"
    fig = fig if fig is not None else _plt().figure(figsize=(7.8, 5.6))
    ax = fig.subplots()
    g = np.linspace(-math.pi, math.pi, 361)
    ga, gb = np.meshgrid(g, g)
    band = (np.abs(np.sin(ga - gb)) < MIN_GEOMETRY_SINE).astype(float)
    ax.contourf(ga, gb, band, levels=[0.5, 1.5], colors=["0.85"])
    ax.plot(
        [],
        [],
        "s",
        color="0.85",
        ms=9,
        label=f"excluded: |sin(beta_a - beta_b)| < {MIN_GEOMETRY_SINE:g}",
    )
    ax.scatter(ba[ok], bb[ok], s=12, c="tab:green", label=f"success ({int(ok.sum())})", zorder=3)
    for key, (marker, color, text) in FAILURE_STYLES.items():
        sel = np.array([r == key for r in reasons], dtype=bool)
        if sel.any():
            hollow = marker == "o"
            ax.scatter(
                ba[sel], bb[sel], s=30, marker=marker, zorder=4,
                facecolors="none" if hollow else color, edgecolors=color,
                label=f"failed: {text} ({int(sel.sum())})",
            )  # fmt: skip
    if infeasible.any():
        ax.scatter(
            ba[infeasible], bb[infeasible], s=30, marker="s", zorder=4, facecolors="none",
            edgecolors="0.35", label=f"infeasible: the oracle fails too ({int(infeasible.sum())})",
        )  # fmt: skip
    ax.set_xlim(-math.pi, math.pi)
    ax.set_ylim(-math.pi, math.pi)
    ax.set_aspect("equal")
    ticks = [-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi]
    names = [r"$-\pi$", r"$-\pi/2$", "0", r"$\pi/2$", r"$\pi$"]
    ax.set_xticks(ticks, names)
    ax.set_yticks(ticks, names)
    ax.set_xlabel(r"$\beta_a$ [rad]")
    ax.set_ylabel(r"$\beta_b$ [rad]")
    ax.grid(True, alpha=0.2)
    lo, hi = report["ci95"]
    head = title or (
        f"Monte-Carlo: success {100 * report['success_rate']:.1f} % "
        f"(95 % CI {100 * lo:.1f}-{100 * hi:.1f} %), n = {n}"
    )
    if not title and infeasible.any():
        rf, cf = report.get("success_rate_feasible"), report.get("ci95_feasible")
        head += f"; {int(infeasible.sum())} infeasible"
        if rf is not None and cf is not None:
            head += f", {100 * rf:.1f} % of feasible ({100 * cf[0]:.1f}-{100 * cf[1]:.1f} %)"
    if not title and report.get("rate") is not None:
        eff = report.get("effects") or {}
        name = eff.get("preset") or ("custom effects" if eff.get("values") else "ideal")
        rig = f"{name} effects" + (" scaled per plant" if eff.get("scaling") else "")
        head += f"\nsampled at {float(report['rate']):g} Hz, {rig}"
    if not title and (report.get("initial") or {}).get("mode") == "random":
        head += (
            ", random initial state"
            if report.get("rate") is not None
            else ("\nrandom initial state")
        )
    fig.suptitle(
        describe_title(head, controllers=[str(report["controller"])], plant=plant), fontsize=10
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    fig.text(
        0.99, 0.01, "a plant succeeds when its step and harmonic runs both do",
        ha="right", va="bottom", fontsize=7, style="italic",
    )  # fmt: skip
    fig.tight_layout()
    return fig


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


# --- output paths --------------------------------------------------------------


def check_output(path: str | Path, suffixes: Sequence[str], what: str) -> Path:
    """Refuse an output path that is a folder or has an unknown suffix.

    Raises
    ------
    ConfigError
        If ``path`` is a folder, or its suffix is not one of ``suffixes``.

    """
    out = Path(path)
    if out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a folder; give a {what} file path")
    if out.suffix.lower() not in suffixes:
        raise ConfigError(
            f"--out {str(out)!r}: give a file ending in {', '.join(suffixes)} for the {what}"
        )
    return out
