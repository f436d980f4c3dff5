"""An embedded result store (SQLite) that lets an interrupted study resume.

A store file belongs to one study configuration, saved in it as canonical
JSON. Each finished run is committed as its own transaction, so a killed
process or a lost worker loses at most the runs still in flight; reopening the
store with the same configuration returns the indices already done, and
:meth:`ResultStore.add` ignores a second copy of an index, so no run is ever
counted twice.

Damage is detected, and what can be is repaired by running again:

* each record is stored as its canonical JSON (:func:`canonical`: sorted keys,
  no spaces, finite numbers only) in the table ``runs (idx, record)``, and the
  SHA-256 of that text in the table ``checksums (idx, sha256)``, written in
  the same transaction;
* a record that is not UTF-8 text, not strict JSON, not a JSON object, holds a
  value that is not finite, fails its checksum (or the caller's ``validate``)
  is *damaged*: it is named in one line on standard error, counts as not
  done, and the run is committed again over it; it is never returned by
  :meth:`ResultStore.records`;
* a file that cannot be read as a store at all (not SQLite, a truncated
  header, damaged tables) is refused with a :class:`~drrs.errors.ConfigError`
  that names the file and the fix (delete it, or give another store file);
* a commit that fails because the disk is full raises an :class:`OSError`
  (``errno.ENOSPC``) in one line; the failed transaction is rolled back and
  the records committed before it stay, so the same study resumes once space
  is free.

Compatibility: a store written before checksums existed (its ``meta`` table
has no ``format`` key) keeps working: its records without a checksum are
accepted under the older rules (strict JSON objects with finite values),
records added to it later get a checksum. In a store of :data:`FORMAT` 2 a
record without a checksum is damaged and run again. The checksum detects
damage, not a deliberate forgery (anyone who can write the file can write a
matching checksum).
"""

from __future__ import annotations

import errno
import hashlib
import json
import math
import operator
import sqlite3
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from drrs.errors import ConfigError

#: Version of the store's layout: 2 adds a SHA-256 checksum to every record.
FORMAT = 2
#: SQLite's integer range, the indices a store can hold.
INDEX_MIN, INDEX_MAX = -(2**63), 2**63 - 1
#: The first bytes of an SQLite file (a result store a study resumes).
SQLITE_HEADER = b"SQLite format 3\x00"


def is_store_file(path: str | Path) -> bool:
    """True when ``path`` is an existing SQLite file (a study resumes into it, not over it)."""
    try:
        with Path(path).open("rb") as fh:
            return fh.read(len(SQLITE_HEADER)) == SQLITE_HEADER
    except OSError:
        return False


def canonical(config: dict[str, Any]) -> str:
    """Canonical JSON of a configuration (sorted keys, no spaces)."""
    return json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)


def checksum(text: bytes) -> str:
    """SHA-256 (hex) of a record's stored text."""
    return hashlib.sha256(text).hexdigest()


class _NotFinite(ValueError):
    pass


def _reject_constant(name: str) -> float:
    raise _NotFinite(name)


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise _NotFinite(text)
    return v


def _strict_json(text: str) -> Any:
    """Parse JSON refusing ``NaN``, ``Infinity`` and numbers that overflow to infinity."""
    return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)


