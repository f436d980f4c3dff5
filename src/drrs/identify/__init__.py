"""Identify a rig's plant from a recording, and write it as a preset file.

::

    from drrs.identify import identify, identify_file
    from drrs.rig import read_recording

    ident = identify(read_recording("run.csv"))    # Theta, torques, lag, with intervals
    identify_file("run.csv", "rig.toml")            # the preset drrs simulate --preset-file reads

:mod:`drrs.identify.fit` fits the recording (``Theta``, the torques over
the inertias, the rotor lag and the input delay, each with a 95 %
interval); :mod:`drrs.identify.physical` turns the fit into the physical
parameters the simulator takes, by a stated convention (a recording does
not determine the inertias and rotor coefficients separately);
:mod:`drrs.presetfile` writes and reads the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drrs.errors import ConfigError
from drrs.identify.fit import Estimate, Identification, identify
from drrs.identify.physical import Physical, physical
from drrs.presetfile import preset_text, write_preset_file
from drrs.rig.recorder import read_recording
from drrs.version import __version__

__all__ = [
    "Estimate",
    "Identification",
    "IdentifiedPreset",
    "Physical",
    "identify",
    "identify_file",
    "physical",
    "preset_tables",
    "summary",
]


@dataclass(frozen=True)
class IdentifiedPreset:
    """What :func:`identify_file` fitted and wrote."""

    identification: Identification
    physical: Physical
    text: str


def _interval(e: Estimate) -> list[float]:
    return [e.value, e.low, e.high]


def preset_tables(
    ident: Identification, phys: Physical, *, source: str, delay_source: str
) -> dict[str, dict[str, Any]]:
    """The ``[identified]`` tables of a preset file: the fit, its intervals, the convention."""
    main: dict[str, Any] = {
        "source": source,
        "drrs_version": __version__,
        "samples": ident.samples,
        "rate": ident.rate,
        "interval": "95 %: +-1.96 standard errors of the Gauss-Newton linearization with a "
        "Newey-West covariance of the residuals",
        "convention": f"J2, ell and ktau/(kf ell) are those of {phys.base}; a recording "
        "determines Theta and the torques over the inertias only",
        "theta": [float(v) for v in ident.theta],
        "theta_low": [float(v) for v in ident.theta_low],
        "theta_high": [float(v) for v in ident.theta_high],
        "theta_params": [float(v) for v in phys.theta],
        "theta_params_chi2": phys.chi2,
        "rotor_lag": _interval(ident.rotor_lag),
        "input_delay": ident.input_delay,
        "input_delay_source": delay_source,
        "residual_rms": [float(v) for v in ident.residual_rms],
        "clipped_to_zero": list(phys.clipped),
        "notes": list(ident.notes),
    }
    return {
        "identified": main,
        "identified.pitch": {k: _interval(v) for k, v in ident.pitch.items()},
        "identified.yaw": {k: _interval(v) for k, v in ident.yaw.items()},
    }


def identify_file(
    recording: str | Path,
    out: str | Path,
    *,
    overwrite: bool = False,
    plant: str | None = None,
    input_delay: int | None = None,
    rotor_lag: float | None = None,
) -> IdentifiedPreset:
    """Identify ``recording`` and write the preset file ``out`` (atomically).

    ``input_delay`` defaults to the recording's (its metadata's effects),
    searched over 0 to 3 samples when it states none: in closed loop the
    search is not reliable (the lag absorbs a sample's delay). ``rotor_lag``
    is fitted unless given.

    Raises
    ------
    ConfigError
        If ``out`` exists (without ``overwrite``), or the recording cannot be
        identified (too short, a gap, a joint not excited).

    """
    out = Path(out)
    _check_out(out, overwrite)
    if out.exists() and out.resolve() == Path(recording).resolve():
        raise ConfigError(f"--out {str(out)!r} is the recording; give another file name")
    rec = read_recording(recording)
    delay_source = "given"
    if input_delay is None:
        eff = rec.meta.get("effects")
        known = eff.get("input_delay") if isinstance(eff, dict) else None
        if isinstance(known, int) and not isinstance(known, bool) and known >= 0:
            input_delay, delay_source = known, "recording"
        else:
            delay_source = "fitted"
    ident = identify(rec, plant=plant, input_delay=input_delay, rotor_lag=rotor_lag)
    phys = physical(ident, rec.meta)
    header = (
        f"A drrs preset identified from the recording {Path(recording).name} by drrs identify.\n"
        "Read it with: drrs simulate --preset-file FILE ...  (or drrs.read_preset_file).\n"
        "[params] reproduce the identified Theta by the convention in [identified]; the\n"
        "effects are the fitted torques, lag and delay, the others the recording's."
    )
    text = preset_text(
        phys.params,
        phys.effects,
        plant=ident.plant,
        header=header,
        tables=preset_tables(ident, phys, source=str(recording), delay_source=delay_source),
    )
    write_preset_file(out, text, overwrite=overwrite)
    return IdentifiedPreset(ident, phys, text)


def _check_out(out: Path, overwrite: bool) -> None:
    if out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a folder; give a file name (e.g. rig.toml)")
    if out.exists() and not overwrite:
        raise ConfigError(
            f"--out {str(out)!r} already exists; choose another name or pass --overwrite"
        )


def summary(ident: Identification) -> str:
    """One line per estimate: value and 95 % interval."""
    names = (("theta_v", "rho") if ident.plant == "gimbal" else ("Theta1[0]", "Theta1[1]")) + (
        "Theta2_11",
        "Theta2_12",
        "Theta2_21",
        "Theta2_22",
    )
    rows = [
        f"  {n:14s} {v: .6g}  [{lo: .6g}, {hi: .6g}]"
        for n, v, lo, hi in zip(names, ident.theta, ident.theta_low, ident.theta_high, strict=True)
    ]
    for table in (ident.pitch, ident.yaw):
        rows += [
            f"  {n:14s} {e.value: .6g}  [{e.low: .6g}, {e.high: .6g}]"
            for n, e in table.items()
            if n not in ("theta_v", "theta_h", "T11", "T12", "T21", "T22")
        ]
    lag = ident.rotor_lag
    rows.append(
        f"  {'rotor_lag':14s} {lag.value: .6g}  [{lag.low: .6g}, {lag.high: .6g}] s"
        if lag.std > 0
        else f"  {'rotor_lag':14s} {lag.value: .6g} s (given)"
    )
    rows.append(f"  {'input_delay':14s} {ident.input_delay} samples")
    return "\n".join(rows)
