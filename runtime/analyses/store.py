"""A campaign's records in SQLite: one row per draw (or per candidate of a search), committed as
it finishes, under the campaign's identity.

SQLite (standard library, WAL journal, synchronous FULL) rather than an appended text file:
a kill at any instant leaves every committed row whole and nothing of the row being written
(there is no torn last line to repair), a row's key is the table's primary key (no row twice),
and the file says what it is a campaign of. A campaign's identity is the config's resolved
content (its TOML as parsed, so comments and layout do not count, with the URDF it names read
as a digest), the campaign's settings and the package version: not the config's path, so
``./x.toml`` and its absolute path are the same campaign and an edited file is another.

``sweep`` keeps ``draws.sqlite`` (key: draw and variant) and ``tune`` keeps ``history.sqlite``
(key: candidate). The CSV beside each (``draws.csv``, ``history.csv``) is an export of the store
(:meth:`Store.export_csv`), written whole at the end and on an interrupt, for scripts that read it.
"""

from __future__ import annotations

import csv
import hashlib
import json
import sqlite3
import tomllib
from pathlib import Path
from typing import Any, Iterable

from runtime.errors import InputError

NAME = "draws.sqlite"
SCHEMA = 2  # 2: one records table, keyed by (id, variant), for sweeps and searches alike


def config_content(config_path: str | Path) -> dict:
    """The config as its reader sees it: the parsed TOML, with a URDF and a model file it names
    replaced by the SHA-256 of that file's bytes (the arm's dynamics and the model live there)."""
    path = Path(config_path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: cannot be read as a TOML config ({exc})") from None
    for table, key in ((data.get("plant"), "urdf"), (data, "model")):
        if isinstance(table, dict) and isinstance(table.get(key), str):
            name = "plant.urdf" if key == "urdf" else key
            try:
                table[key] = {"sha256": hashlib.sha256((path.parent / table[key]).read_bytes()).hexdigest()}
            except OSError as exc:
                raise InputError(f"{path}: [{name}] cannot be read ({exc})") from None
    return data


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted keys to leaves: the identity's differences are named by these."""
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k in sorted(value):
            out.update(_flat(value[k], f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: value}


def first_difference(before: dict, now: dict) -> str:
    """The first dotted key whose value differs, as 'key was X, is Y'."""
    a, b = _flat(before), _flat(now)
    for key in sorted(a.keys() | b.keys()):
        if a.get(key, "absent") != b.get(key, "absent"):
            return f"{key} was {a.get(key, 'absent')!r}, is {b.get(key, 'absent')!r}"
    return "nothing"  # equal identities are not compared


class Store:
    """The rows of one campaign directory (``out/draws.sqlite`` by default).

    Parameters
    ----------
    out : Path
        The campaign's directory.
    identity : dict
        ``{"config": config_content(...), "settings": {...}, "version": ...}``: what the rows are
        a campaign of. A resumed store must hold the same, or it is refused naming what changed.
    expected : iterable of keys, or None
        Every key a row of the campaign can have: a stored row outside it is refused. ``None``
        accepts any key (a search whose budget a resume may change).
    resume : bool
        Continue the store in ``out``; without it an existing store is refused.
    name, export : str
        The store's file name and its CSV export's, both in ``out``.
    key : tuple of str
        The row's fields that key it: an integer id, then optionally a text variant.
    kind : str
        What the campaign is called in a refusal ("campaign", "search").
    """

    def __init__(self, out: Path, identity: dict, expected: Iterable[tuple] | None, resume: bool, *,
                 name: str = NAME, export: str = "draws.csv", key: tuple[str, ...] = ("draw", "variant"),
                 kind: str = "campaign"):
        if not 1 <= len(key) <= 2:
            raise ValueError(f"key must name an id and optionally a variant, got {key!r}")
        self.path, self.key = out / name, key
        self.expected = None if expected is None else set(expected)
        existed = self.path.exists()
        if existed and not resume:
            raise InputError(f"{out} holds a {kind} ({name}): pass --resume to continue it, or choose another --out")
        if not existed and not resume and (out / export).exists():
            raise InputError(f"{out / export} exists: pass --resume to continue it, or choose another --out")
        if not existed and resume and (out / export).exists():
            raise InputError(f"--resume: {out} holds a {export} without its {name} (an older version's, or a "
                             "copy): it cannot be told whole from torn; use a new --out")
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("CREATE TABLE IF NOT EXISTS campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            self._db.execute("CREATE TABLE IF NOT EXISTS records (id INTEGER NOT NULL, variant TEXT NOT NULL, "
                             "row TEXT NOT NULL, PRIMARY KEY (id, variant))")
            stored = dict(self._db.execute("SELECT key, value FROM campaign").fetchall())
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{self.path} is damaged ({exc}): use a new --out") from None
        payload = json.dumps({"schema": SCHEMA, **identity}, sort_keys=True)
        if "identity" not in stored:  # a new store, or one killed before its identity was committed
            if self._count() and existed:
                raise InputError(f"{self.path} holds rows but no identity: use a new --out")
            self._db.execute("INSERT OR REPLACE INTO campaign VALUES ('identity', ?)", (payload,))
        elif stored["identity"] != payload:
            before = json.loads(stored["identity"])
            raise InputError(f"--resume: {out} holds another {kind}: "
                             f"{first_difference(before, json.loads(payload))}; pass the same config and "
                             "settings, or use a new --out")
        strays = sorted(k for k in self.done() if self.expected is not None and k not in self.expected)
        if strays:
            raise InputError(f"--resume: {self.path} holds rows this {kind} cannot have: "
                             f"{', '.join('/'.join(map(str, k)) for k in strays[:5])}; use a new --out")

    def _count(self) -> int:
        return self._db.execute("SELECT COUNT(*) FROM records").fetchone()[0]

    def _key(self, id_: int, variant: str) -> tuple:
        return (id_, variant) if len(self.key) == 2 else (id_,)

    def done(self) -> set[tuple]:
        """The keys of the stored rows."""
        return {self._key(i, v) for i, v in self._db.execute("SELECT id, variant FROM records")}

    def add(self, row: dict) -> None:
        """Commit one row (durable when this returns). A second row of one key is an error."""
        key = self._key(int(row[self.key[0]]), str(row[self.key[1]]) if len(self.key) == 2 else "")
        if self.expected is not None and key not in self.expected:
            raise ValueError(f"{self.key[0]} {key if len(key) == 2 else key[0]} is not one of this campaign's")
        self._db.execute("INSERT INTO records VALUES (?, ?, ?)", (key[0], key[1] if len(key) == 2 else "",
                                                                 json.dumps(row)))

    def rows(self) -> list[dict]:
        """Every stored row, by its key, with its values as they were added."""
        return [json.loads(r) for (r,) in self._db.execute("SELECT row FROM records ORDER BY id, variant")]

    def export_csv(self, path: Path, columns: list[str]) -> Path:
        """The CSV export: every row, by its key, written whole or not at all."""
        from runtime.outputs import atomic_path  # the store alone stays light to import (a killed writer's test)

        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, restval="", extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.rows())
        return path

    def close(self) -> None:
        self._db.close()
