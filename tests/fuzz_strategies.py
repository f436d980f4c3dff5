"""Hypothesis strategies of fuzzed cases: command lines and API calls, each with its oracle.

Every case runs in a folder holding :data:`INPUTS` (a command CSV, a run's
CSV with its metadata, a recording), set by the caller before drawing.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from fuzz_cases import RAN, Case

#: Files every case's folder starts with (name -> bytes); filled in by the runner.
INPUTS: dict[str, bytes] = {}

CONTROLLERS = ("paper", "oracle", "robust", "lqr")
GOOD_COMMANDS = ("step:0.3,1.0", "step:pi/8,-pi/6", "step:-0.2,0", "harmonic", "harmonic:0.3,0.5",
                 "steps:0:0.1,0.2;0.05:-0.1,0", "csv:cmd.csv", "step:1.2,0")  # fmt: skip
BAD_COMMANDS = ("step:", "step:0.3,1e400", "step:nan,0", "steps:;;;", "harmonic:0.1,-1",
                "csv:missing.csv", "csv:", "bogus:1", "step:0.3", "step:1,2,3", "harmonic:0,0",
                "steps:0:0,0;0:1,1", "step:2,0", "steps:1:0,0", "csv:.", "step:pi/0,0",
                "step:(1,0", "harmonic:1e15,1", "steps:0:0,0;-1:1,1", "step:0.3,1,",
                "harmonic:0.1", "step:inf,0", "steps:0:0,0;1e400:1,1", "csv:run.csv",
                "step:1e999,0", "step:0x10,0", "harmonic:0.1,nan", "", " ", "step:,")  # fmt: skip
GOOD_SETS = ("J1=0.02", "kf=4e-3", "beta_a=pi/3", "beta_b=-pi/3", "ell=0.3", "ktau=1e-4")
BAD_SETS = ("J1=", "=1", "J1", "bogus=1", "J1=-1", "J1=nan", "ell=0", "J1=1e15", "J2=1e-9",
            "kf=inf", "J1=1e400", "beta_a=beta_b", "J1=(", "kf=-4e-3", "ell=-0.1",
            "ktau=0")  # fmt: skip
BAD_X0 = ("1,2", "a,b,c,d", "nan,0,0,0", "2,0,0,0", "0,0,0,0,0", "1e400,0,0,0", "0,inf,0,0",
          ",,,", "0;0;0;0", "1.4,0,0,0", "-1.5,0,0,0")  # fmt: skip
GOOD_EFFECTS = ("rotor_lag=0.05", "noise_std=0", "input_delay=1", "rotor_limit=300",
                "gravity_torque=0.01", "encoder_counts=2048")  # fmt: skip
BAD_EFFECTS = ("bogus=1", "rotor_lag=-1", "noise_std=nan", "=1", "rotor_lag", "rotor_lag=1e-4",
               "encoder_counts=0.5", "input_delay=1e9", "rotor_limit=0", "noise_std=2",
               "input_delay=-1", "coulomb_velocity=0", "rest_pitch=4", "viscous_v=-1")  # fmt: skip
#: Numbers every option below refuses, beside its own list.
NOT_NUMBERS = ("nan", "inf", "-inf", "abc", "", "1e400", "-1e400", "pi", "1/0", "0x10", " ")
BAD_NUMBERS = {
    "--duration": ("-1", "0", "1e300", "-0"),
    "--dt": ("0", "-1"),
    "--output-dt": ("0", "-1", "1e300", "1e-300"),
    "--phi-v-limit": ("0", "90", "100", "-10"),
    "--rate": ("0", "-1", "-1e-3"),
    "--require-rms": ("-1",),
    "--require-final": ("-1",),
    "--rms-from": ("-1",),
    "--actuator-lag": ("-1", "1e300", "1e-300"),
    "--seed": ("-1", "-99", "1.5"),
}
BAD_PATHS = ("", " ", ".", "..", "sub", "sub/", "cmd.csv/x.csv", "a\nb.csv", "a\tb.csv",
             "/proc/drrs-none/x.csv", "/dev/full", "/", "\x1b[31m.csv")  # fmt: skip
UNKNOWN = ("--bogus", "--no-such-option", "--duration-max", "-z", "--out-file", "--jobz")
HOSTILE_TEXT = (b"", b"t,phi_v\n", b"\x00\xff" * 200, b"\xef\xbb\xbf" + b"t,phi_v,phi_h\n1,2\n",
                b"not,a,run\n1,2,3\n", b"t,phi_v,phi_h\nnan,nan,nan\n", b"{}", b"[[[[" * 500,
                b"t," * 5000 + b"\n")  # fmt: skip


def _num(lo: float, hi: float) -> st.SearchStrategy[str]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: f"{v:.4g}")


def _maybe(strategy: st.SearchStrategy[list[str]]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.just([]), strategy)


def _opt(name: str, values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return _maybe(values.map(lambda v: [name, v]))


@st.composite
def _run_options(draw: Any, *, sampled: bool) -> list[str]:
    """Valid options of one short run (simulate or run): plant, controller, command, state."""
    pre = draw(st.sampled_from(("paper", "quanser_aero2")))
    ctrl = draw(st.sampled_from(CONTROLLERS + (("pid",) if pre == "quanser_aero2" else ())))
    out = ["--preset", pre, "--controller", ctrl]
    out += draw(_opt("--command", st.sampled_from(GOOD_COMMANDS)))
    out += draw(_opt("--plant", st.sampled_from(("gimbal", "paper"))))
    out += draw(_opt("--interp", st.sampled_from(("previous", "linear", "cubic"))))
    out += draw(_opt("--x0", st.sampled_from(("0,0,0,0", "0.1,0,0,0", "-0.2,0.5,0,0.1"))))
    for item in draw(st.lists(st.sampled_from(GOOD_SETS), max_size=2)):
        out += ["--set", item]
    if sampled:
        out += draw(_opt("--effects", st.sampled_from(("preset", "none"))))
        for item in draw(st.lists(st.sampled_from(GOOD_EFFECTS), max_size=2)):
            out += ["--effect", item]
        out += draw(_opt("--seed", st.integers(0, 2**31).map(str)))
        out += draw(_opt("--actuator-lag", st.sampled_from(("0", "0.01", "0.05"))))
    return out


# --- simulate ------------------------------------------------------------------------


@st.composite
def simulate_valid(draw: Any) -> Case:
    rate = draw(st.sampled_from((None, "100", "200", "250", "500")))
    argv = ["simulate", *draw(_run_options(sampled=rate is not None))]
    argv += ["--duration", draw(_num(0.05, 0.4))]
    if rate is not None:
        argv += ["--rate", rate, "--output-dt", draw(st.sampled_from(("0.02", "0.04")))]
    else:
        argv += draw(_opt("--output-dt", st.sampled_from(("0.01", "0.02", "0.05"))))
    explore = draw(st.booleans())
    criterion = draw(st.booleans())
    if explore:
        argv.append("--explore")
    if criterion:
        argv += [draw(st.sampled_from(("--require-rms", "--require-final"))), draw(_num(0, 2))]
    argv += draw(_opt("--rms-from", _num(0, 0.3)))
    out = draw(st.sampled_from(("o.csv", "sub/dir/o.csv", "ü é.csv", "o", "-o.csv")))
    if out.startswith("-"):
        argv.append(f"--out={out}")
    else:
        argv += ["--out", out]
    if draw(st.booleans()):
        argv.append("--quiet")
    return Case("simulate valid", argv, expect=frozenset({0, 3, 4, 6, 7}),
                outputs=((out, "csv"),), status_exit=True, explore=explore,
                criterion=criterion)  # fmt: skip


@st.composite
def simulate_pitch_limit(draw: Any) -> Case:
    """Started towards the pitch limit at 30 rad/s or more: no law stops it in time."""
    rate = draw(st.sampled_from((None, "200", "500")))
    ctrl = draw(st.sampled_from(CONTROLLERS))
    w = draw(st.floats(30, 45).map(lambda v: f"{v:.3g}"))
    sign = draw(st.sampled_from(("", "-")))
    limit = draw(_num(20, 45))
    argv = ["simulate", "--controller", ctrl, "--x0", f"0,0,{sign}{w},0", "--phi-v-limit", limit,
            "--command", "step:0.1,0", "--duration", draw(_num(0.2, 0.5)), "--out", "lim.csv",
            "--quiet"]  # fmt: skip
    if rate is not None:
        argv += ["--rate", rate, "--output-dt", "0.01"]
    return Case("simulate pitch limit", argv, expect=frozenset({3}),
                outputs=(("lim.csv", "csv"),), status_exit=True)  # fmt: skip


@st.composite
def simulate_bad(draw: Any) -> Case:
    """One hostile value among otherwise valid options: exit 2, the option named."""
    what = draw(st.sampled_from(("number", "command", "set", "x0", "effect", "path", "unknown")))
    sampled = what in ("effect",) or draw(st.booleans())
    argv = ["simulate", "--duration", "0.1", "--out", "o.csv", "--quiet"]
    if sampled:
        argv += ["--rate", "500"]
    names: tuple[str, ...]
    if what == "number":
        opt = draw(st.sampled_from(sorted(BAD_NUMBERS)))
        value = draw(st.sampled_from(BAD_NUMBERS[opt] + NOT_NUMBERS))
        if opt in ("--seed", "--actuator-lag") and not sampled:
            argv += ["--rate", "500"]
        argv.append(f"{opt}={value}")
        names = (opt, opt.strip("-").replace("-", "_"))
    elif what == "command":
        argv.append(f"--command={draw(st.sampled_from(BAD_COMMANDS))}")
        names = ("command",)
    elif what == "set":
        item = draw(st.sampled_from(BAD_SETS))
        argv += ["--set", item]
        names = ("--set", item.partition("=")[0] or "--set", "inertia", "J3")
    elif what == "x0":
        argv.append(f"--x0={draw(st.sampled_from(BAD_X0))}")
        names = ("x0",)
    elif what == "effect":
        item = draw(st.sampled_from(BAD_EFFECTS))
        argv += ["--effect", item]
        names = ("effect",)
    elif what == "path":
        argv[4] = draw(st.sampled_from(BAD_PATHS))
        names = ("--out",)
    else:
        opt = draw(st.sampled_from(UNKNOWN))
        argv.insert(draw(st.sampled_from((1, len(argv)))), opt)
        names = (opt,)
    files = {"sub/keep": b"x"}
    return Case(f"simulate bad {what}", argv, files=files, names=names)


# --- run -----------------------------------------------------------------------------

RUN_BAD = {
    "--pitch-limit": ("0", "90", "-1", "nan", "inf", "abc"),
    "--yaw-limit": ("-1", "nan", "inf", "abc"),
    "--rotor-limit": ("0", "-1", "nan", "abc"),
    "--fsync-every": ("-1", "abc", "1.5"),
    "--max-lateness": ("0", "-1", "nan", "inf"),
    "--duration": ("0", "-1", "nan", "inf", "1e300"),
    "--rate": ("0", "-1", "nan", "inf"),
    "--rig": ("quanser", "", "bogus"),
    "--seed": ("-1", "x"),
}


@st.composite
def run_case(draw: Any) -> Case:
    argv = ["run", *draw(_run_options(sampled=True)), "--duration", draw(_num(0.05, 0.2))]
    argv = [a if a != "step:1.2,0" else "step:0.9,0" for a in argv]  # within --pitch-limit 60
    argv += ["--rate", draw(st.sampled_from(("100", "200", "500")))]
    argv += ["--max-lateness", "10"]  # a loaded machine is no fault of the case
    explore = draw(st.booleans())
    if explore:
        argv.append("--explore")
    kind = draw(st.sampled_from(("valid", "valid", "exists", "overwrite", "bad", "bad")))
    files: dict[str, bytes] = {}
    may: tuple[str, ...] = ()
    if kind in ("exists", "overwrite"):
        files["r.csv"] = b"an earlier recording\n"
    if kind == "overwrite":
        argv.append("--overwrite")
        may = ("r.csv",)
    argv += ["--record", "r.csv"]
    if kind == "bad":
        opt = draw(st.sampled_from(sorted(RUN_BAD)))
        argv.append(f"{opt}={draw(st.sampled_from(RUN_BAD[opt]))}")
        return Case(f"run bad {opt}", argv, names=(opt, "rig", "seed"))
    if kind == "exists":
        return Case("run existing record", argv, files=files, names=("--record", "r.csv"))
    return Case(f"run {kind}", argv, files=files, expect=RAN, outputs=(("r.csv", "record"),),
                may_change=may, explore=explore)  # fmt: skip


# --- montecarlo ----------------------------------------------------------------------

MC_BAD = {
    "--n": ("0", "-1", "abc", "1e3", "1000000000"),
    "--dt": ("nan", "0", "-1", "inf", "abc"),
    "--jobs": ("-1", "abc", "100000"),
    "--rate": ("0", "nan", "1e9", "-5", "inf"),
    "--scheduler": ("foo", "tcp://", "tcp://127.0.0.1:1", "ftp://x", ""),
    "--store": ("cmd.csv", "mc.json", "sub", "mc.png", "a\nb.sqlite"),
    "--out": ("mc.csv", "", "sub", "mc", "/proc/drrs-none/mc.json"),
    "--seed": ("abc", "1.5"),
    "--effects": ("bogus",),
    "--controller": ("bogus",),
    "--command-rate": ("filtered",),
}


@st.composite
def montecarlo_case(draw: Any) -> Case:
    argv = ["montecarlo", "--controller", draw(st.sampled_from(("oracle", "robust", "paper"))),
            "--n", "1", "--jobs", "1", "--dt", draw(st.sampled_from(("0.05", "0.1"))),
            "--quiet", "--seed", draw(st.integers(0, 100).map(str))]  # fmt: skip
    kind = draw(st.sampled_from(("valid", "store", "exists", "overwrite", "bad", "bad", "bad")))
    files: dict[str, bytes] = {"sub/keep": b"x"}
    if kind == "bad":
        opt = draw(st.sampled_from(sorted(MC_BAD)))
        value = draw(st.sampled_from(MC_BAD[opt]))
        if opt != "--out":
            argv += ["--out", "mc.json"]
        argv.append(f"{opt}={value}")
        return Case(f"montecarlo bad {opt}", argv, files=files,
                    names=(opt, "store", "scheduler", "--out"))  # fmt: skip
    may: tuple[str, ...] = ()
    if kind in ("exists", "overwrite"):
        existing = draw(st.sampled_from(("mc.json", "mc.png")))
        files[existing] = b"an earlier report\n"
        if kind == "overwrite":
            argv.append("--overwrite")
            may = (existing,)
        else:
            argv += ["--out", "mc.json"]
            return Case("montecarlo existing", argv, files=files, names=("--overwrite",))
    if kind == "store":
        argv += ["--store", "s.sqlite"]
    argv += ["--out", "mc.json"]
    return Case(f"montecarlo {kind}", argv, files=files, expect=frozenset({0}),
                outputs=(("mc.json", "mc"),), may_change=may)  # fmt: skip


# --- plot ----------------------------------------------------------------------------


@st.composite
def plot_case(draw: Any) -> Case:
    fmt = draw(st.sampled_from((".png", ".svg", ".pdf")))
    src = draw(st.sampled_from(("run.csv", "rec.csv")))
    argv = ["plot", src, "--dpi", draw(st.integers(30, 150).map(str))]
    argv += draw(_opt("--command", st.sampled_from(GOOD_COMMANDS)))
    argv += draw(_opt("--rotor-scale", st.sampled_from(("auto", "linear", "symlog", "log"))))
    titles = st.one_of(st.sampled_from(("$x^$", "$$", "$\\frac$", "a $x^2$ b", "%s{}")),
                       st.text(max_size=20).filter(lambda s: "\0" not in s))  # fmt: skip
    argv += draw(_opt("--title", titles))
    argv += draw(_opt("--plant", titles))
    kind = draw(st.sampled_from(("valid", "valid", "bad")))
    if kind == "valid":
        argv += ["--out", f"fig{fmt}"]
        return Case("plot valid", argv, expect=frozenset({0}), outputs=((f"fig{fmt}", "figure"),))
    what = draw(st.sampled_from(("file", "content", "dpi", "out", "command", "unknown")))
    files: dict[str, bytes] = {"sub/keep": b"x"}
    names: tuple[str, ...] = ()
    if what == "file":
        argv[1] = draw(st.sampled_from(("missing.csv", "cmd.csv", ".", "sub", "")))
    elif what == "content":
        argv[1] = "bad.csv"
        files["bad.csv"] = draw(st.sampled_from(HOSTILE_TEXT))
        names = ("bad.csv",)
    elif what == "dpi":
        argv.append(f"--dpi={draw(st.sampled_from(('0', '-5', '5000', 'abc', '1e3')))}")
        names = ("--dpi",)
    elif what == "out":
        argv.append(f"--out={draw(st.sampled_from(('fig.txt', 'fig', '', 'sub', 'x/y.bmp')))}")
        names = ("--out",)
    elif what == "command":
        argv.append(f"--command={draw(st.sampled_from(BAD_COMMANDS[:12]))}")
        names = ("command", "frequency", "steps")
    else:
        argv.append(draw(st.sampled_from(UNKNOWN)))
    if "--out" not in " ".join(argv):
        argv += ["--out", f"fig{fmt}"]
    return Case(f"plot bad {what}", argv, files=files, names=names)


# --- run-scenario ----------------------------------------------------------------------


def _toml_run(duration: str, extra: str = "", output: str = 'csv = "s.csv"') -> str:
    return (f'name = "fz"\nduration = {duration}\n{extra}\n[controller]\nname = "oracle"\n'
            f'[command]\nkind = "step"\nvalue = [0.3, 0.5]\n[output]\n{output}\n')  # fmt: skip


SCENARIO_BAD = (
    _toml_run("0.1", output='csv = "../x.csv"'),
    _toml_run("0.1", output='csv = "/proc/drrs-none/x.csv"'),
    _toml_run("0.1", output='csv = "a\\nb.csv"'),
    _toml_run("0.1", output='csv = "sub"'),
    _toml_run("0.1", output='figure = "s.bmp"'),
    _toml_run("0.1", extra='scheduler = "tcp://127.0.0.1:1"'),
    _toml_run("0.1", extra="bogus = 1"),
    _toml_run("nan"), _toml_run("inf"), _toml_run("-1"), _toml_run('"abc"'), _toml_run("1e300"),
    _toml_run("0"), _toml_run("0.1", extra="rate = 0"), _toml_run("0.1", extra="rate = nan"),
    _toml_run("0.1", extra="dt = -1"), _toml_run("0.1", extra="output_dt = 1e300"),
    _toml_run("0.1", extra='kind = "bogus"'), _toml_run("0.1", extra="seed = -1"),
    _toml_run("0.1", extra='[plant]\npreset = "bogus"'),
    _toml_run("0.1", extra="[plant]\nJ1 = -1"),
    _toml_run("0.1", extra="[effects]\nrotor_lag = -1"),
    _toml_run("0.1").replace("[0.3, 0.5]", "[inf, 0]"),
    _toml_run("0.1").replace("[0.3, 0.5]", "[2.0, 0]"),
    _toml_run("0.1").replace("[0.3, 0.5]", '"x"'),
    _toml_run("0.1").replace('"step"', '"csv"'),
    'kind = "montecarlo"\nn = 0\n[output]\njson = "m.json"\n',
    'kind = "montecarlo"\nn = 1000000000\n[output]\njson = "m.json"\n',
    'kind = "montecarlo"\nn = 1\njobs = -1\n[output]\njson = "m.json"\n',
    'kind = "montecarlo"\nn = 1\nstore = "../s.sqlite"\n[output]\njson = "m.json"\n',
    "duration = ", "[[[", "\x00\x01", 'name = "x"\n' * 3,
)  # fmt: skip
SCENARIO_SETS_BAD = ("duration=nan", "=1", "duration", "plant.J1=-1", "bogus=1",
                     "duration=1e400", "output.csv=../y.csv", "scheduler=local")  # fmt: skip


@st.composite
def scenario_case(draw: Any) -> Case:
    kind = draw(st.sampled_from(("run", "run", "montecarlo", "bad", "bad", "set", "exists",
                                 "missing")))  # fmt: skip
    argv = ["run-scenario", "s.toml", "--out", "res"]
    files: dict[str, bytes] = {"res/keep": b"x"}
    if kind == "run":
        rate = draw(st.sampled_from(("", "rate = 500.0\noutput_dt = 0.02")))
        files["s.toml"] = _toml_run(draw(_num(0.05, 0.3)), extra=rate).encode()
        explore = draw(st.booleans())
        if explore:
            argv.append("--explore")
        return Case("run-scenario run", argv, files=files, expect=frozenset({0, 3, 4, 7}),
                    outputs=(("res/s.csv", "csv"),), status_exit=True,
                    explore=explore)  # fmt: skip
    if kind == "montecarlo":
        files["s.toml"] = (b'kind = "montecarlo"\nn = 1\njobs = 1\ndt = 0.05\n'
                           b'[output]\njson = "m.json"\n')  # fmt: skip
        return Case("run-scenario montecarlo", argv, files=files, expect=frozenset({0}),
                    outputs=(("res/m.json", "json"),))  # fmt: skip
    if kind == "bad":
        files["s.toml"] = draw(st.sampled_from(SCENARIO_BAD)).encode()
        return Case("run-scenario bad file", argv, files=files)
    if kind == "set":
        files["s.toml"] = _toml_run("0.1").encode()
        argv += ["--set", draw(st.sampled_from(SCENARIO_SETS_BAD))]
        return Case("run-scenario bad --set", argv, files=files)
    if kind == "exists":
        files["s.toml"] = _toml_run("0.1").encode()
        files[draw(st.sampled_from(("res/s.csv", "res/s.csv.json")))] = b"earlier\n"
        return Case("run-scenario existing output", argv, files=files, names=("--overwrite",))
    argv[1] = draw(st.sampled_from(("missing.toml", "res", "", "cmd.csv")))
    return Case("run-scenario missing file", argv, files=files)


@st.composite
def other_case(draw: Any) -> Case:
    argv = draw(st.sampled_from(([], ["bogus"], ["--bogus"], ["simulate"], ["plot"],
                                 ["run-scenario"], ["montecarlo"], [""])))  # fmt: skip
    argv = argv + draw(st.lists(st.sampled_from(NOT_NUMBERS + UNKNOWN), max_size=2))
    return Case("no subcommand or no required option", argv)


def cli_case() -> st.SearchStrategy[Case]:
    """A drawn command line with its oracle."""
    return st.one_of(
        simulate_valid(), simulate_valid(), simulate_pitch_limit(), simulate_bad(),
        simulate_bad(), simulate_bad(), run_case(), montecarlo_case(), plot_case(),
        plot_case(), scenario_case(), scenario_case(), other_case(),
    )  # fmt: skip


# --- the API ---------------------------------------------------------------------------

NAN, INF = float("nan"), float("inf")
PARAMS = {"$params": "paper"}
STEP = {"$step": [0.3, 0.5]}
API_BAD: dict[str, dict[str, tuple[Any, ...]]] = {
    "simulate": {
        "duration": (NAN, INF, -1.0, 0.0, "1", None, 1e300, True, [1.0]),
        "dt": (NAN, 0.0, -1.0, "x", 1e-300, INF),
        "output_dt": (NAN, 0.0, -1.0, 1e300, "x"),
        "phi_v_limit": (NAN, 0.0, -1.0, 2.0, 10.0, INF),
        "x0": ([NAN, 0, 0, 0], [1, 2], "abc", [2, 0, 0, 0], [0, INF, 0, 0], [[0, 0, 0, 0]]),
        "controller": ("bogus", 5, None, ""),
        "command": ([0.3, 1.0], "step:0.3,1", {"$step": [2.0, 0]}, 5),
        "plant": ("bogus", 5, None),
        "engine": ("bogus", 5),
        "atol": (NAN, -1.0, 0.0),
        "rtol": (NAN, -1.0, 0.0),
    },
    "simulate_sampled": {
        "rate": (0.0, NAN, -1.0, INF, "500", 1e300),
        "seed": (-1, 1.5, "x"),
        "actuator_lag": (-1.0, NAN, INF),
        "max_substep": (0.0, NAN, -1.0, INF),
        "effects": ("quanser_aero2", 5),
        "output_dt": (NAN, 0.0, -1.0, 0.0013, 1e300),
        "duration": (NAN, -1.0, 0.0, 1e300),
        "x0": ([NAN, 0, 0, 0], [2, 0, 0, 0]),
        "command_rate": ("bogus",),
        "controller_times": ("bogus",),
        "sample_times": ({"$array": [NAN]}, {"$array": [0.1, 0.0]}, "x", {"$array": [-1.0]}),
        "angle_error": (NAN, -1.0),
    },
    "dynamics": {
        "x": (
            {"$array": [NAN, 0, 0, 0]},
            {"$array": [1, 2]},
            "abc",
            None,
            {"$array": [0, 0, 0, INF]},
        ),
        "omega_in": ({"$array": [NAN, 0]}, {"$array": [1.0]}, "x", {"$array": [INF, 0]}),
        "params": (None, "paper", 5),
        "plant": ("bogus", 5),
    },
}
EFFECT_BAD = {
    "gravity_torque": (-1.0, NAN, 1e7), "rest_pitch": (4.0, NAN), "viscous_v": (-1.0, INF),
    "viscous_h": (-1.0, NAN), "coulomb_v": (-1.0,), "coulomb_h": (NAN,),
    "coulomb_velocity": (0.0, -1.0, NAN), "disturbance_v": (NAN, 1e7),
    "disturbance_h": (INF,), "rotor_lag": (-1.0, 1e-4, NAN, 1e4), "rotor_limit": (0.0, -1.0, NAN),
    "encoder_counts": (0.5, -1, 2**40, NAN, "x"), "noise_std": (-1.0, NAN, 2.0),
    "input_delay": (-1, 1.5, 10**6, NAN),
}  # fmt: skip
API_BASE: dict[str, dict[str, Any]] = {
    "simulate": {"args": {"controller": "oracle", "command": STEP, "duration": 0.05},
                 "pos": [PARAMS]},
    "simulate_sampled": {"args": {"controller": "oracle", "command": STEP, "duration": 0.05,
                                  "rate": 500.0}, "pos": [PARAMS]},
    "dynamics": {"args": {"x": {"$array": [0.1, 0.2, 0.0, 0.0]},
                          "omega_in": {"$array": [100.0, 100.0]}, "params": PARAMS}},
}  # fmt: skip


#: Hostile arguments of an API call known not to be refused with a DrrsError,
#: ``(function, argument) -> values``: the campaign counts them, the test leaves
#: them out (:func:`known_defect`). None today.
KNOWN_DEFECTS: dict[tuple[str, str], tuple[Any, ...]] = {}


def known_defect(case: Case) -> bool:
    """True for a case of :data:`KNOWN_DEFECTS` (such a value of such an argument)."""
    if case.api is None or case.api_expect != "error":
        return False
    func, args = case.api["func"], case.api["args"]
    return any(f == func and name in args and any(args[name] is v or args[name] == v
                                                    for v in vals)
               for (f, name), vals in KNOWN_DEFECTS.items())  # fmt: skip


@st.composite
def api_case(draw: Any) -> Case:
    """A drawn API call: one hostile argument must raise a DrrsError; a valid one, finite."""
    func = draw(st.sampled_from(("simulate", "simulate_sampled", "dynamics", "RigEffects")))
    hostile = draw(st.integers(0, 4)) > 0
    if func == "RigEffects":
        args: dict[str, Any] = {}
        if hostile:
            name = draw(st.sampled_from(sorted(EFFECT_BAD)))
            args[name] = draw(st.sampled_from(EFFECT_BAD[name]))
        else:
            args["rotor_lag"] = draw(st.sampled_from((0.0, 0.01, 1.0)))
            args["noise_std"] = draw(st.sampled_from((0.0, 1e-3)))
        spec = {"func": func, "args": args}
    else:
        base = API_BASE[func]
        args = dict(base["args"])
        spec = {"func": func, "args": args, "pos": list(base.get("pos", []))}
        if hostile:
            name = draw(st.sampled_from(sorted(API_BAD[func])))
            args[name] = draw(st.sampled_from(API_BAD[func][name]))
        else:
            if func == "dynamics":
                args["x"] = {"$array": draw(st.lists(st.floats(-1.2, 1.2), min_size=4,
                                                     max_size=4))}  # fmt: skip
                args["omega_in"] = {"$array": draw(st.lists(st.floats(-500, 500), min_size=2,
                                                            max_size=2))}  # fmt: skip
            else:
                args["duration"] = draw(st.floats(0.01, 0.1))
                args["controller"] = draw(st.sampled_from(CONTROLLERS))
    expect = "error" if hostile else "any"
    return Case(f"api {func}{' hostile' if hostile else ''}", api=spec, api_expect=expect)
