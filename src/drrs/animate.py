r"""Animation of a run: the arm in 3D with its rotors and thrusts, beside the angle traces.

Geometry (the frames of :mod:`drrs.model`): the inertial frame ``A`` has
``k_A`` vertical; the arm frame ``C`` is ``A`` yawed by ``phi_h`` about
``k_A``, then pitched by ``phi_v`` about ``j_C``::

    [i_C j_C k_C] = R_z(phi_h) R_y(phi_v)

so that ``i_B = cos(phi_v) i_C + sin(phi_v) k_C`` as in the model. Rotor
``a`` sits at ``-ell i_C``, rotor ``b`` at ``+ell i_C``; rotor ``j`` thrusts
along its axis ``cos(beta_j) k_C - sin(beta_j) j_C`` with the force
``kf w_j |w_j|``, drawn as an arrow of length proportional to ``w_j |w_j|``
(the run's largest ``w^2`` draws ``0.8 ell``).

``drrs animate RUN --out FILE.gif|mp4`` writes a GIF through Pillow
(matplotlib's :class:`~matplotlib.animation.PillowWriter`) or an MP4 through
the ffmpeg of the ``imageio-ffmpeg`` package (extra ``video``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drrs.atomic import atomic_write
from drrs.errors import ConfigError
from drrs.params import PlantParams, preset, with_overrides
from drrs.plots.style import _plt, drawable_text
from drrs.runio import Run

FloatArray = NDArray[np.float64]

#: Size of the animation's figure [in]; at the default 80 dpi, 720 x 360 pixels.
FIGSIZE = (9.0, 4.5)
DEFAULT_FPS = 20
DEFAULT_DPI = 80
#: Most frames an animation may have (a 60 s run in real time at 20 fps is 1200).
MAX_FRAMES = 5000
FORMATS = (".gif", ".mp4")


def arm_frame(phi_v: float, phi_h: float) -> FloatArray:
    """The arm's axes ``[i_C, j_C, k_C]`` in the inertial frame, as columns (3, 3)."""
    cv, sv = math.cos(phi_v), math.sin(phi_v)
    ch, sh = math.cos(phi_h), math.sin(phi_h)
    rz = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cv, 0.0, sv], [0.0, 1.0, 0.0], [-sv, 0.0, cv]])
    return rz @ ry


def rotor_axis(frame: FloatArray, beta: float) -> FloatArray:
    """Thrust direction ``cos(beta) k_C - sin(beta) j_C`` (3,) of a rotor tilted by ``beta``."""
    return math.cos(beta) * frame[:, 2] - math.sin(beta) * frame[:, 1]


@dataclass(frozen=True)
class ArmPose:
    """Where the arm's parts are at one instant (inertial coordinates [m]).

    Attributes
    ----------
    rotor : (2, 3) centres of rotors a and b
    axis : (2, 3) unit thrust directions of rotors a and b
    thrust : (2, 3) thrust arrows (direction times signed, scaled ``w |w|``)

    """

    rotor: FloatArray
    axis: FloatArray
    thrust: FloatArray


def arm_pose(
    phi_v: float,
    phi_h: float,
    omega: Sequence[float] | FloatArray,
    params: PlantParams,
    *,
    omega_scale: float,
) -> ArmPose:
    """The rotor positions, axes and thrust arrows for angles and rotor speeds.

    ``omega_scale``: the rotor speed [rad/s] whose thrust draws an arrow
    ``0.8 ell`` long.
    """
    f = arm_frame(phi_v, phi_h)
    ell = params.ell
    rotor = np.array([-ell * f[:, 0], ell * f[:, 0]])
    axis = np.array([rotor_axis(f, params.beta_a), rotor_axis(f, params.beta_b)])
    w = np.asarray(omega, dtype=float)
    scale = 0.8 * ell / (omega_scale**2) if omega_scale > 0 else 0.0
    thrust = axis * (w * np.abs(w) * scale)[:, None]
    return ArmPose(rotor=rotor, axis=axis, thrust=thrust)


def frame_times(
    t: FloatArray, *, fps: float, duration: float | None, stride: int | None
) -> FloatArray:
    """Times of the run shown by the frames.

    ``stride``: every ``stride``-th row of the run. Otherwise ``fps * duration``
    frames evenly over the run (``duration`` default: the run's length, real
    time), at least two.

    Raises
    ------
    ConfigError
        For a non-positive ``fps``, ``duration`` or ``stride``, both of
        ``duration`` and ``stride``, or more than :data:`MAX_FRAMES` frames.

    """
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps {fps} must be a positive number of frames per second")
    if duration is not None and stride is not None:
        raise ConfigError("give --duration or --stride, not both")
    if stride is not None:
        if stride < 1:
            raise ConfigError(f"--stride {stride} must be a positive number of rows")
        times = t[::stride]
        if times[-1] != t[-1]:
            times = np.append(times, t[-1])
    else:
        length = float(t[-1] - t[0])
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise ConfigError(f"--duration {duration} must be a positive number of seconds")
        span = length if duration is None else duration
        n = max(2, round(span * fps) + 1)
        if n > MAX_FRAMES:
            raise ConfigError(
                f"{n} frames ({span:g} s at {fps:g} fps) exceed {MAX_FRAMES}; "
                "give a shorter --duration, a lower --fps or a --stride"
            )
        times = np.linspace(t[0], t[-1], n)
    if times.size > MAX_FRAMES:
        raise ConfigError(f"{times.size} frames exceed {MAX_FRAMES}; give a larger --stride")
    return times


