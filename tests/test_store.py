"""The result store survives damage: named, run again, refused in one line; never a traceback."""

from __future__ import annotations

import errno
import hashlib
import json
import shutil
import sqlite3

import numpy as np
import pytest

import drrs
from drrs.cli import main
from drrs.commands import Step
from drrs.errors import ConfigError
from drrs.montecarlo import run_study, study_config
from drrs.store import ResultStore

#: A small study: 3 plants (3 payloads of one plant, 6 runs), short runs.
KW = {"controller": "oracle", "n": 3, "seed": 1, "dt": 2e-2, "duration": 11.0}
#: The command line's study (20 s runs): 3 plants.
ARGV = ["montecarlo", "--controller", "oracle", "--n", "3", "--seed", "4", "--jobs", "1"]
ARGV += ["--quiet"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The clean report, and the bytes of the store of the same study."""
    folder = tmp_path_factory.mktemp("clean")
    path = folder / "clean.sqlite"
    report = run_study(**KW, jobs=1, store=path)
    return report, path.read_bytes()


@pytest.fixture
def store(study, tmp_path):
    path = tmp_path / "mc.sqlite"
    path.write_bytes(study[1])
    return path


def resume(path, capsys):
    """Run the study on ``path``; ``(report, damage lines on stderr)``."""
    capsys.readouterr()
    report = run_study(**KW, jobs=1, store=path)
    err = capsys.readouterr().err.splitlines()
    return report, err


def assert_repaired(study, path, capsys, index, why):
    report, err = resume(path, capsys)
    assert report == study[0]
    assert err == [f"store {str(path)!r}: record {index} is damaged ({why}); it will be run again"]
    # repaired: the next resume runs nothing and names nothing
    report, err = resume(path, capsys)
    assert report == study[0]
    assert err == []


def sql(path, statement, *args):
    db = sqlite3.connect(path)
    with db:
        db.execute(statement, args)
    db.close()


def record_text(path, index):
    db = sqlite3.connect(path)
    text = db.execute("SELECT record FROM runs WHERE idx = ?", (index,)).fetchone()[0]
    db.close()
    return text


def set_record(path, index, text, *, checksum=False):
    """Write ``text`` as record ``index`` behind the store's back (and its checksum)."""
    sql(path, "UPDATE runs SET record = ? WHERE idx = ?", text, index)
    if checksum:
        digest = hashlib.sha256(text.encode()).hexdigest()
        sql(path, "UPDATE checksums SET sha256 = ? WHERE idx = ?", digest, index)


def flip(path, start, count):
    data = bytearray(path.read_bytes())
    for k in range(start, start + count):
        data[k] ^= 0xFF
    path.write_bytes(bytes(data))


# ---------------------------------------------------------------------------
# damaged files
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("cut", [1, 100])
def test_truncated_store_runs_the_cut_record_again(study, store, capsys, cut):
    store.write_bytes(study[1][:-cut])
    # the last page holds the end of the first record written into it
    assert_repaired(study, store, capsys, 2, "not JSON")


@pytest.mark.parametrize("count", [16, 256])
def test_flipped_bytes_in_a_record_run_it_again(study, store, capsys, count):
    start = study[1].index(b'"index":1,')
    flip(store, start, count)
    assert_repaired(study, store, capsys, 1, "not UTF-8 text")


@pytest.mark.parametrize("count", [16, 256])
def test_flipped_bytes_in_the_middle_of_the_file(study, store, capsys, count):
    flip(store, len(study[1]) // 2, count)
    capsys.readouterr()
    try:
        report, refused = run_study(**KW, jobs=1, store=store), ""
    except ConfigError as exc:  # the damage hit the tables' structure: refused in one line
        report, refused = None, str(exc)
    if refused:
        assert str(store) in refused
        assert "delete it, or give another store file" in refused
        assert "\n" not in refused
        return
    # else the bytes were unused space, or a record that is named and run again
    assert report == study[0]
    for line in capsys.readouterr().err.splitlines():
        assert line.startswith(f"store {str(store)!r}: record ")
        assert line.endswith("it will be run again")


def test_a_record_that_is_not_json_runs_again(study, store, capsys):
    set_record(store, 0, '{"runs": [{"index": 0, ')
    assert_repaired(study, store, capsys, 0, "not JSON")


def test_a_record_that_is_a_json_list_runs_again(study, store, capsys):
    set_record(store, 2, "[1, 2, 3]", checksum=True)
    assert_repaired(study, store, capsys, 2, "a JSON list, not an object")


def test_a_record_whose_success_was_flipped_runs_again(study, store, capsys):
    text = record_text(store, 1)
    assert text.count('"success":true') == 2
    set_record(store, 1, text.replace('"success":true', '"success":false', 1))
    assert_repaired(study, store, capsys, 1, "checksum mismatch")


def test_a_nan_written_behind_the_api_runs_again(study, store, capsys):
    # even with a checksum that matches, a value that is not finite is refused
    text = record_text(store, 0)
    assert '"t_end":11.0' in text
    set_record(store, 0, text.replace('"t_end":11.0', '"t_end":NaN', 1), checksum=True)
    assert_repaired(study, store, capsys, 0, "holds a value that is not finite")


def test_a_record_of_another_shape_runs_again(study, store, capsys):
    set_record(store, 1, '{"runs":[]}', checksum=True)
    assert_repaired(study, store, capsys, 1, "not the 2 runs of payload 1")


def test_a_record_without_its_checksum_runs_again(study, store, capsys):
    sql(store, "DELETE FROM checksums WHERE idx = 2")
    assert_repaired(study, store, capsys, 2, "no checksum")


def test_a_store_written_before_checksums_still_resumes(study, store, capsys):
    # the layout of older versions: no checksums table, no format key
    sql(store, "DROP TABLE checksums")
    sql(store, "DELETE FROM meta WHERE key = 'format'")
    sql(store, "DELETE FROM runs WHERE idx = 1")
    report, err = resume(store, capsys)
    assert report == study[0]
    assert err == []
    with ResultStore(store, study_config(**KW)) as st:
        assert st.format == 1
        assert st.done() == {0, 1, 2}
    # its records are read under the older rules: strict JSON objects
    set_record(store, 0, '{"runs": [NaN]}')
    assert_repaired(study, store, capsys, 0, "holds a value that is not finite")


# ---------------------------------------------------------------------------
# files that are not stores
# ---------------------------------------------------------------------------


def cli(argv, capsys):
    capsys.readouterr()
    code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "content",
    [b"this is not a database\n" * 100, b"SQLite format 3\x00" + b"\x10\x00" * 20],
    ids=["text", "truncated-header"],
)
def test_cli_refuses_a_file_that_is_not_a_store(tmp_path, capsys, content):
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(content)
    out = tmp_path / "r.json"
    code, err = cli([*ARGV, "--store", str(bad), "--out", str(out)], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert str(bad) in err
    assert "delete it, or give another store file (--store)" in err
    assert bad.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.sqlite"]


def test_cli_names_a_damaged_record_and_completes(tmp_path, capsys):
    path = tmp_path / "mc.sqlite"
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert cli([*ARGV, "--store", str(path), "--out", str(a)], capsys)[0] == 0
    text = record_text(path, 1)
    set_record(path, 1, text.replace('"success":true', '"success":false', 1))
    code, err = cli([*ARGV, "--store", str(path), "--out", str(b)], capsys)
    assert code == 0
    assert [line for line in err.splitlines() if line.startswith("store ")] == [
        f"store {str(path)!r}: record 1 is damaged (checksum mismatch); it will be run again"
    ]
    assert json.loads(a.read_text()) == json.loads(b.read_text())


# ---------------------------------------------------------------------------
# a full disk
# ---------------------------------------------------------------------------


def tiny(monkeypatch):
    """Give every store opened a connection that cannot grow by more than one page."""
    init = ResultStore.__init__

    def small(self, *args, **kwargs):
        init(self, *args, **kwargs)
        pages = self._db.execute("PRAGMA page_count").fetchone()[0]
        self._db.execute(f"PRAGMA max_page_count = {pages + 1}")

    monkeypatch.setattr(ResultStore, "__init__", small)


def test_a_full_disk_stops_the_study_and_a_resume_completes_it(study, tmp_path, monkeypatch):
    path = tmp_path / "mc.sqlite"
    tiny(monkeypatch)
    with pytest.raises(OSError, match="the disk is full") as info:
        run_study(**KW, jobs=1, store=path)
    assert info.value.errno == errno.ENOSPC
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value)
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["mc.sqlite"]
    with ResultStore(path, study_config(**KW)) as st:
        kept = st.done()
    assert kept  # the runs committed before the full disk are kept
    assert kept != {0, 1, 2}
    assert run_study(**KW, jobs=2, store=path) == study[0]


def test_cli_full_disk_one_line_then_resume(tmp_path, capsys, monkeypatch):
    clean, path, out = tmp_path / "clean.json", tmp_path / "mc.sqlite", tmp_path / "r.json"
    assert cli([*ARGV, "--out", str(clean)], capsys)[0] == 0
    tiny(monkeypatch)
    code, err = cli([*ARGV, "--store", str(path), "--out", str(out)], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith(f"drrs montecarlo: error: store {str(path)!r}: the disk is full")
    assert "run the same study again to resume" in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["clean.json", "clean.png", "mc.sqlite"]
    )
    monkeypatch.undo()
    assert cli([*ARGV, "--store", str(path), "--out", str(out)], capsys)[0] == 0
    assert json.loads(out.read_text()) == json.loads(clean.read_text())


# ---------------------------------------------------------------------------
# what the API refuses on the way in
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("index", [2**70, 2**63, -(2**63) - 1])
def test_an_index_outside_sqlites_range_is_refused(tmp_path, index):
    with ResultStore(tmp_path / "s.sqlite", {"study": "t"}) as st:
        with pytest.raises(ConfigError, match="outside SQLite's integer range"):
            st.add(index, {"a": 1})
        st.add(2**63 - 1, {"a": 1})
        assert st.done() == {2**63 - 1}


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_a_value_that_is_not_finite_is_refused(tmp_path, value):
    with ResultStore(tmp_path / "s.sqlite", {"study": "t"}) as st:
        with pytest.raises(ConfigError, match=r"record 3: runs\[0\]\.t_end is not finite"):
            st.add(3, {"runs": [{"t_end": value}]})
        with pytest.raises(ConfigError, match="must be a dict"):
            st.add(4, [1, 2])
        assert len(st) == 0


def test_to_csv_on_a_full_disk_names_the_file_and_leaves_nothing(tmp_path, monkeypatch):
    res = drrs.simulate(
        drrs.preset("paper"), controller="oracle", command=Step([0.1, 0.1]), duration=0.2
    )
    savetxt = np.savetxt

    def full(fname, *args, **kwargs):
        with open(fname, "w") as fh:
            fh.write("t,phi_v\n0.0,")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savetxt", full)
    target = tmp_path / "run.csv"
    with pytest.raises(OSError, match="No space left on device") as info:
        res.to_csv(target)
    assert str(info.value) == f"cannot write {str(target)!r}: No space left on device"
    assert info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(np, "savetxt", savetxt)
    res.to_csv(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.csv.json"]


def test_the_store_file_is_left_alone_when_refused(tmp_path):
    bad = tmp_path / "s.sqlite"
    shutil.copy(__file__, bad)
    before = bad.read_bytes()
    with pytest.raises(ConfigError, match="is not a drrs result store"):
        ResultStore(bad, {"study": "t"})
    assert bad.read_bytes() == before
