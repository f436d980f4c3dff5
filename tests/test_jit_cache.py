"""The kernels run from a read-only install: cached in the user's folder, or uncached.

The tests run as root, where file modes do not stop writes, so a folder is
made "read-only" by making numba's and drrs's writability probe
(``tempfile.TemporaryFile(dir=...)``) fail there, in a fresh interpreter.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import drrs

PACKAGE = str(Path(drrs.__file__).parent)

SCRIPT = """
import os, sys, tempfile

READ_ONLY = {read_only!r}
_real = tempfile.TemporaryFile

def probe(*args, dir=None, **kwargs):
    if dir is not None and any(
        os.path.abspath(dir).startswith(p) for p in READ_ONLY
    ):
        raise PermissionError(13, "Read-only file system", dir)
    return _real(*args, dir=dir, **kwargs)

tempfile.TemporaryFile = probe
import numba  # imported before drrs: its environment is read already
import numpy as np
import drrs.fast
from drrs.fast import kernels

cmd = np.zeros(4)
assert kernels.servo(cmd) == kernels.servo.py_func(cmd)
print("CACHE", drrs.fast.CACHE, numba.config.CACHE_DIR)
"""


def run(tmp_path, read_only, **env):
    environ = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environ.update({"HOME": str(tmp_path / "home"), "XDG_CACHE_HOME": str(tmp_path / "xdg")})
    environ.update(env)
    environ["PYTHONPATH"] = str(Path(PACKAGE).parent)
    script = SCRIPT.format(read_only=[str(p) for p in read_only])
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        env=environ,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def servo_files(folder):
    return sorted(p.name for p in Path(folder).rglob("kernels.servo-*"))


def test_a_read_only_package_caches_in_the_users_folder(tmp_path):
    proc = run(tmp_path, [PACKAGE])
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    folder = tmp_path / "xdg" / "drrs" / "numba"
    assert f"CACHE True {folder}" in proc.stdout
    files = servo_files(folder)
    assert any(f.endswith(".nbi") for f in files)
    assert any(f.endswith(".nbc") for f in files)
    assert list(folder.rglob("drrs-kernels.sha256"))
    # a second run loads them from there
    again = run(tmp_path, [PACKAGE])
    assert again.returncode == 0, again.stderr
    assert servo_files(folder) == files


def test_without_xdg_the_cache_is_under_home(tmp_path):
    proc = run(tmp_path, [PACKAGE], XDG_CACHE_HOME="")
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "home" / ".cache" / "drrs" / "numba"
    assert f"CACHE True {folder}" in proc.stdout
    assert servo_files(folder)


def test_a_numba_cache_dir_the_user_set_is_kept(tmp_path):
    mine = tmp_path / "mine"
    proc = run(tmp_path, [PACKAGE], NUMBA_CACHE_DIR=str(mine))
    assert proc.returncode == 0, proc.stderr
    assert f"CACHE True {mine}" in proc.stdout
    assert servo_files(mine)
    assert not (tmp_path / "xdg").exists()


def test_nowhere_to_write_runs_uncached_after_one_line(tmp_path):
    proc = run(tmp_path, [PACKAGE, str(tmp_path)])
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("drrs: cannot write a kernel cache in ")
    assert "the kernels are compiled uncached" in lines[0]
    assert "CACHE False" in proc.stdout
    assert servo_files(tmp_path) == []
