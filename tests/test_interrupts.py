"""Real signals sent to real ``drrs`` processes: they stop cleanly, however many arrive.

Each test starts the command line in its own process group (as a shell starts
a job), waits until the work is under way, and sends what a terminal or a
supervisor sends: SIGINT to the whole group (Ctrl-C, ``timeout -s INT``),
SIGTERM or SIGKILL to the process. It then checks the exit code, the one-line
message, that no output file (and no temporary file) is left, and that no
process of the group outlives the parent.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import drrs
from drrs.rig import read_recording

SRC = str(Path(drrs.__file__).parents[1])
ENV = dict(os.environ, PYTHONPATH=SRC, MPLBACKEND="Agg")
#: How long to wait for work to get under way [s]: a time-out, not a measure (a
#: loaded machine may compile kernels for minutes before the first sample).
TIMEOUT = 300.0


def start(args, cwd):
    return subprocess.Popen(
        [sys.executable, "-m", "drrs.cli", *args],
        cwd=cwd,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def group(pgid):
    """Live (non-zombie) processes of a process group."""
    out = subprocess.run(
        ["ps", "-o", "pid=,stat=", "-g", str(pgid)], capture_output=True, text=True, check=False
    ).stdout
    return [
        line.split()[0] for line in out.splitlines() if line.split() and "Z" not in line.split()[1]
    ]


def wait_for(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def finish(proc, timeout=20.0):
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"drrs did not exit within {timeout} s of the signal")
    return proc.returncode, err


def assert_no_orphans(pgid, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not group(pgid):
            return
        time.sleep(0.1)
    left = group(pgid)
    for pid in left:
        os.kill(int(pid), signal.SIGKILL)
    pytest.fail(f"processes outlived drrs: {left}")


def assert_clean_stop(code, err, expected, folder, word):
    assert code == expected, err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("[")]
    assert len(lines) == 1, err
    assert word in lines[0]
    assert not [p.name for p in Path(folder).rglob("*") if p.is_file()], "files left behind"


def workers_running(pgid, n=3):
    return lambda: len(group(pgid)) >= n  # parent, two workers (and the resource tracker)


@pytest.mark.parametrize("signals", [1, 3])
def test_montecarlo_pool_stops_on_ctrl_c_once_or_repeatedly(tmp_path, signals):
    proc = start(["montecarlo", "--n", "500", "--jobs", "2", "--out", "mc.json"], tmp_path)
    wait_for(workers_running(proc.pid), TIMEOUT, "the pool's workers")
    time.sleep(0.5)
    for _ in range(signals):
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.15)
    code, err = finish(proc)
    assert_clean_stop(code, err, 130, tmp_path, "interrupted")
    assert_no_orphans(proc.pid)


def test_montecarlo_sigterm_stops_the_pool(tmp_path):
    proc = start(["montecarlo", "--n", "500", "--jobs", "2", "--out", "mc.json"], tmp_path)
    wait_for(workers_running(proc.pid), TIMEOUT, "the pool's workers")
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)  # to the parent only, as a supervisor would
    code, err = finish(proc)
    assert_clean_stop(code, err, 143, tmp_path, "terminated")
    assert_no_orphans(proc.pid)


def test_workers_die_with_a_killed_parent(tmp_path):
    proc = start(["montecarlo", "--n", "500", "--jobs", "2", "--out", "mc.json"], tmp_path)
    wait_for(workers_running(proc.pid), TIMEOUT, "the pool's workers")
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=20)
    assert_no_orphans(proc.pid)
    assert not (tmp_path / "mc.json").exists()


def test_paper_stops_on_ctrl_c(tmp_path):
    proc = start(["paper", "--out", "res", "--jobs", "2"], tmp_path)
    wait_for(workers_running(proc.pid), TIMEOUT, "the pool's workers")
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.15)
    os.killpg(proc.pid, signal.SIGINT)
    code, err = finish(proc)
    assert_clean_stop(code, err, 130, tmp_path, "interrupted")
    assert_no_orphans(proc.pid)


def test_sampled_simulate_stops_at_once_without_a_file(tmp_path):
    proc = start(
        ["simulate", "--preset", "quanser_aero2", "--controller", "oracle", "--rate", "500",
         "--command", "step:0.3,1.0", "--duration", "3000", "--quiet", "--out", "o.csv"],
        tmp_path,
    )  # fmt: skip
    time.sleep(3.0)
    os.killpg(proc.pid, signal.SIGINT)
    code, err = finish(proc)
    assert_clean_stop(code, err, 130, tmp_path, "interrupted")


def test_continuous_simulate_stops_cleanly_on_ctrl_c(tmp_path):
    # the compiled run goes in chunks and holds SIGINT during each: it stops
    # between two (that no chunk runs after the signal is shown without a clock
    # by test_compiled_run_stops_at_the_next_chunk; here: a real signal, a real
    # process, a clean exit)
    proc = start(
        ["simulate", "--duration", "3000", "--dt", "0.001", "--quiet", "--out", "o.csv"], tmp_path
    )
    time.sleep(4.0)  # into the compiled run (3e6 steps of 1 ms), or still starting up
    os.killpg(proc.pid, signal.SIGINT)
    code, err = finish(proc)
    assert_clean_stop(code, err, 130, tmp_path, "interrupted")


def test_compiled_run_stops_at_the_next_chunk(monkeypatch, request):
    # the promise of a continuous run: an interrupt during a compiled chunk is
    # raised as soon as that chunk returns, and no further chunk starts. The
    # signal is raised inside the chunk's call (signal.raise_signal runs its
    # handler at once, in this thread), so no clock or load enters the test.
    from drrs.fast import engine, kernels

    calls = []
    run = kernels.run

    def interrupted_in_second(*args):
        calls.append(args[1])
        if len(calls) == 2:
            signal.raise_signal(signal.SIGINT)
        return run(*args)

    # Python's own SIGINT handler, as in a process started from a terminal: a
    # process started in the background by a non-interactive shell inherits
    # SIGINT ignored, and the loop leaves an ignored signal ignored
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    request.addfinalizer(lambda: signal.signal(signal.SIGINT, previous))
    monkeypatch.setattr(engine, "CHUNK_STEPS", 100)
    monkeypatch.setattr(kernels, "run", interrupted_in_second)
    with pytest.raises(KeyboardInterrupt):
        drrs.simulate(drrs.preset("paper"), controller="oracle", duration=20.0, engine="fast")
    assert calls == [0, 100]  # chunks of 100 steps, none after the interrupt
    monkeypatch.setattr(kernels, "run", run)
    assert drrs.simulate(drrs.preset("paper"), controller="oracle", duration=0.5).ok


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_keeps_the_recording_on_interrupt(tmp_path, sig, code):
    path = tmp_path / "run.csv"
    proc = start(
        ["run", "--rate", "200", "--duration", "120", "--max-lateness", "10",
         "--record", str(path)],
        tmp_path,
    )  # fmt: skip
    wait_for(lambda: path.exists() and path.read_text().count("\n") >= 52, TIMEOUT, "50 samples")
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
        time.sleep(0.15)
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    rc, err = finish(proc)
    assert rc == code, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert "interrupted" in err
    rec = read_recording(path)
    assert rec.complete  # the end mark was written
    assert "interrupted" in (rec.end or "")
    n = rec.data.shape[0]
    assert n >= 50
    assert [int(k) for k in rec.column("k")] == list(range(n))
    assert_no_orphans(proc.pid)


def _catches(pid, sig):
    """True once process ``pid`` has a handler for ``sig`` (Linux: SigCgt of /proc/PID/status)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(
        int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt")
    )
    return bool(mask >> (sig - 1) & 1)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)")
def test_sigterm_while_starting_exits_143(tmp_path):
    # the console script's first instruction installs the handler: a SIGTERM as
    # soon as the process can catch it (long before numpy and numba are loaded)
    # exits with the code of a SIGTERM during a run, after one line. (SIGINT is
    # caught by the interpreter itself from its start, so its handler cannot be
    # told apart this way.)
    sig, code = signal.SIGTERM, 143
    proc = subprocess.Popen(
        [sys.executable, "-m", "drrs", "simulate", "--out", str(tmp_path / "a.csv")],
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + TIMEOUT
    while not _catches(proc.pid, sig) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    # the start-up handler's line: the command line itself was not loaded yet
    assert err.strip() == "drrs: terminated while starting; nothing was run"
    assert not (tmp_path / "a.csv").exists()