def _interp(t: FloatArray, tf: FloatArray, a: FloatArray | None) -> FloatArray | None:
    if a is None:
        return None
    return np.column_stack([np.interp(tf, t, a[:, k]) for k in range(a.shape[1])])


def _circle(center: FloatArray, normal: FloatArray, radius: float, n: int = 24) -> FloatArray:
    """Points (n + 1, 3) of a circle of ``radius`` about ``center``, perpendicular to ``normal``."""
    u = np.cross(normal, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(normal, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    s = np.linspace(0.0, 2 * math.pi, n + 1)
    return center + radius * (np.outer(np.cos(s), u) + np.outer(np.sin(s), v))


class ArmAnimation:
    """The figure of an animation and a function drawing frame ``i``.

    Parameters
    ----------
    run : Run
        The trajectory (angles; rotor speeds for the thrusts; the reference if known).
    params : PlantParams
        Geometry of the drawing: ``beta_a``, ``beta_b``, ``ell``.
    times : (m,)
        Run times of the frames.
    title : str
        Figure title.
    dpi : int
        Resolution; the figure is :data:`FIGSIZE` inches.

    """

    def __init__(
        self,
        run: Run,
        params: PlantParams,
        times: FloatArray,
        *,
        title: str = "",
        dpi: int = DEFAULT_DPI,
    ) -> None:
        plt = _plt()
        self.run, self.params, self.times = run, params, times
        self.phi = _interp(run.t, times, run.phi)
        self.omega = _interp(run.t, times, run.omega)
        self.omega_scale = float(np.max(np.abs(run.omega))) if run.omega is not None else 0.0
        self.fig = fig = plt.figure(figsize=FIGSIZE, dpi=dpi)
        gs = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0), left=0.0, right=0.97, wspace=0.12)
        self.ax3 = ax = fig.add_subplot(gs[:, 0], projection="3d")
        ell = params.ell
        lim = 1.15 * ell
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [m]", fontsize=7, labelpad=-8)
        ax.set_ylabel("y [m]", fontsize=7, labelpad=-8)
        ax.set_zlabel("z [m]", fontsize=7, labelpad=-8)
        ax.tick_params(labelsize=6, pad=-3)
        ax.view_init(elev=22, azim=-60)
        ring = _circle(np.array([0.0, 0.0, -lim]), np.array([0.0, 0.0, 1.0]), ell, 60)
        ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="0.8", lw=0.8)
        ax.plot([0, 0], [0, 0], [-lim, 0], color="0.4", lw=3)  # the post
        ax.scatter([0], [0], [0], color="k", s=12)  # the ball joint
        (self.arm,) = ax.plot([], [], [], color="0.2", lw=3)
        (self.shadow,) = ax.plot([], [], [], color="0.75", lw=2)
        self.disks = [ax.plot([], [], [], color=c, lw=1.5)[0] for c in ("C0", "C3")]
        self.labels = [
            ax.text(0, 0, 0, name, fontsize=8, color=c) for name, c in (("a", "C0"), ("b", "C3"))
        ]
        self.arrows: list[Any] = []
        self.clock = ax.text2D(0.02, 0.95, "", transform=ax.transAxes, fontsize=9)
        self.trace_axes = [fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])]
        self.cursors = []
        self.dots = []
        for k, (axk, name) in enumerate(
            zip(self.trace_axes, (r"$\phi_v$ [rad]", r"$\phi_h$ [rad]"), strict=True)
        ):
            axk.plot(run.t, run.phi[:, k], color="C0", lw=1.2, label="response")
            if run.r is not None:
                axk.plot(run.t, run.r[:, k], color="k", ls="--", lw=1, label="command")
            axk.set_ylabel(name, fontsize=9)
            axk.tick_params(labelsize=7)
            axk.grid(True, alpha=0.3)
            self.cursors.append(axk.axvline(times[0], color="0.5", lw=0.8))
            (dot,) = axk.plot([], [], "o", color="C0", ms=4)
            self.dots.append(dot)
        self.trace_axes[1].set_xlabel("t [s]", fontsize=8)
        self.trace_axes[1].sharex(self.trace_axes[0])
        self.trace_axes[0].tick_params(labelbottom=False)
        self.trace_axes[0].legend(loc="best", fontsize=7)
        if title:
            fig.suptitle(drawable_text(title), fontsize=10)
        self.draw(0)

    def draw(self, i: int) -> None:
        """Draw frame ``i``."""
        assert self.phi is not None
        pv, ph = float(self.phi[i, 0]), float(self.phi[i, 1])
        om = self.omega[i] if self.omega is not None else np.zeros(2)
        pose = arm_pose(pv, ph, om, self.params, omega_scale=self.omega_scale)
        a, b = pose.rotor
        self.arm.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
        z0 = -1.15 * self.params.ell
        self.shadow.set_data_3d([a[0], b[0]], [a[1], b[1]], [z0, z0])
        for j in range(2):
            ring = _circle(pose.rotor[j], pose.axis[j], 0.22 * self.params.ell)
            self.disks[j].set_data_3d(ring[:, 0], ring[:, 1], ring[:, 2])
            p = pose.rotor[j] * 1.12
            self.labels[j].set_position_3d((p[0], p[1], p[2]))
        for arrow in self.arrows:
            arrow.remove()
        self.arrows = []
        if self.omega is not None:
            for j, color in enumerate(("C0", "C3")):
                c, d = pose.rotor[j], pose.thrust[j]
                if np.linalg.norm(d) > 1e-9 * self.params.ell:
                    self.arrows.append(
                        self.ax3.quiver(
                            c[0],
                            c[1],
                            c[2],
                            d[0],
                            d[1],
                            d[2],
                            color=color,
                            arrow_length_ratio=0.25,
                            lw=1.8,
                        )
                    )
        t = float(self.times[i])
        self.clock.set_text(f"t = {t:6.2f} s")
        for k in range(2):
            self.cursors[k].set_xdata([t, t])
            self.dots[k].set_data([t], [self.phi[i, k]])

    def close(self) -> None:
        """Close the figure."""
        _plt().close(self.fig)


