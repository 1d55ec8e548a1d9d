"""Results as data: one Parquet row per finished run, keyed by its settings.

All experiments of one output folder share ``runs.parquet``, so runs that
two experiments have in common (Table 1's runs are part of the mutation
sweep) are run once. The file is rewritten atomically (temp + rename) after
every finished run, so a kill loses at most the runs in flight; a lock file
keeps two commands from writing the same folder at once.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

from .._io import atomic_write_bytes

FILENAME = "runs.parquet"
#: Columns every stored run has (what the summaries and reports read).
REQUIRED_COLUMNS = ("run_key", "correct", "incorrect", "drift")
#: The metrics' ranges: correct % and incorrect % of the archive's cells, the
#: median drift (NaN where no model was fitted, as for ``none``).
METRIC_BOUNDS = {"correct": (0.0, 100.0, False), "incorrect": (0.0, 100.0, False), "drift": (0.0, 1.0, True)}


def check_rows(df, where) -> None:
    """A ``ValueError`` naming ``where`` when ``df`` lacks a required column,
    has a run key twice or a metric out of its range (NaN, 1e308, ...)."""
    import numpy as np

    if not len(df):
        return
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{where}: not a udqd results store: no {', '.join(missing)} column(s) "
                         f"(it has {', '.join(map(str, df.columns[:8]))})")
    if df["run_key"].duplicated().any():
        raise ValueError(f"{where}: run {df['run_key'][df['run_key'].duplicated()].iloc[0]!r} is stored twice")
    for col, (lo, hi, nan_ok) in METRIC_BOUNDS.items():
        try:
            v = df[col].to_numpy(dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: column {col!r} must be numbers") from None
        bad = ~((v >= lo) & (v <= hi)) & ~(np.isnan(v) if nan_ok else False)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{where}: run {df['run_key'].iloc[i]!r} has {col} = {float(v[i])!r}, outside "
                             f"[{lo:g}, {hi:g}]" + (" (or NaN)" if nan_ok else ""))


class RunStore:
    """The finished runs of one output folder.

    >>> store = RunStore("udqd-out/experiments")
    >>> store.done_keys()            # run keys already finished
    >>> store.add(row)               # append one row and rewrite the file
    >>> store.rows(keys)             # a DataFrame of the requested runs only
    """

    def __init__(self, directory):
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise RuntimeError("the experiments' results need pyarrow: pip install 'udqd[experiments]'") from None
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise ValueError(f"--out {self.directory} is a file, not a folder")
        self.path = self.directory / FILENAME
        self._rows = None
        self._lock = None

    # -- locking ---------------------------------------------------------------

    def lock(self):
        """Hold the folder for this process (raises RuntimeError when another
        command holds it). Released by :meth:`unlock` or at exit."""
        self.directory.mkdir(parents=True, exist_ok=True)
        f = open(self.directory / ".lock", "w")
        try:
            import fcntl

            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # not POSIX: no lock, documented
            pass
        except OSError:
            f.close()
            raise RuntimeError(f"{self.directory} is in use by another udqd experiment") from None
        self._lock = f
        return self

    def unlock(self):
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def __enter__(self):
        return self.lock()

    def __exit__(self, *exc):
        self.unlock()

    # -- rows ------------------------------------------------------------------

    def _load(self):
        import pandas as pd

        if self._rows is None:
            if self.path.exists():
                try:
                    df = pd.read_parquet(self.path)
                except (OSError, ValueError) as exc:  # pyarrow's errors for a file that is not Parquet
                    raise ValueError(f"{self.path}: not a Parquet results store ({exc})") from None
                check_rows(df, self.path)
                self._rows = df.to_dict("records")
            else:
                self._rows = []
        return self._rows

    def done_keys(self) -> set:
        """Keys of the runs already in the file."""
        return {r["run_key"] for r in self._load()}

    def add(self, row: dict):
        """Append one finished run and rewrite the file atomically."""
        self.extend([row])

    def extend(self, new_rows):
        """Append several finished rows (a job's steps) and rewrite the file
        atomically once: all of them or none reach it."""
        import pandas as pd

        rows = self._load()
        new_rows = [dict(r) for r in new_rows]
        df = pd.DataFrame(rows + new_rows)
        check_rows(df, "the new rows" if len(new_rows) > 1 else "the new row")  # a bad row never reaches the file
        buf = io.BytesIO()
        df.to_parquet(buf, index=False, engine="pyarrow")
        self.directory.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.path, buf.getvalue())
        rows.extend(new_rows)  # only once the file holds them

    def rows(self, keys=None):
        """The stored rows as a DataFrame; with ``keys``, only those runs
        (the settings a summary asked for: other settings never mix in)."""
        import pandas as pd

        df = pd.DataFrame(self._load())
        if keys is not None:
            keys = set(keys)
            df = df[df["run_key"].isin(keys)] if len(df) else df
        return df.reset_index(drop=True)

    def __len__(self) -> int:
        return len(self._load())

    def __repr__(self) -> str:
        return f"RunStore({os.fspath(self.directory)!r}, runs={len(self)})"
