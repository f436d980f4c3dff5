"""The notice of a compiling kernel: shown for a slow first call, never for a later one."""

import logging
import time
from types import SimpleNamespace

import drrs.fast.notice as notice


def test_a_slow_first_call_is_announced_and_timed(monkeypatch, caplog):
    monkeypatch.setattr(notice, "NOTICE_AFTER", 0.05)
    fresh = SimpleNamespace(signatures=[])
    with caplog.at_level(logging.INFO, logger="drrs"), notice.compile_notice(fresh, "the test"):
        time.sleep(0.3)
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2
    assert lines[0].startswith("drrs: compiling the test (")
    assert lines[1].startswith("drrs: compiled the test in ")


def test_a_quick_first_call_and_a_compiled_kernel_are_not_announced(monkeypatch, caplog):
    monkeypatch.setattr(notice, "NOTICE_AFTER", 0.5)
    with caplog.at_level(logging.INFO, logger="drrs"):
        with notice.compile_notice(SimpleNamespace(signatures=[]), "quick"):
            pass  # loaded from the cache: returns at once
        monkeypatch.setattr(notice, "NOTICE_AFTER", 0.0)
        with notice.compile_notice(SimpleNamespace(signatures=["(float64,)"]), "compiled"):
            time.sleep(0.1)  # has machine code: never announced, however long it runs
    assert caplog.records == []
