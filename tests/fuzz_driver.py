"""Each fuzzed case in a process of its own, with a time limit, and what it left behind.

A driver interpreter imports drrs and loads its compiled kernels once, then
forks one child per case: the child runs ``drrs.cli.main(argv)`` (or one
call of the API) in a folder of its own, with its own ``HOME`` and
``TMPDIR``, and is killed at the time limit. A case thus costs milliseconds
rather than the second an interpreter takes to start, and a hang, a crash or
a file left anywhere is seen as the case's own.

Used by ``tests/test_fuzz_cli.py`` and ``benchmarks/campaign.py``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import drrs

SRC = str(Path(drrs.__file__).parents[1])
TIME_LIMIT = 60.0

DRIVER = textwrap.dedent(
    """
    import io, json, math, os, signal, sys, tempfile, time, traceback
    import numpy as np
    import drrs, drrs.cli, drrs.plots
    from drrs.effects import preset_effects
    from drrs.sampled import simulate_sampled
    sys.path.insert(0, sys.argv[1])
    import fuzz_api
    # load every compiled kernel once; the forked runs inherit them
    for c in drrs.controller_names():
        p = drrs.preset("quanser_aero2" if c == "pid" else "paper")
        for cmd in (drrs.Step([0.3, 0.5]), drrs.Harmonic()):
            drrs.simulate(p, controller=c, command=cmd, duration=0.02)
        simulate_sampled(p, controller=c, command=drrs.Step([0.3, 1.0]), duration=0.02,
                         rate=500.0, effects=preset_effects("quanser_aero2"))
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                os.setpgid(0, 0)  # the case and any worker it starts: killed together
                os.chdir(req["cwd"])
                os.environ["HOME"] = req["home"]
                os.environ["TMPDIR"] = req["tmp"]
                tempfile.tempdir = None
                for fd, name in ((1, req["stdout"]), (2, req["stderr"])):
                    f = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                    os.dup2(f, fd)
                    os.close(f)
                if req.get("api") is not None:
                    answer = fuzz_api.call(req["api"])
                    with open(req["answer"], "w") as fh:
                        json.dump(answer, fh)
                    code = 0
                else:
                    code = drrs.cli.main(req["argv"])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            except BaseException:
                traceback.print_exc()
                code = 1
            finally:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                finally:
                    os._exit(code if isinstance(code, int) and 0 <= code < 256 else 1)
        deadline = time.monotonic() + req["limit"]
        status = None
        while True:
            done, st = os.waitpid(pid, os.WNOHANG)
            if done:
                status = os.waitstatus_to_exitcode(st)
                try:
                    os.killpg(pid, signal.SIGKILL)  # a worker the case left running
                except (ProcessLookupError, PermissionError):
                    pass
                break
            if time.monotonic() > deadline:
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.002)
        print(json.dumps({"code": status}), flush=True)
    """
)


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative path) with the SHA-256 of its bytes."""
    out: dict[str, str] = {}
    if not folder.exists():
        return out
    for p in sorted(folder.rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_symlink():
            out[str(p.relative_to(folder))] = "symlink:" + os.readlink(p)
    return out


@dataclass
class Outcome:
    """What one case did: exit code (None: killed at the time limit), output, files."""

    code: int | None
    stdout: str
    stderr: str
    work: Path
    before: dict[str, str]
    after: dict[str, str]
    outside: list[str]
    leftover_tmp: list[str]
    seconds: float
    answer: dict[str, Any] | None = field(default=None)


class Driver:
    """A warmed interpreter that forks one child per case."""

    def __init__(self, base: Path, limit: float = TIME_LIMIT) -> None:
        self.base = base
        self.limit = limit
        base.mkdir(parents=True, exist_ok=True)
        mpl = base / "mplconfig"
        mpl.mkdir(exist_ok=True)
        env = dict(os.environ, PYTHONPATH=SRC, MPLBACKEND="Agg", MPLCONFIGDIR=str(mpl))
        self.proc = subprocess.Popen(
            [sys.executable, "-c", DRIVER, str(Path(__file__).parent)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            text=True,
        )
        assert self.proc.stdin is not None
        assert self.proc.stdout is not None
        ready = self.proc.stdout.readline()
        if not ready:
            raise RuntimeError("the fuzz driver did not start")
        assert json.loads(ready) == {"ready": True}
        self.n = 0

    def run(
        self,
        argv: list[str] | None,
        files: dict[str, bytes],
        *,
        api: dict[str, Any] | None = None,
    ) -> Outcome:
        """Run one case in a fresh folder; ``files`` are written into it first."""
        assert self.proc.stdin is not None
        assert self.proc.stdout is not None
        self.n += 1
        case = self.base / f"case{self.n}"
        work, home, tmp, logs = (case / d for d in ("work", "home", "tmp", "logs"))
        for d in (work, home, tmp, logs):
            d.mkdir(parents=True)
        for name, content in files.items():
            path = work / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        before = snapshot(work)
        (logs / "case.json").write_text(json.dumps({"argv": argv, "api": api}, default=str))
        req = {
            "argv": argv,
            "api": api,
            "cwd": str(work),
            "home": str(home),
            "tmp": str(tmp),
            "stdout": str(logs / "out"),
            "stderr": str(logs / "err"),
            "answer": str(logs / "answer.json"),
            "limit": self.limit,
        }
        t0 = time.monotonic()
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("the fuzz driver died")
        code = json.loads(line)["code"]
        seconds = time.monotonic() - t0

        def read(p: Path) -> str:
            return p.read_text(encoding="utf-8", errors="replace") if p.exists() else ""

        answer = None
        if api is not None and (logs / "answer.json").exists():
            try:
                answer = json.loads((logs / "answer.json").read_text())
            except ValueError:
                answer = None
        outside = [f"home/{n}" for n in snapshot(home)]
        outside += [str(p.relative_to(case)) for p in case.iterdir() if p.name not in
                    ("work", "home", "tmp", "logs")]  # fmt: skip
        outside += [f"../{p.name}" for p in self.base.iterdir()
                    if p.name != "mplconfig" and not p.name.startswith("case")]  # fmt: skip
        out = Outcome(
            code=code,
            stdout=read(logs / "out"),
            stderr=read(logs / "err"),
            work=work,
            before=before,
            after=snapshot(work),
            outside=outside,
            leftover_tmp=list(snapshot(tmp)),
            seconds=seconds,
            answer=answer,
        )
        return out

    def discard(self, out: Outcome) -> None:
        """Remove the folder of a case judged already."""
        shutil.rmtree(out.work.parent, ignore_errors=True)

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def make_inputs(driver: Driver) -> dict[str, bytes]:
    """The files every case starts with: a command CSV, a run's CSV, a recording."""
    cmd = b"t,r_v,r_h\n0,0,0\n0.5,0.2,-0.3\n2,0.2,-0.3\n"
    out = driver.run(["simulate", "--duration", "0.3", "--out", "run.csv", "--quiet"], {})
    assert out.code in (0, 7), out.stderr
    run = (out.work / "run.csv").read_bytes(), (out.work / "run.csv.json").read_bytes()
    rec = driver.run(
        ["run", "--explore", "--preset", "quanser_aero2", "--controller", "oracle", "--command",
         "step:0.3,1.0", "--rate", "100", "--duration", "0.3", "--max-lateness", "10",
         "--record", "rec.csv"],
        {},
    )  # fmt: skip
    assert rec.code == 0, rec.stderr
    return {"cmd.csv": cmd, "run.csv": run[0], "run.csv.json": run[1],
            "rec.csv": (rec.work / "rec.csv").read_bytes()}  # fmt: skip
