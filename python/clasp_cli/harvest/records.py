"""A harvest session's records in SQLite (`runs/harvest/<name>/session.db`).

Written as the session goes and committed at once (WAL journal), so that a crash or a kill
loses nothing already recorded; gripper samples are committed once per gripper cycle and
every second within one. A write that fails (the disk full) is one RecordsError, once: what
was committed stays, and later writes are skipped rather than failing the safe stop again."""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

from ..errors import InputError, RecordsError
from .coverage import COVERAGE_FIELDS

SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (id INTEGER PRIMARY KEY, name TEXT, site TEXT, backend TEXT, seed INTEGER,
    args TEXT, started_wall REAL, ended_wall REAL, sim_seconds REAL, summary TEXT, last_wall REAL);
CREATE TABLE IF NOT EXISTS stops (session INTEGER, stop INTEGER, t_start REAL, t_end REAL, detections INTEGER,
    candidates INTEGER, feasible INTEGER, rejected TEXT, PRIMARY KEY (session, stop));
CREATE TABLE IF NOT EXISTS clusters (session INTEGER, stop INTEGER, k INTEGER, candidate TEXT, truth_cluster INTEGER,
    outcome TEXT, reason TEXT, centroid_err_mm REAL, axis_err_deg REAL, length_mm REAL, width_mm REAL,
    beta_deg REAL, gamma_deg REAL, mature_total INTEGER, mature_harvested INTEGER, immature_total INTEGER,
    immature_detached INTEGER, t_start REAL, t_end REAL, perception_s REAL, motion_s REAL, gripping_s REAL,
    transit_s REAL, arm_contacts INTEGER, max_arm_contact_n REAL, collateral_mature INTEGER,
    collateral_immature INTEGER, approach_replans INTEGER, PRIMARY KEY (session, stop, k));
CREATE TABLE IF NOT EXISTS attempts (session INTEGER, stop INTEGER, k INTEGER, t_start REAL, t_end REAL,
    termination TEXT, grasped INTEGER, transitions TEXT);
CREATE TABLE IF NOT EXISTS transitions (session INTEGER, t REAL, stop INTEGER, k INTEGER, source TEXT, target TEXT,
    outcome TEXT, cause TEXT);
CREATE TABLE IF NOT EXISTS gripper_samples (session INTEGER, stop INTEGER, k INTEGER, t REAL, state TEXT,
    current_l_ma REAL, current_r_ma REAL, threshold_l_ma REAL, threshold_r_ma REAL, closure_l REAL,
    closure_r REAL, band_m_s REAL);
CREATE TABLE IF NOT EXISTS images (session INTEGER, stop INTEGER, k INTEGER, t REAL, camera TEXT, path TEXT);
CREATE TABLE IF NOT EXISTS coverage (session INTEGER, stop INTEGER, clusters_in_reach INTEGER,
    clusters_missed INTEGER, mature_in_reach INTEGER, mature_harvested_in_reach INTEGER, PRIMARY KEY (session, stop));
