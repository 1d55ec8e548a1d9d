"""Atomic file writes and checked reads.

Writes go to a temp file in the target folder, then a rename, so a crash
never leaves a half-written result behind. A process killed between the two
leaves its temp file; the next write of the same file removes such
leftovers (the writer's pid is in the name, so only files of processes that
are gone are removed).
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

# Temp files this process is writing now (never removed as leftovers).
_ACTIVE: set[str] = set()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists but is not ours, or cannot tell: keep its file
    return True


def remove_stale_temps(path) -> list[Path]:
    """Remove temp files of ``path`` left by writers that died mid-write
    (``.<name>.<pid>.<random>.tmp`` with no live process ``pid``; older
    ``.<name>.<random>.tmp`` files without a pid are removed too)."""
    path = Path(path)
    removed = []
    try:
        candidates = list(path.parent.glob(f".{path.name}.*.tmp"))
    except OSError:
        return removed
    for tmp in candidates:
        if str(tmp) in _ACTIVE:
            continue
        middle = tmp.name[len(path.name) + 2 : -len(".tmp")]
        pid_text = middle.split(".", 1)[0]
        if pid_text.isdigit() and "." in middle:
            pid = int(pid_text)
            if pid == os.getpid() or _pid_alive(pid):
                continue
        try:
            tmp.unlink()
            removed.append(tmp)
        except OSError:
            pass
    return removed


def _atomic(path, write, mode):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
    _ACTIVE.add(tmp)
    try:
        with os.fdopen(fd, mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp makes the file private (0600); give it the usual mode.
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    finally:
        _ACTIVE.discard(tmp)
    return path


def atomic_write_text(path, text: str) -> Path:
    return _atomic(path, lambda f: f.write(text), "w")


def atomic_write_bytes(path, data: bytes) -> Path:
    return _atomic(path, lambda f: f.write(data), "wb")


def atomic_savez(path, **arrays) -> Path:
    """``np.savez_compressed`` to ``path`` atomically (plain arrays only)."""
    import numpy as np

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


class StateError(ValueError):
    """A saved file udqd cannot take back: unreadable, of another format,
    missing an entry, or at odds with itself or with what it is opened
    with. A ``ValueError``, so code that catches those still catches it."""


def load_npz(path, what: str) -> dict:
    """All arrays of an ``.npz`` file (no pickle), read eagerly.

    A file that is missing raises ``FileNotFoundError``; one that is
    truncated, damaged or not an npz raises :class:`StateError` naming the file
    and what is wrong (never a raw ``BadZipFile``, ``zlib.error`` or
    ``EOFError``)."""
    import numpy as np

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no {what} at {path}")
    try:
        f = np.load(path, allow_pickle=False)
        if not hasattr(f, "files"):
            raise ValueError("it holds a single array, not an npz archive")
        with f:
            return {k: f[k] for k in f.files}
    except MemoryError:
        raise
    except Exception as exc:  # BadZipFile, zlib.error, EOFError, OSError, ...
        raise StateError(f"{path} is not a readable {what}: {type(exc).__name__}: {exc}") from None


def atomic_savefig(fig, path, **kwargs) -> Path:
    path = Path(path)
    fmt = kwargs.pop("format", path.suffix.lstrip(".") or "png")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, **kwargs)
    return atomic_write_bytes(path, buf.getvalue())
