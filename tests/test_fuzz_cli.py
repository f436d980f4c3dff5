"""A fuzzed command line: every outcome is a documented exit code, without a traceback.

Argument lists are drawn from the command line's grammar (subcommands, their
options, valid values) mixed with hostile strings, and each is run as its own
process with a time limit. Every outcome must be one of the documented exit
codes, with no traceback, a one-line error for exit code 2, and no partial or
temporary file left behind.

The processes are forked from one interpreter that has imported drrs and
loaded its compiled kernels once, so an example costs milliseconds rather
than the second an interpreter takes to start; each still runs ``drrs``'s
``main`` in a process of its own, in a folder of its own, killed at the time
limit.

``DRRS_FUZZ_EXAMPLES`` sets the number of examples (default 40);
``DRRS_FUZZ_SEED`` draws a different (random) sequence of examples instead of
the suite's fixed one.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import drrs
from drrs.verdict import EXIT_CODES

SRC = str(Path(drrs.__file__).parents[1])
EXAMPLES = int(os.environ.get("DRRS_FUZZ_EXAMPLES", "40"))
SEED = os.environ.get("DRRS_FUZZ_SEED")
TIME_LIMIT = 60.0
DOCUMENTED = set(EXIT_CODES)

DRIVER = textwrap.dedent(
    """
    import io, json, os, signal, sys, time, traceback
    import drrs, drrs.cli
    from drrs.effects import preset_effects
    from drrs.sampled import simulate_sampled
    # load every compiled kernel once; the forked runs inherit them
    for c in ("paper", "oracle", "robust"):
        drrs.simulate(drrs.preset("paper"), controller=c, command=drrs.Step(), duration=0.02)
        drrs.simulate(drrs.preset("paper"), controller=c, command=drrs.Harmonic(),
                      duration=0.02)
        simulate_sampled(drrs.preset("quanser_aero2"), controller=c,
                         command=drrs.Step([0.3, 1.0]), duration=0.02, rate=500.0,
                         effects=preset_effects("quanser_aero2"))
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                os.chdir(req["cwd"])
                for fd, name in ((1, req["stdout"]), (2, req["stderr"])):
                    f = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                    os.dup2(f, fd)
                    os.close(f)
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
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.002)
        print(json.dumps({"code": status}), flush=True)
    """
)


class Runner:
    def __init__(self, base: Path) -> None:
        self.base = base
        env = dict(os.environ, PYTHONPATH=SRC, MPLBACKEND="Agg")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", DRIVER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            text=True,
        )
        assert json.loads(self.proc.stdout.readline()) == {"ready": True}
        self.n = 0
        self.codes: dict[object, int] = {}

    def run(self, argv, inputs):
        self.n += 1
        cwd = self.base / f"ex{self.n}"
        cwd.mkdir()
        for name, path in inputs.items():
            shutil.copy(path, cwd / name)
        logs = self.base / f"log{self.n}"
        logs.mkdir()
        (logs / "argv").write_text(json.dumps(argv))
        req = {
            "argv": argv,
            "cwd": str(cwd),
            "stdout": str(logs / "out"),
            "stderr": str(logs / "err"),
            "limit": TIME_LIMIT,
        }
        t0 = time.monotonic()
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        code = json.loads(self.proc.stdout.readline())["code"]
        (logs / "seconds").write_text(f"{time.monotonic() - t0:.3f}\n")
        self.codes[code] = self.codes.get(code, 0) + 1
        read = lambda p: p.read_text(encoding="utf-8", errors="replace")  # noqa: E731
        return code, read(logs / "out"), read(logs / "err"), cwd

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=30)
        self.proc.stdout.close()


@pytest.fixture(scope="module")
def runner(tmp_path_factory):
    base = tmp_path_factory.mktemp("fuzz")
    r = Runner(base)
    # inputs every example may refer to: a command CSV and a recording
    inputs = base / "inputs"
    inputs.mkdir()
    (inputs / "cmd.csv").write_text("t,r_v,r_h\n0,0,0\n0.5,0.2,-0.3\n2,0.2,-0.3\n")
    code, _, err, cwd = r.run(
        ["run", "--explore", "--preset", "quanser_aero2", "--controller", "oracle", "--command",
         "step:0.3,1.0", "--rate", "100", "--duration", "0.3", "--record", "rec.csv"],
        {},
    )  # fmt: skip
    assert code == 0, err
    shutil.copy(cwd / "rec.csv", inputs / "rec.csv")
    r.inputs = {"cmd.csv": inputs / "cmd.csv", "rec.csv": inputs / "rec.csv"}
    yield r
    r.close()
    print(f"\nfuzzed command lines: {r.n - 1}, exit codes {dict(sorted(r.codes.items()))}")


# --- the grammar -----------------------------------------------------------------------

HOSTILE = [
    "", " ", "-", "--", "nan", "-nan", "inf", "-inf", "1e999", "-1e999", "1e-999", "0", "-0",
    "1e308", "-1", "9**9**9**9", "(" * 1000, ")" * 3, "__import__('os').system('touch pwned')",
    "pi", "-pi/0", "1/0", "2*(3", "0x10", "1_0", "\uff11", "\u00e9", "\udcff", "\n", "a\tb",
    "%s%n%x", "{}", "'", '"', "\\", "a" * 5000, "-h", "--help", "--version", "=", ",", ";", ":",
    "step:", "step:nan,0", "step:1e999,0", "step:pi/2,0", "harmonic:0,0", "harmonic:1e308,1",
    "harmonic:0.1,-1", "csv:", "csv:/dev/zero", "csv:/etc/passwd", "csv:missing.csv",
    "csv:rec.csv", "csv:.", "steps:0:0,0;1e308:0,0", "steps:0:0,0;0:1,1", "steps:;;;",
    "steps:0:0,0;1:1.5,0", "J1=9**9", "kf=", "=1", "rotor_lag=-1", "input_delay=1e9",
    "noise_std=nan", "encoder_counts=0.5", "tcp://", "tcp://127.0.0.1:1", "http://x:8787",
    "local", "none", "999999999999999999999999", "-999999999999",
]  # fmt: skip
hostile = st.one_of(st.sampled_from(HOSTILE), st.text(max_size=12).filter(lambda s: "\0" not in s))


def floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False).map(lambda v: f"{v:.6g}")


def value(valid):
    return st.one_of(valid, valid, valid, hostile)


OUT_NAMES = ["o.csv", "sub/dir/o.csv", "o", "o.json", "", " ", ".", "..", "sub/", "ü é.csv",
             "x" * 300 + ".csv", "/dev/null", "rec.csv", "cmd.csv", "-o.csv"]  # fmt: skip
out_name = st.one_of(
    st.sampled_from(OUT_NAMES),
    st.text("abcxyz._-", min_size=1, max_size=10).filter(lambda s: s not in (".", "..")),
)
COMMANDS = st.sampled_from(
    ["step:0.3,1.0", "step:pi/4,-pi/3", "step:-0.2,0", "harmonic", "harmonic:0.3,0.5",
     "steps:0:0.1,0.2;0.5:-0.1,0", "csv:cmd.csv", "step:1.2,0"]
)  # fmt: skip
SETS = st.sampled_from(["J1=0.02", "kf=4e-3", "beta_a=pi/3", "beta_b=-pi/3", "ell=0.3",
                        "beta_b=pi/4", "J1=-1", "mass=1"])  # fmt: skip
EFFECTS = st.sampled_from(["rotor_lag=0.05", "noise_std=0", "input_delay=1", "rotor_limit=300",
                           "gravity_torque=0.01", "bogus=1"])  # fmt: skip

COMMON = {
    "--preset": st.sampled_from(["paper", "quanser_aero2"]),
    "--plant": st.sampled_from(["gimbal", "paper"]),
    "--set": SETS,
    "--controller": st.sampled_from(["paper", "oracle", "robust"]),
    "--command": COMMANDS,
    "--interp": st.sampled_from(["previous", "linear", "cubic"]),
    "--x0": st.sampled_from(["0,0,0,0", "0.1,0,0,0", "0,0.5,0,0.1", "1.3,0,0,0"]),
    "--seed": st.integers(0, 5).map(str),
    "--effects": st.sampled_from(["preset", "none"]),
    "--effect": EFFECTS,
    "--actuator-lag": floats(0, 0.3),
    "--require-rms": floats(0, 1),
    "--require-final": floats(0, 1),
    "--rms-from": floats(0, 2),
    "--preset-file": st.sampled_from(["missing.toml", "rec.csv", "."]),
}
GRAMMAR = {
    "simulate": (
        {"--out": out_name},
        {**COMMON, "--duration": floats(0.01, 2), "--dt": st.sampled_from(["1e-3", "5e-3"]),
         "--output-dt": st.sampled_from(["0.01", "0.02", "0.1"]),
         "--phi-v-limit": floats(10, 89), "--rate": st.sampled_from(["100", "200", "500"]),
         "--quiet": None},
    ),
    "run": (
        {"--record": out_name},
        {**COMMON, "--duration": floats(0.01, 0.2), "--rate": st.sampled_from(["100", "200"]),
         "--rig": st.sampled_from(["simulated", "quanser"]), "--pitch-limit": floats(5, 89),
         "--yaw-limit": floats(0, 180), "--rotor-limit": floats(1, 1000),
         "--fsync-every": st.integers(0, 3).map(str), "--max-lateness": floats(0.05, 10),
         "--overwrite": None},
    ),
    "replay": (
        {"--record": st.sampled_from(["rec.csv", "cmd.csv", "missing.csv", "."])},
        {"--preset": COMMON["--preset"], "--plant": COMMON["--plant"], "--set": SETS,
         "--effects": COMMON["--effects"], "--effect": EFFECTS,
         "--preset-file": COMMON["--preset-file"]},
    ),
    "montecarlo": (
        {"--out": st.sampled_from(["mc.json", "sub/mc.json", "mc.csv", "rec.csv"])},
        {"--controller": COMMON["--controller"], "--plant": COMMON["--plant"],
         "--n": st.integers(1, 2).map(str), "--seed": st.integers(0, 3).map(str),
         "--dt": st.sampled_from(["0.02", "0.05"]), "--jobs": st.sampled_from(["1", "-1"]),
         "--scheduler": st.sampled_from(["none", "foo", "http://localhost:8787"]),
         "--store": st.sampled_from(["s.sqlite", "rec.csv", "mc.json"]), "--quiet": None},
    ),
    "identify": (
        {"--out": st.sampled_from(["rig.toml", "sub/rig.toml", "rec.csv", "."])},
        {"--overwrite": None, "--plant": COMMON["--plant"],
         "--input-delay": st.integers(-1, 4).map(str), "--rotor-lag": floats(0, 1),
         "--quiet": None},
    ),
    "paper": (
        {"--out": st.sampled_from(["res", "sub/res", "rec.csv"])},
        {"--duration": floats(0.01, 0.1), "--jobs": st.sampled_from(["1", "-3"]),
         "--quiet": None},
    ),
}  # fmt: skip


@st.composite
def argv(draw):
    cmd = draw(st.sampled_from([*GRAMMAR, "simulate", "simulate", "bogus", ""]))
    if cmd not in GRAMMAR:
        return [cmd, *draw(st.lists(hostile, max_size=3))]
    required, optional = GRAMMAR[cmd]
    out = [cmd]
    names = draw(st.lists(st.sampled_from(sorted(optional)), max_size=5))
    for name in names:
        strat = optional[name]
        if strat is None:
            out.append(name)
        else:
            out += [name, draw(value(strat))]
    for name, strat in required.items():
        if draw(st.integers(0, 9)) > 0:  # now and then a required option is missing
            out += [name, draw(value(strat))]
    if cmd == "simulate" and not any(a in out for a in ("--duration",)):
        out += ["--duration", draw(floats(0.01, 2))]  # the default 20 s is slow as a sampled run
    if cmd == "identify" and draw(st.integers(0, 9)) > 0:  # the recording, now and then missing
        out.insert(1, draw(st.sampled_from(["rec.csv", "cmd.csv", "missing.csv", "."])))
    if cmd == "montecarlo" and "--n" not in out:
        out += ["--n", "1"]
    if cmd == "montecarlo" and "--jobs" not in out:
        out += ["--jobs", "1"]
    if cmd == "run" and "--duration" not in out:
        out += ["--duration", "0.1"]
    if cmd == "paper" and "--duration" not in out:
        out += ["--duration", "0.05"]
    if cmd == "paper" and "--jobs" not in out:
        out += ["--jobs", "1"]
    if draw(st.integers(0, 9)) == 0:  # a stray hostile argument somewhere
        out.insert(draw(st.integers(1, len(out))), draw(hostile))
    return out


def check(argv_, code, out, err, cwd, inputs):
    shown = f"argv={argv_!r}\nexit={code}\nstderr={err[-2000:]}\nstdout={out[-500:]}"
    assert code is not None, "time limit exceeded: " + shown
    assert code in DOCUMENTED, shown
    assert "Traceback" not in err, shown
    assert "Traceback" not in out, shown
    files = {str(p.relative_to(cwd)) for p in cwd.rglob("*") if p.is_file()}
    assert not [f for f in files if f.endswith(".tmp") or ".drrs-probe" in f], shown
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, shown
        if argv_[:1] != ["run"]:  # a refused command writes nothing
            new = files - set(inputs)
            changed = [n for n in inputs if (cwd / n).read_bytes() != Path(inputs[n]).read_bytes()]
            assert not new, shown + f"\nnew files: {sorted(new)}"
            assert not changed, shown + f"\nchanged: {changed}"
    if code in (0, 3, 4, 6) and argv_[:1] == ["simulate"]:
        outs = [argv_[i + 1] for i, a in enumerate(argv_[:-1]) if a == "--out"]
        if outs:
            path = cwd / outs[-1]
            assert path.is_file(), shown
            rows = path.read_text().splitlines()
            assert rows[0].startswith("t,phi_v,phi_h"), shown
            assert len(rows) >= 2, shown
            assert all(len(r.split(",")) == 13 for r in rows[1:]), shown


def _fuzz(test):
    test = settings(
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        derandomize=SEED is None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                               HealthCheck.function_scoped_fixture],
    )(test)  # fmt: skip
    return seed(int(SEED))(test) if SEED is not None else test


@_fuzz
@given(args=argv())
def test_fuzzed_command_lines_end_in_documented_ways(runner, args):
    code, out, err, cwd = runner.run(args, runner.inputs)
    check(args, code, out, err, cwd, runner.inputs)