"""
CANOPY_FIELDS = ("arm_contacts", "max_arm_contact_n", "collateral_mature", "collateral_immature")
CLUSTER_FIELDS = (
    "candidate",
    "truth_cluster",
    "outcome",
    "reason",
    "centroid_err_mm",
    "axis_err_deg",
    "length_mm",
    "width_mm",
    "beta_deg",
    "gamma_deg",
    "mature_total",
    "mature_harvested",
    "immature_total",
    "immature_detached",
    "t_start",
    "t_end",
    "perception_s",
    "motion_s",
    "gripping_s",
    "transit_s",
    *CANOPY_FIELDS,
    "approach_replans",
)


class SessionRecords:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.db = sqlite3.connect(self.path)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(SCHEMA)
        # a database of an earlier version lacks the columns added since
        added = (("sessions", "last_wall"), ("clusters", "transit_s"), ("clusters", "approach_replans"))
        added += tuple(("clusters", c) for c in CANOPY_FIELDS)
        for table, column in added:
            if column not in {row[1] for row in self.db.execute(f"PRAGMA table_info({table})")}:
                self.db.execute(f"ALTER TABLE {table} ADD COLUMN {column} REAL")
        self.db.commit()
        self.session: int | None = None
        self.failed: str | None = None  # why writing stopped
        self._fill = False

    def _write(self, sql: str, params, many: bool = False):
        """One write committed at once, with the wall time of this last write (a session killed
        before its end ran until then)."""
        if self.failed:
            return None
        try:
            if self._fill:
                self._fill = False
                pages = self.db.execute("PRAGMA page_count").fetchone()[0]
                self.db.execute(f"PRAGMA max_page_count={int(pages)}")
            cur = (self.db.executemany if many else self.db.execute)(sql, params)
            if self.session is not None:
                self.db.execute("UPDATE sessions SET last_wall=? WHERE id=?", (time.time(), self.session))
            self.db.commit()
            return cur
        except sqlite3.Error as exc:
            self.failed = str(exc)
            try:
                self.db.rollback()
            except sqlite3.Error:
                pass
            raise RecordsError(f"cannot record to {self.path}: {exc}; what was recorded before is kept") from None

    def fill(self) -> None:
        """The disk full from the next write on, as SQLite meets it (SQLITE_FULL on the next
        page it needs): the fault matrix's `disk-full`. Any thread may ask; the connection's
        own thread applies it."""
        self._fill = True

    def close(self) -> None:
        try:
            self.db.commit()
        except sqlite3.Error:
            pass
        self.db.close()

    def begin(self, name: str, site: str, backend: str, seed: int, args: dict, wall: float) -> None:
        cur = self._write(
            "INSERT INTO sessions (name, site, backend, seed, args, started_wall) VALUES (?,?,?,?,?,?)",
            (name, site, backend, seed, json.dumps(args), wall),
        )
        self.session = cur.lastrowid

    def end(self, wall: float, sim_seconds: float, summary: dict) -> None:
        self._write(
            "UPDATE sessions SET ended_wall=?, sim_seconds=?, summary=? WHERE id=?",
            (wall, sim_seconds, json.dumps(summary), self.session),
        )

    def coverage(self, stop: int, row: dict) -> None:
        self._write(
            "INSERT OR REPLACE INTO coverage VALUES (?,?,?,?,?,?)",
            (self.session, stop, *(row[k] for k in COVERAGE_FIELDS)),
        )

    def stop(
        self,
        stop: int,
        t_start: float,
        t_end: float | None,
        detections: int,
        candidates: int,
        feasible: int,
        rejected: list,
    ) -> None:
        self._write(
            "INSERT OR REPLACE INTO stops VALUES (?,?,?,?,?,?,?,?)",
            (self.session, stop, t_start, t_end, detections, candidates, feasible, json.dumps(rejected)),
        )

    def cluster(self, stop: int, k: int, row: dict) -> None:
        values = [json.dumps(row[f]) if f == "candidate" else row.get(f) for f in CLUSTER_FIELDS]
        self._write(
            f"INSERT OR REPLACE INTO clusters VALUES (?,?,?,{','.join('?' * len(CLUSTER_FIELDS))})",
            (self.session, stop, k, *values),
        )

    def attempt(
        self, stop: int, k: int, t_start: float, t_end: float, termination: str, grasped: bool, transitions: list
    ) -> None:
        self._write(
            "INSERT INTO attempts VALUES (?,?,?,?,?,?,?,?)",
            (self.session, stop, k, t_start, t_end, termination, int(grasped), json.dumps(transitions)),
        )

    def transition(
        self, t: float, stop: int, k: int | None, source: str, target: str, outcome: str, cause: str
    ) -> None:
        self._write(
            "INSERT INTO transitions VALUES (?,?,?,?,?,?,?,?)",
            (self.session, t, stop, k, source, target, outcome, cause),
        )

    def gripper_samples(self, stop: int, k: int, rows: list[tuple]) -> None:
        self._write(
            "INSERT INTO gripper_samples VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
            [(self.session, stop, k, *r) for r in rows],
            many=True,
        )

    def image(self, stop: int, k: int | None, t: float, camera: str, path: str) -> None:
        self._write("INSERT INTO images VALUES (?,?,?,?,?,?)", (self.session, stop, k, t, camera, path))


def read_session(path: Path) -> dict:
    """Everything a report needs from a session database (the last session in it)."""
    path = Path(path)
    if path.is_dir():
        path = path / "session.db"
    if not path.is_file():
        raise InputError(f"{path}: no session database here")
    try:
        # as a URI with the path percent-encoded: a '#' or '?' in a folder's name is not SQLite's
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        db.row_factory = sqlite3.Row
        s = db.execute("SELECT * FROM sessions ORDER BY id DESC LIMIT 1").fetchone()
    except sqlite3.DatabaseError as exc:
        raise InputError(f"{path}: not a harvest session database ({exc})") from None
    if s is None:
        raise InputError(f"{path}: the database holds no session")
    sid = s["id"]

    def rows(table: str, order: str) -> list[dict]:
        return [dict(r) for r in db.execute(f"SELECT * FROM {table} WHERE session=? ORDER BY {order}", (sid,))]

    out = {
        "session": dict(s),
        "stops": rows("stops", "stop"),
        "clusters": rows("clusters", "stop, k"),
        "attempts": rows("attempts", "t_start"),
        "transitions": rows("transitions", "rowid"),
        "gripper_samples": rows("gripper_samples", "rowid"),
        # a database of an earlier version has no coverage table
        "coverage": rows("coverage", "stop") if _has_table(db, "coverage") else [],
    }
    db.close()
    for c in out["clusters"]:
        c["candidate"] = json.loads(c["candidate"]) if c["candidate"] else None
        for key in ("transit_s", "approach_replans", *CANOPY_FIELDS):
            c.setdefault(key, None)  # a database of an earlier version
    return out


def _has_table(db: sqlite3.Connection, name: str) -> bool:
    return db.execute("SELECT 1 FROM sqlite_master WHERE type='table' AND name=?", (name,)).fetchone() is not None
