"""An embedded result store (SQLite) that lets an interrupted study resume.

A store file belongs to one study configuration, saved in it as canonical
JSON. Each finished run is committed as its own transaction, so a killed
process or a lost worker loses at most the runs still in flight; reopening the
store with the same configuration returns the indices already done, and
:meth:`ResultStore.add` ignores a second copy of an index, so no run is ever
counted twice.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

from drrs.errors import ConfigError


def canonical(config: dict[str, Any]) -> str:
    """Canonical JSON of a configuration (sorted keys, no spaces)."""
    return json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)


class ResultStore:
    """Runs of one study, keyed by their index, in an SQLite file.

    Parameters
    ----------
    path : str or Path
        The store file; created if missing.
    config : dict
        The study's configuration (JSON-serializable). An existing store made
        for another configuration is refused.

    Raises
    ------
    ConfigError
        If the file exists with a different configuration, or is not a store.
    """

    def __init__(self, path: str | Path, config: dict[str, Any]) -> None:
        self.path = Path(path)
        self.config = config
        text = canonical(config)
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS runs (idx INTEGER PRIMARY KEY, record TEXT NOT NULL)"
            )
            row = self._db.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
            if row is None:
                with self._db:
                    self._db.execute("INSERT INTO meta VALUES ('config', ?)", (text,))
            elif row[0] != text:
                old = json.loads(row[0])
                keys = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
                self._db.close()
                raise ConfigError(
                    f"store {str(self.path)!r} holds a study with a different configuration "
                    f"(differs in: {', '.join(keys)}); resume with the same options, or give "
                    "a new store file"
                )
        except sqlite3.DatabaseError as exc:
            raise ConfigError(f"{str(self.path)!r} is not a drrs result store ({exc})") from None

    def done(self) -> set[int]:
        """Indices of the runs already stored."""
        return {int(r[0]) for r in self._db.execute("SELECT idx FROM runs")}

    def add(self, index: int, record: dict[str, Any]) -> None:
        """Commit one run; a second copy of the same index is ignored."""
        with self._db:
            self._db.execute(
                "INSERT OR IGNORE INTO runs VALUES (?, ?)",
                (int(index), json.dumps(record, sort_keys=True, allow_nan=False)),
            )

    def records(self) -> list[dict[str, Any]]:
        """Every stored run, ordered by index."""
        rows = self._db.execute("SELECT record FROM runs ORDER BY idx").fetchall()
        return [json.loads(r[0]) for r in rows]

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def close(self) -> None:
        """Close the database connection."""
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
