"""The results of a sweep directory: one SQLite database, one writer at a time, CSV as an export.

`results.sqlite` holds the sweep's spec (seed, env configuration, env id) and one row per
(policy, cell), keyed by the cell's exact values: a row can be neither duplicated nor half
written (every task's rows are one transaction), and a crash loses at most the tasks that were
running. A writer holds an exclusive lock on `.lock` for as long as it runs (the kernel drops it
when the process dies), so a second sweep into the same directory is refused at once instead of
interleaving with the first. `results.csv` and `sweep.json` are exports for people and other
tools, each replaced atomically.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import json
import math
import os
import sqlite3
import tempfile

DB = "results.sqlite"
CSV = "results.csv"
SPEC = "sweep.json"
LOCK = ".lock"
KEY = ("policy", "radius_cm", "x_cm", "y_cm", "stiffness")
STATUSES = ("ok", "overlap", "failed")
INTS = ("is_success", "phase2", "phase3_not_reached", "n_uv")
FLOATS = ("n_up", "q_e", "dx_cm", "dy_cm", "movement_cm", "push_impulse_ns", "return")
METRICS = ("phases", *INTS, *FLOATS)
FLAGS = ("is_success", "phase2", "phase3_not_reached")
COUNTS = ("n_uv", "n_up")             # n_up counts pump reversals in halves
NONNEGATIVE = ("q_e", "movement_cm", "push_impulse_ns")
COLUMNS = (*KEY, "status", *METRICS, "failure")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS spec (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS cells (
    policy TEXT NOT NULL, radius_cm REAL NOT NULL, x_cm REAL NOT NULL, y_cm REAL NOT NULL,
    stiffness REAL NOT NULL,
    status TEXT NOT NULL CHECK (status IN {STATUSES!r}),
    phases TEXT, {", ".join(f"{k} INTEGER" for k in INTS)},
    {", ".join(f'"{k}" REAL' for k in FLOATS)}, failure TEXT,
    PRIMARY KEY ({", ".join(KEY)}),
    CHECK (status != 'ok' OR ({" AND ".join(f'"{k}" IS NOT NULL' for k in METRICS)}))
);
"""


class StoreBusyError(ValueError):
    """Another process is writing into the same sweep directory."""


