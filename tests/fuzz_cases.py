"""Fuzzed cases of the command line and the API, each with the outcome it must give.

Every strategy draws a :class:`Case`: a command line (or an API call), the
files written into its folder first, and its oracle, written from the
documented rules (:mod:`drrs.verdict`, ``docs/commands.md``,
``docs/scenarios.md``):

* bad input (a malformed number, a malformed ``--command``, ``--set``,
  ``--x0`` or ``--effect``, a path that cannot be written, an unknown option,
  a hostile scenario file) exits 2 with ONE line on standard error naming what
  is wrong, and writes no file;
* a valid short run exits 0, 3, 4, 6 or 7 as its status says (the CSV's
  metadata: ``phi_v_limit`` is 3, ``nonfinite`` 4, a completed run 0 when it
  tracked, else 7; 6 when it missed a ``--require-*`` criterion), with its
  files complete (the CSV readable, its metadata strict JSON);
* a run started towards the pitch limit faster than any law can stop exits 3;
* nothing ever ends with a traceback (exit 1) or a hang, leaves a temporary
  file, writes outside its folder, or replaces an existing file that the
  command does not document it replaces (``run``, ``montecarlo`` and
  ``run-scenario`` replace only with ``--overwrite``).

:mod:`fuzz_strategies` draws the cases; :func:`judge` compares an
:class:`~fuzz_driver.Outcome` with its case and returns the problems found,
each with its category (:data:`CATEGORIES`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["CATEGORIES", "RAN", "Case", "judge"]

#: The kinds of problem :func:`judge` reports.
CATEGORIES = (
    "traceback",
    "hang",
    "wrong-exit",
    "stderr",
    "written-on-error",
    "outside",
    "overwrite",
    "leftover-tmp",
    "incomplete-output",
    "status-mismatch",
    "api-wrong-type",
    "api-accepted",
    "api-silent-nan",
)

#: Exit codes of a run that ended (its output files are complete).
RAN = frozenset({0, 3, 4, 5, 6, 7})


@dataclass
class Case:
    """One drawn case and the outcome it must give."""

    label: str
    argv: list[str] | None = None
    files: dict[str, bytes] = field(default_factory=dict)
    #: the exit codes allowed
    expect: frozenset[int] = frozenset({2})
    #: with exit code 2: the error line names one of these
    names: tuple[str, ...] = ()
    #: files complete after a run that ended: (path, kind), kind csv|record|figure|mc|json
    outputs: tuple[tuple[str, str], ...] = ()
    #: the exit code must follow the CSV metadata's status (simulate, run-scenario)
    status_exit: bool = False
    explore: bool = False
    criterion: bool = False
    #: existing files the case may replace (given --overwrite)
    may_change: tuple[str, ...] = ()
    api: dict[str, Any] | None = None
    #: "error": must raise a DrrsError with a message; "any": may return (finite) or raise one
    api_expect: str = ""


def _strict_json(text: str) -> Any:
    def bad(name: str) -> Any:
        raise ValueError(f"{name} in JSON")

    return json.loads(text, parse_constant=bad)


def _figure(path: Path) -> str | None:
    data = path.read_bytes()
    kind = path.suffix.lower()
    if len(data) < 100:
        return f"{path.name}: {len(data)} bytes"
    magic = {".png": b"\x89PNG\r\n\x1a\n", ".pdf": b"%PDF"}
    if kind in magic and not data.startswith(magic[kind]):
        return f"{path.name}: not a {kind} file"
    if kind == ".svg" and b"<svg" not in data[:2000]:
        return f"{path.name}: not an SVG file"
    if kind == ".pdf" and b"%%EOF" not in data[-64:]:
        return f"{path.name}: a PDF without its end"
    if kind == ".png" and not data.endswith(b"IEND\xaeB`\x82"):
        return f"{path.name}: a PNG without its end"
    return None


def _csv(path: Path) -> tuple[str | None, dict[str, Any] | None]:
    rows = path.read_text().splitlines()
    if not rows or not rows[0].startswith("t,phi_v,phi_h"):
        return f"{path.name}: no run CSV header", None
    width = len(rows[0].split(","))
    if len(rows) < 2:
        return f"{path.name}: no rows", None
    for i, row in enumerate(rows[1:], 2):
        cells = row.split(",")
        if len(cells) != width:
            return f"{path.name}: row {i} has {len(cells)} fields, not {width}", None
        try:
            [float(c) for c in cells]
        except ValueError:
            return f"{path.name}: row {i} is not numbers", None
    side = Path(f"{path}.json")
    if not side.is_file():
        return f"{path.name}: no metadata {side.name}", None
    try:
        meta = _strict_json(side.read_text())
    except ValueError as exc:
        return f"{side.name}: not strict JSON ({exc})", None
    if not isinstance(meta, dict) or "status" not in meta:
        return f"{side.name}: no status", None
    return None, meta


def _record(path: Path) -> str | None:
    from drrs.rig import read_recording

    try:
        rec = read_recording(path)
    except Exception as exc:
        return f"{path.name}: unreadable recording ({type(exc).__name__}: {exc})"
    if len(rec.column("k")) < 1:
        return f"{path.name}: no samples"
    if not rec.complete:
        return f"{path.name}: recording without its end mark"
    return None


def _study(path: Path) -> str | None:
    try:
        rep = _strict_json(path.read_text())
    except ValueError as exc:
        return f"{path.name}: not strict JSON ({exc})"
    if not isinstance(rep, dict) or not {"n", "successes", "success_rate"} <= set(rep):
        return f"{path.name}: not a study report"
    return None


def _expected_code(case: Case, meta: dict[str, Any]) -> set[int]:
    status = meta.get("status")
    if status == "phi_v_limit":
        return {3}
    if status == "nonfinite":
        return {4}
    if status != "ok":
        return set()
    if case.explore and not case.criterion:
        return {0}
    if case.criterion:
        return {0, 6}
    tracked = meta.get("tracked")
    if tracked is True:
        return {0}
    if tracked is False:
        return {0} if case.explore else {7}
    return {0, 7}


def judge(case: Case, out: Any) -> list[tuple[str, str]]:
    """The problems of ``out`` (a :class:`fuzz_driver.Outcome`) against ``case``'s oracle."""
    problems: list[tuple[str, str]] = []
    err = out.stderr
    if out.code is None:
        return [("hang", f"killed at the time limit after {out.seconds:.0f} s")]
    if "Traceback (most recent call last)" in err + out.stdout or out.code == 1:
        last = err.strip().splitlines()[-1:] or [""]
        problems.append(("traceback", f"exit {out.code}: {last[0][:200]}"))
    new = sorted(set(out.after) - set(out.before))
    changed = sorted(n for n in out.before if out.after.get(n) != out.before[n])
    temps = [n for n in new if Path(n).name.startswith(".") or n.endswith(".tmp")]
    temps += [n for n in new if ".drrs-probe" in n and n not in temps]
    if temps or out.leftover_tmp:
        problems.append(("leftover-tmp", ", ".join(temps + out.leftover_tmp)[:300]))
    if out.outside:
        problems.append(("outside", ", ".join(out.outside)[:300]))
    replaced = [n for n in changed if n not in case.may_change]
    if replaced:
        problems.append(("overwrite", ", ".join(replaced)[:300]))
    if case.api is not None:
        return problems + _judge_api(case, out)
    if out.code not in case.expect:
        problems.append(("wrong-exit", f"exit {out.code}, expected {sorted(case.expect)}"))
    if out.code == 2:
        lines = err.strip().splitlines()
        if len(lines) != 1:
            problems.append(("stderr", f"{len(lines)} lines on stderr: {err[-300:]!r}"))
        elif case.names and not any(n.lower() in lines[0].lower() for n in case.names):
            problems.append(("stderr", f"does not name {case.names}: {lines[0][:200]!r}"))
        written = [n for n in new if n not in temps]
        if written or (changed and not replaced):
            problems.append(("written-on-error", ", ".join(written + changed)[:300]))
    if out.code in RAN:
        for name, kind in case.outputs:
            path = out.work / name
            if not path.is_file():
                problems.append(("incomplete-output", f"{name} missing after exit {out.code}"))
                continue
            why: str | None
            if kind == "csv":
                why, meta = _csv(path)
                if why is None and meta is not None and case.status_exit:
                    want = _expected_code(case, meta)
                    if out.code not in want:
                        problems.append(
                            ("status-mismatch",
                             f"exit {out.code} for status {meta.get('status')!r}, tracked "
                             f"{meta.get('tracked')!r}: expected {sorted(want)}")
                        )  # fmt: skip
            elif kind == "record":
                why = _record(path)
            elif kind == "figure":
                why = _figure(path)
            elif kind == "mc":
                why = _study(path) or _figure(path.with_suffix(".png"))
            else:
                why = _study(path)
            if why:
                problems.append(("incomplete-output", why))
    return problems


def _judge_api(case: Case, out: Any) -> list[tuple[str, str]]:
    ans = out.answer
    if out.code != 0 or ans is None:
        return [("traceback", f"the call's process ended with {out.code}: {out.stderr[-200:]!r}")]
    if ans["outcome"] == "raised":
        if not ans["drrs_error"]:
            return [("api-wrong-type", f"{ans['type']}: {ans['message'][:200]}")]
        if not ans["message"].strip():
            return [("api-wrong-type", f"{ans['type']} without a message")]
        return []
    if case.api_expect == "error":
        return [("api-accepted", f"returned (status {ans.get('status')!r}) for hostile input")]
    if not ans["finite"]:
        return [("api-silent-nan", f"returned a non-finite value (status {ans.get('status')!r})")]
    return []