def _writer(suffix: str, fps: int) -> Any:
    from matplotlib import animation, rcParams

    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    import importlib

    try:
        imageio_ffmpeg = importlib.import_module("imageio_ffmpeg")
    except ImportError:
        raise ConfigError(
            "MP4 output needs the imageio-ffmpeg package (pip install 'drrs[video]'); "
            "or write a .gif"
        ) from None
    rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def animate_run(
    run: Run,
    params: PlantParams,
    out: str | Path,
    *,
    fps: int = DEFAULT_FPS,
    duration: float | None = None,
    stride: int | None = None,
    dpi: int = DEFAULT_DPI,
    title: str = "",
) -> int:
    """Write the animation of ``run`` to ``out`` (``.gif`` or ``.mp4``); return the frame count.

    Parameters
    ----------
    run : Run
        The trajectory (see :func:`drrs.runio.read_run` and :meth:`Run.from_result`).
    params : PlantParams
        The geometry drawn (``beta_a``, ``beta_b``, ``ell``).
    out : path
        Output file; written whole or not at all.
    fps : int
        Frames per second of the animation.
    duration : float, optional
        Length of the animation [s]; default the run's length (real time).
    stride : int, optional
        Instead of ``duration``: one frame every ``stride`` rows of the run.
    dpi : int
        Resolution: the frames are ``9 dpi x 4.5 dpi`` pixels.
    title : str
        Figure title.

    Raises
    ------
    ConfigError
        For a bad output suffix or option, or MP4 without imageio-ffmpeg.

    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError(f"--out {str(out)!r}: give a file ending in .gif or .mp4")
    if not (10 <= dpi <= 400):
        raise ConfigError(f"--dpi {dpi} must lie in 10..400")
    times = frame_times(run.t, fps=fps, duration=duration, stride=stride)
    writer = _writer(suffix, fps)
    anim = ArmAnimation(run, params, times, title=title, dpi=dpi)

    def write(tmp: str) -> None:
        with writer.saving(anim.fig, tmp, dpi):
            for i in range(times.size):
                anim.draw(i)
                writer.grab_frame()

    try:
        atomic_write(out, write, suffix=out.suffix)
    finally:
        anim.close()
    return int(times.size)


# --- the plant drawn -----------------------------------------------------------


def geometry_for(run: Run, preset_name: str | None, sets: dict[str, float]) -> PlantParams:
    """The plant drawn: ``preset_name`` (default the recording's preset, else ``paper``).

    The recording's ``--set`` overrides apply under the preset it names, then ``sets``.
    A run made from a preset file (its preset ``"file:..."``) is drawn with the
    parameters it recorded.
    """
    meta_preset = run.meta.get("preset")
    meta_params = run.meta.get("params")
    if (
        preset_name is None
        and isinstance(meta_preset, str)
        and meta_preset.startswith("file:")
        and isinstance(meta_params, dict)
    ):
        return with_overrides(
            PlantParams(**{str(k): float(v) for k, v in meta_params.items()}), sets
        )
    name = preset_name or (meta_preset if isinstance(meta_preset, str) else "paper")
    overrides: dict[str, float] = {}
    meta_sets = run.meta.get("sets")
    if preset_name is None and isinstance(meta_sets, dict):
        overrides.update({str(k): float(v) for k, v in meta_sets.items()})
    overrides.update(sets)
    return with_overrides(preset(name), overrides)