def atomic_write(path: str, text: str) -> None:
    """Write `text` to `path` through a temporary file in the same directory: readers see the
    old file or the new one, never a part."""
    def write(tmp):
        with open(tmp, "w", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    replace_atomically(path, write)


def write_report(out: str, stem: str, result: dict, text: str) -> None:
    """A benchmark's result as <out>/<stem>.json and its text as <out>/<stem>.md, each written
    whole (`atomic_write`): a stopped run or a full disk leaves the old files, never a part."""
    import json

    os.makedirs(out, exist_ok=True)
    atomic_write(os.path.join(out, f"{stem}.json"), json.dumps(result, indent=2))
    atomic_write(os.path.join(out, f"{stem}.md"), text)


def save_figure(fig, path: str, **savefig_kwargs) -> None:
    """`fig.savefig` as `atomic_write` writes: a full disk leaves the old file or none, never a
    truncated image (the format is the path's extension)."""
    fmt = os.path.splitext(path)[1][1:]
    replace_atomically(path, lambda tmp: fig.savefig(tmp, format=fmt, **savefig_kwargs))


def replace_atomically(path: str, write) -> None:
    """`write(tmp)` into a temporary file beside `path`, then the file renamed over `path`;
    on any error the temporary file goes and `path` is left as it was."""
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=os.path.basename(path) + ".", suffix=".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would hide the export from other users
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def out_or_temporary(out: str | None, name: str) -> str:
    """`out`, or where a script names none a new temporary folder (said on stderr), so that no
    run writes over the committed results by default."""
    if out is not None:
        return out
    import sys

    out = tempfile.mkdtemp(prefix=f"fluidgrip-{name}-")
    print(f"results go to {out} (--out names the folder, e.g. benchmarks)", file=sys.stderr)
    return out


def check_row(row: dict) -> None:
    """ValueError where a row could not be stored as it is: an unknown status, a cell's value
    that is no finite number, an `ok` row without a finite value for every metric."""
    if row.get("status") not in STATUSES:
        raise ValueError(f"row status must be one of {STATUSES}, got {row.get('status')!r}")
    if not isinstance(row.get("policy"), str):
        raise ValueError(f"row policy must be a name, got {row.get('policy')!r}")
    for k in KEY[1:]:
        if not _finite(row[k]):
            raise ValueError(f"row {k} must be a finite number, got {row[k]!r}")
    if row["status"] == "ok":
        for k in (*INTS, *FLOATS):
            v = row.get(k)
            if not _finite(v):
                raise ValueError(f"an 'ok' row needs a finite {k}, got {v!r}")
        for k in FLAGS:
            if row[k] not in (0, 1):
                raise ValueError(f"row {k} must be 0 or 1, got {row[k]!r}")
        for k in COUNTS:
            if row[k] < 0 or 2 * row[k] != int(2 * row[k]):
                raise ValueError(f"row {k} must be a count >= 0, got {row[k]!r}")
        for k in NONNEGATIVE:
            if row[k] < 0:
                raise ValueError(f"row {k} must be >= 0, got {row[k]!r}")


def lock_folder(out: str, what: str):
    """An exclusive lock on `out` (made if need be) for as long as the returned file stays open
    (the kernel drops it when the process dies); StoreBusyError at once if another process holds
    it, so that two `what`s never mix their results in one folder."""
    try:
        os.makedirs(out, exist_ok=True)
        fh = open(os.path.join(out, LOCK), "a")  # noqa: SIM115 - held open by the caller
    except OSError as exc:
        raise ValueError(f"--out {out}: cannot write there ({exc.strerror})") from None
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise StoreBusyError(f"--out {out} is being written by another {what}; wait for it "
                             "to finish or use another --out") from None
    return fh


@contextlib.contextmanager
def locked(out: str, what: str):
    """`lock_folder` for the body of a with-statement."""
    fh = lock_folder(out, what)
    try:
        yield
    finally:
        fh.close()


class ResultsStore:
    """`ResultsStore(out, write=True)` locks `out` for this process (StoreBusyError if another
    holds it); `write=False` only reads (SQLite keeps a reader consistent with a writer)."""

    def __init__(self, out: str, write: bool = False):
        self.out = out
        self.path = os.path.join(out, DB)
        self._lock = None
        if write:
            self._lock = lock_folder(out, "sweep")
        elif not os.path.isfile(self.path):
            raise FileNotFoundError(f"{self.path}: no sweep results here")
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None)
            self.db.execute("PRAGMA busy_timeout = 10000")
            if write:
                self.db.executescript(_SCHEMA)
            self.db.execute("SELECT count(*) FROM cells").fetchone()
            # every page read once, so that a damaged one is refused here, not mid-sweep; the
            # rows' values are `rows()`'s to name (check_row), so CHECK constraints wait for it
            self.db.execute("PRAGMA ignore_check_constraints = 1")
            problems = [r[0] for r in self.db.execute("PRAGMA quick_check")]
            self.db.execute("PRAGMA ignore_check_constraints = 0")
            if problems != ["ok"]:
                lines = [x for x in problems[0].splitlines() if not x.startswith("***")]
                raise sqlite3.DatabaseError(f"damaged: {(lines or ['?'])[0][:120]}")
            self.spec()
        except (sqlite3.DatabaseError, ValueError) as exc:
            self.close()
            why = (str(exc).splitlines() or [type(exc).__name__])[0]
            if isinstance(exc, sqlite3.OperationalError) and "full" in why:
                raise OSError(errno.ENOSPC, why, self.path) from None
            raise ValueError(f"{self.path} is not a readable results store ({why}); move it "
                             "away to start the sweep afresh") from None

    def close(self) -> None:
        db = getattr(self, "db", None)
        if db is not None:
            db.close()
            self.db = None
        if self._lock is not None:
            self._lock.close()  # releases the flock
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ spec
    def spec(self) -> dict:
        out = {}
        for k, v in self.db.execute("SELECT key, value FROM spec"):
            if not isinstance(k, str) or not isinstance(v, str):
                raise ValueError(f"spec entry {k!r} is not a stored JSON text")
            try:
                out[k] = json.loads(v)
            except ValueError as exc:
                raise ValueError(f"spec entry {k!r} is not JSON ({exc})") from None
        return out

    def check_spec(self, spec: dict, fixed: tuple[str, ...]) -> None:
        """Refuse a run whose `fixed` entries differ from the stored ones; store the rest."""
        old = self.spec()
        for k in fixed:
            if k in old and old[k] != spec[k]:
                raise ValueError(f"--out {self.out} holds a sweep with {k}={old[k]!r}, this run "
                                 f"has {k}={spec[k]!r}; use another --out")
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany("INSERT OR REPLACE INTO spec VALUES (?, ?)",
                                [(k, json.dumps(v)) for k, v in spec.items()])

    # ------------------------------------------------------------------ rows
    def keys(self) -> set[tuple]:
        return set(self.db.execute(f"SELECT {', '.join(KEY)} FROM cells"))

    def add(self, rows: list[dict]) -> int:
        """Store rows in one transaction; a cell already stored keeps its row (the episode is a
        function of the cell and the seed, so a repeat is the same row). Returns the rows added.
        """
        for r in rows:
            check_row(r)
        cols = ", ".join(f'"{c}"' for c in COLUMNS)
        marks = ", ".join("?" for _ in COLUMNS)
        before = self.db.total_changes
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany(f"INSERT INTO cells ({cols}) VALUES ({marks}) "
                                "ON CONFLICT DO NOTHING",
                                [tuple(r.get(c) for c in COLUMNS) for r in rows])
        return self.db.total_changes - before

    def rows(self) -> list[dict]:
        """Every row, each checked (`check_row`): a ValueError names the file and the first
        row that is not as a sweep writes it, before anything is exported or drawn."""
        have = [r[1] for r in self.db.execute("PRAGMA table_info(cells)")]
        if missing := [c for c in COLUMNS if c not in have]:
            # SQLite would read a quoted missing column as a string literal
            raise ValueError(f"{self.path}: the cells table lacks the columns {missing}; not "
                             "a store that a sweep wrote")
        cols = ", ".join(f'"{c}"' for c in COLUMNS)
        cur = self.db.execute(f"SELECT rowid, {cols} FROM cells ORDER BY {', '.join(KEY)}")
        out = []
        for rowid, *values in cur:
            row = dict(zip(COLUMNS, values, strict=True))
            try:
                check_row(row)
            except ValueError as exc:
                raise ValueError(f"{self.path}: row {rowid} ({row['policy']!r}): {exc}") from None
            out.append(row)
        return out

    # ------------------------------------------------------------------ exports
    def export(self) -> str:
        """results.csv and sweep.json from the database, each replaced atomically."""
        lines = []

        class _Buf:
            def write(self, s):
                lines.append(s)

        w = csv.DictWriter(_Buf(), fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in self.rows():
            w.writerow({k: ("" if v is None else repr(v) if isinstance(v, float) else v)
                        for k, v in r.items()})
        path = os.path.join(self.out, CSV)
        atomic_write(path, "".join(lines))
        atomic_write(os.path.join(self.out, SPEC), json.dumps(self.spec(), indent=2) + "\n")
        return path


def read_csv(path: str) -> list[dict]:
    """Rows of an exported results.csv, typed. A malformed line is an error naming its line
    number, never dropped; a cell that appears twice is an error too."""
    rows, seen = [], {}
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or tuple(reader.fieldnames) != COLUMNS:
            raise ValueError(f"{path}:1: the header must be {','.join(COLUMNS)}, got "
                             f"{','.join(reader.fieldnames or [])!r}")
        for raw in reader:
            line = reader.line_num
            try:
                if None in raw or any(raw.get(k) is None for k in COLUMNS):
                    raise ValueError(f"{len(COLUMNS)} fields expected")
                row = typed(raw)
                check_row(row)
            except ValueError as exc:
                raise ValueError(f"{path}:{line}: malformed row ({exc})") from None
            key = tuple(row[k] for k in KEY)
            if key in seen:
                raise ValueError(f"{path}:{line}: the cell of line {seen[key]} again")
            seen[key] = line
            rows.append(row)
    return rows


def typed(raw: dict) -> dict:
    row = {"policy": raw["policy"], "status": raw["status"], "phases": raw["phases"] or None,
           "failure": raw["failure"] or None}
    for k in KEY[1:]:
        row[k] = float(raw[k])
    for k in INTS:
        row[k] = int(raw[k]) if raw[k] != "" else None
    for k in FLOATS:
        row[k] = float(raw[k]) if raw[k] != "" else None
    return row