def _first_not_finite(value: Any, where: str = "") -> str | None:
    """Where (``a.b[2]``) a float of ``value`` is not finite, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (where or "the record")
    if isinstance(value, dict):
        for k, v in value.items():
            found = _first_not_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _first_not_finite(v, f"{where}[{i}]")
            if found:
                return found
    return None


def _warn(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


class ResultStore:
    """Runs of one study, keyed by their index, in an SQLite file.

    Parameters
    ----------
    path : str or Path
        The store file; created if missing.
    config : dict
        The study's configuration (JSON-serializable). An existing store made
        for another configuration is refused.
    validate : callable, optional
        ``validate(index, record)`` returns why a stored record cannot be
        used (a phrase), or None; such a record is treated as damaged and run
        again. Settable later as the attribute :attr:`validate`.

    Raises
    ------
    ConfigError
        If the file exists with a different configuration, or is not a
        readable store.
    """

    def __init__(
        self,
        path: str | Path,
        config: dict[str, Any],
        *,
        validate: Callable[[int, dict[str, Any]], str | None] | None = None,
    ) -> None:
        self.path = Path(path)
        self.config = config
        self.validate = validate
        #: Indices of the damaged records found so far, with why.
        self.damaged: dict[int, str] = {}
        text = canonical(config)
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as exc:
            raise self._unreadable(exc) from None
        try:
            self._db.text_factory = bytes
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS runs (idx INTEGER PRIMARY KEY, record TEXT NOT NULL)"
            )
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS checksums (idx INTEGER PRIMARY KEY, sha256 TEXT)"
            )
            meta = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
            problems = [r[0] for r in self._db.execute("PRAGMA quick_check").fetchall()]
        except sqlite3.Error as exc:
            self._db.close()
            raise self._unreadable(exc) from None
        if problems != [b"ok"]:
            self._db.close()
            detail = problems[0].decode("utf-8", "replace") if problems else "no answer"
            raise self._unreadable(f"its tables are damaged: {detail}")
        stored = meta.get(b"config")
        try:
            stored_text = None if stored is None else stored.decode("utf-8")
        except (AttributeError, UnicodeDecodeError):
            self._db.close()
            raise self._unreadable("its configuration is not text") from None
        if stored_text is None:
            try:
                with self._db:
                    self._db.execute("INSERT INTO meta VALUES ('config', ?)", (text,))
                    self._db.execute("INSERT INTO meta VALUES ('format', ?)", (str(FORMAT),))
            except sqlite3.Error as exc:
                self._db.close()
                raise self._unwritable(exc) from None
            self.format = FORMAT
        elif stored_text != text:
            try:
                old = _strict_json(stored_text)
            except ValueError:
                old = None
            self._db.close()
            if not isinstance(old, dict):
                raise self._unreadable("its configuration is damaged")
            keys = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
            raise ConfigError(
                f"store {str(self.path)!r} holds a study with a different configuration "
                f"(differs in: {', '.join(keys)}); resume with the same options, or give "
                "a new store file"
            )
        else:
            fmt = meta.get(b"format")
            self.format = int(fmt) if fmt in (b"2",) else 1

    # -- errors -------------------------------------------------------------

    def _unreadable(self, why: object) -> ConfigError:
        return ConfigError(
            f"{str(self.path)!r} is not a drrs result store, or is damaged beyond repair "
            f"({why}); delete it, or give another store file (--store)"
        )

    def _unwritable(self, exc: sqlite3.Error) -> Exception:
        """The error of a failed commit (the transaction is already rolled back)."""
        msg = str(exc)
        if "full" in msg:
            return OSError(
                errno.ENOSPC,
                f"store {str(self.path)!r}: the disk is full ({msg}); the runs committed "
                "before are kept: free some space and run the same study again to resume",
            )
        if isinstance(exc, sqlite3.OperationalError):
            return OSError(
                errno.EIO,
                f"store {str(self.path)!r}: cannot commit ({msg}); the runs committed before "
                "are kept: run the same study again to resume",
            )
        return self._unreadable(msg)

    # -- reading ------------------------------------------------------------

    def _why_damaged(self, index: int, raw: Any, digest: Any) -> tuple[str | None, Any]:
        """``(None, record)`` for a sound stored record, else ``(why, None)``."""
        if not isinstance(raw, bytes):
            return "not text", None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            return "not UTF-8 text", None
        try:
            record = _strict_json(text)
        except _NotFinite:
            return "holds a value that is not finite", None
        except ValueError:
            return "not JSON", None
        if not isinstance(record, dict):
            return f"a JSON {type(record).__name__}, not an object", None
        if digest is None:
            if self.format >= 2:
                return "no checksum", None
        elif not isinstance(digest, bytes) or digest.decode("ascii", "replace") != checksum(raw):
            return "checksum mismatch", None
        if self.validate is not None:
            why = self.validate(index, record)
            if why:
                return why, None
        return None, record

    def _rows(self) -> list[tuple[int, dict[str, Any]]]:
        """The sound records ``(index, record)`` by index; the damaged ones are named once."""
        try:
            rows = self._db.execute(
                "SELECT r.idx, CAST(r.record AS BLOB), c.sha256 FROM runs AS r "
                "LEFT JOIN checksums AS c ON c.idx = r.idx ORDER BY r.idx"
            ).fetchall()
        except sqlite3.Error as exc:
            raise self._unreadable(exc) from None
        out = []
        for idx, raw, digest in rows:
            if not isinstance(idx, int):
                continue
            why, record = self._why_damaged(idx, raw, digest)
            if why is None:
                self.damaged.pop(idx, None)
                out.append((idx, record))
            elif idx not in self.damaged:
                self.damaged[idx] = why
                _warn(
                    f"store {str(self.path)!r}: record {idx} is damaged ({why}); "
                    "it will be run again"
                )
        return out

    def done(self) -> set[int]:
        """Indices of the runs stored sound (a damaged record is named, and not done)."""
        return {i for i, _ in self._rows()}

    def add(self, index: int, record: dict[str, Any]) -> None:
        """Commit one run; a second copy of the same index is ignored, a damaged one replaced.

        Raises
        ------
        ConfigError
            If ``index`` is not an integer in SQLite's range, or ``record``
            is not a JSON object of finite values.
        OSError
            If the commit fails (``errno.ENOSPC``: the disk is full); nothing
            of this record is kept, the records committed before are.
        """
        try:
            idx = operator.index(index)
        except TypeError:
            raise ConfigError(f"store index {index!r} must be an integer") from None
        if not INDEX_MIN <= idx <= INDEX_MAX:
            raise ConfigError(
                f"store index {idx} is outside SQLite's integer range "
                f"[-2**63, 2**63 - 1]; give a smaller index"
            )
        if not isinstance(record, dict):
            raise ConfigError(
                f"store record {idx} must be a dict (a JSON object), not {type(record).__name__}"
            )
        bad = _first_not_finite(record)
        if bad is not None:
            raise ConfigError(
                f"store record {idx}: {bad} is not finite (NaN or infinity); record an "
                "undefined value as None"
            )
        try:
            text = canonical(record)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"store record {idx} is not JSON-serializable ({exc})") from None
        raw = text.encode("utf-8")
        try:
            with self._db:
                row = self._db.execute(
                    "SELECT CAST(r.record AS BLOB), c.sha256 FROM runs AS r "
                    "LEFT JOIN checksums AS c ON c.idx = r.idx WHERE r.idx = ?",
                    (idx,),
                ).fetchone()
                if row is not None and self._why_damaged(idx, row[0], row[1])[0] is None:
                    return  # a sound copy is kept
                self._db.execute("INSERT OR REPLACE INTO runs VALUES (?, ?)", (idx, text))
                self._db.execute(
                    "INSERT OR REPLACE INTO checksums VALUES (?, ?)", (idx, checksum(raw))
                )
        except sqlite3.Error as exc:
            raise self._unwritable(exc) from None
        self.damaged.pop(idx, None)

    def records(self) -> list[dict[str, Any]]:
        """Every sound stored run, ordered by index (a damaged one is named and left out)."""
        return [r for _, r in self._rows()]

    def __len__(self) -> int:
        return len(self._rows())

    def close(self) -> None:
        """Close the database connection."""
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
