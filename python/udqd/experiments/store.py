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
                self._rows = pd.read_parquet(self.path).to_dict("records")
            else:
                self._rows = []
        return self._rows

    def done_keys(self) -> set:
        """Keys of the runs already in the file."""
        return {r["run_key"] for r in self._load()}

    def add(self, row: dict):
        """Append one finished run and rewrite the file atomically."""
        import pandas as pd

        rows = self._load()
        rows.append(dict(row))
        buf = io.BytesIO()
        pd.DataFrame(rows).to_parquet(buf, index=False, engine="pyarrow")
        self.directory.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.path, buf.getvalue())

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
