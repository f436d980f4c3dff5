"""Batch runs, the resumable store, and Dask."""

import dataclasses
import io
import math
import subprocess
import sys
import textwrap

import pytest

import drrs
from drrs.batch import Progress, run_batch
from drrs.errors import ConfigError
from drrs.experiments import record_run
from drrs.store import ResultStore


def payloads(n=8):
    base = dataclasses.asdict(drrs.preset("paper"))
    out = []
    for i in range(n):
        p = dict(base, kf=base["kf"] * (1 + 0.25 * i), beta_a=math.pi / 4 - 0.05 * i)
        out.append(
            {
                "params": p,
                "controller": "oracle",
                "command": f"step:{0.1 * i},-0.2",
                "duration": 0.3,
                "name": f"run{i}",
            }
        )
    return out


CONFIG = {"study": "test", "n": 8}


def test_pool_equals_serial():
    serial = run_batch(record_run, payloads(), jobs=1, progress=False)
    pooled = run_batch(record_run, payloads(), jobs=2, progress=False)
    assert serial == pooled
    assert [r["command"] for r in serial] == [
        drrs.commands.parse_command(p["command"]).describe() for p in payloads()
    ]


def test_interrupted_batch_resumes_without_loss_or_repetition(tmp_path):
    full = run_batch(record_run, payloads(), jobs=1, progress=False)
    store_path = tmp_path / "study.sqlite"
    # a process that dies (os._exit: no clean-up) while running payload 5
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(__import__("pathlib").Path(__file__).parent)!r})
        from test_batch import payloads, CONFIG
        from drrs.batch import run_batch
        from drrs.experiments import record_run
        from drrs.store import ResultStore

        def dying(p):
            if p["name"] == "run5":
                os._exit(3)
            return record_run(p)

        run_batch(dying, payloads(), jobs=1, progress=False,
                  store=ResultStore({str(store_path)!r}, CONFIG))
    """)
    proc = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True)
    assert proc.returncode == 3, proc.stderr.decode()
    with ResultStore(store_path, CONFIG) as st:
        assert st.done() == {0, 1, 2, 3, 4}
        resumed = run_batch(record_run, payloads(), jobs=2, progress=False, store=st)
        assert len(st) == 8
    assert resumed == full


def test_store_ignores_a_second_copy(tmp_path):
    with ResultStore(tmp_path / "s.sqlite", CONFIG) as st:
        st.add(0, {"a": 1})
        st.add(0, {"a": 2})
        assert st.records() == [{"a": 1}]


def test_store_refuses_a_different_configuration(tmp_path):
    path = tmp_path / "s.sqlite"
    ResultStore(path, CONFIG).close()
    with pytest.raises(ConfigError, match=r"different configuration \(differs in: n\)"):
        ResultStore(path, {"study": "test", "n": 9})
    bad = tmp_path / "not.sqlite"
    bad.write_text("this is not a database" * 100)
    with pytest.raises(ConfigError, match="not a drrs result store"):
        ResultStore(bad, CONFIG)


def test_local_dask_cluster_equals_in_process():
    pytest.importorskip("dask.distributed")
    local = run_batch(record_run, payloads(4), jobs=1, progress=False)
    dask = run_batch(record_run, payloads(4), jobs=2, scheduler="local", progress=False)
    assert dask == local


def test_progress_line_has_rate_and_eta():
    buf = io.StringIO()
    bar = Progress(10, label="runs", stream=buf)
    for _ in range(10):
        bar.update()
    line = buf.getvalue().strip().splitlines()[-1]
    assert "10/10 runs" in line
    assert "/s" in line
    assert "ETA" in line


def test_pool_workers_see_controllers_registered_at_run_time(tmp_path, monkeypatch):
    from drrs.control import registry

    (tmp_path / "rt_batch_factories.py").write_text(
        "from drrs.control.designs import OracleController\n\n\n"
        "def make(params, plant='gimbal'):\n"
        "    return OracleController(params, plant=plant)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers get this sys.path
    import rt_batch_factories

    monkeypatch.setitem(registry._REGISTERED, "rt-batch", rt_batch_factories.make)
    monkeypatch.setitem(registry._REGISTERED, "rt-lambda", lambda params: None)
    assert registry.worker_registrations() == (("rt-batch", "rt_batch_factories:make"),)
    jobs = [dict(p, controller="rt-batch") for p in payloads(4)]
    pooled = run_batch(record_run, jobs, jobs=2, progress=False)
    serial = run_batch(record_run, jobs, jobs=1, progress=False)
    assert pooled == serial
    oracle = run_batch(record_run, payloads(4), jobs=1, progress=False)
    assert [r["final_error"] for r in pooled] == [r["final_error"] for r in oracle]


def test_pool_workers_start_with_their_share_of_blas_threads(monkeypatch):
    """Each of the jobs workers gets cpu_count // jobs BLAS threads (at least one): with
    one thread per core in every worker, the pools spin against each other."""
    import os

    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        monkeypatch.delenv(name, raising=False)
    got = run_batch(
        os.getenv, ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"] * 2, jobs=2, progress=False
    )
    assert got == [str(max(1, (os.cpu_count() or 1) // 2))] * 4
    assert "OPENBLAS_NUM_THREADS" not in os.environ  # the parent's environment is restored
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")  # the user's choice is kept
    assert run_batch(os.getenv, ["OPENBLAS_NUM_THREADS"] * 2, jobs=2, progress=False) == ["3"] * 2
