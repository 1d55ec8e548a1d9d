"""XFOIL (Drela's panel method with a coupled boundary layer) as child processes.

Each shape runs in its own ``xfoil`` process, with a timeout, in a
temporary folder, several at once (a thread pool of subprocesses, one per
core by default): XFOIL can die on a shape (a floating-point trap, a
segfault) or loop, and then only that shape fails, with its reason kept,
never the host process.

Debian's ``xfoil`` package traps floating-point exceptions (its main
program calls ``_gfortran_set_fpe``) and dies with SIGFPE even on
``naca 2412`` at α 2.7°, Re 1e6. A shared library whose only content is a
no-op ``_gfortran_set_fpe``, preloaded (``LD_PRELOAD``), turns the traps
off; XFOIL then runs as other builds do. :func:`fpe_shim` builds it once
with the system's C compiler into the user's cache folder.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Why a shape has no XFOIL result (``Polar.status``); 0 is a converged result.
STATUS = {0: "converged", 1: "not converged", 2: "timeout", 3: "crashed", 4: "no output", 5: "not run"}
CONVERGED, NOT_CONVERGED, TIMEOUT, CRASHED, NO_OUTPUT, NOT_RUN = range(6)

_SHIM_SOURCE = "/* no-op: keeps gfortran's floating-point traps off (see udqd.tasks.airfoil.xfoil) */\n" \
               "void _gfortran_set_fpe(int v) { (void)v; }\n"


class XfoilNotFound(RuntimeError):
    """XFOIL is not installed (or not where it was said to be)."""


def find_xfoil(executable: str | None = None) -> str:
    """The path of the XFOIL executable (``executable``, else ``xfoil`` on
    PATH), or :class:`XfoilNotFound` naming the package that provides it."""
    name = executable or "xfoil"
    path = shutil.which(name)
    if path is None:
        raise XfoilNotFound(
            f"XFOIL was not found ({name!r} is not an executable on PATH). Install it: on Debian or Ubuntu "
            "`apt-get install xfoil` (the package 'xfoil'), elsewhere build XFOIL 6.99 from "
            "https://web.mit.edu/drela/Public/web/xfoil/ and pass its path as xfoil=...; or use "
            "solver='neuralfoil'")
    return path


def cache_dir() -> Path:
    """udqd's folder in the user's cache (``$XDG_CACHE_HOME/udqd``, else ``~/.cache/udqd``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "udqd"


def _compiler() -> str | None:
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand:
            found = shutil.which(cand.split()[0])
            if found:
                return found
    return None


def fpe_shim(directory: Path | None = None) -> Path:
    """The no-op ``_gfortran_set_fpe`` library, built once with the system's C
    compiler (``$CC``, else ``cc``, ``gcc`` or ``clang``) into ``directory``
    (default :func:`cache_dir`). Built to a temporary name and renamed, so a
    half-written library is never used, and two processes building it at once
    both end with a whole one."""
    if not sys.platform.startswith("linux"):
        raise RuntimeError("the XFOIL floating-point shim is a Linux shared library (LD_PRELOAD); "
                           "pass fpe_shim=False on other systems")
    directory = Path(directory) if directory is not None else cache_dir()
    tag = hashlib.sha256(_SHIM_SOURCE.encode()).hexdigest()[:12]
    target = directory / f"xfoil-fpe-shim-{tag}.so"
    if target.is_file():
        return target
    cc = _compiler()
    if cc is None:
        raise RuntimeError(
            "XFOIL from Debian traps floating-point exceptions and needs a small preloaded library to run; "
            "building it needs a C compiler, and none was found (set CC, or install one: `apt-get install gcc`). "
            "With an XFOIL build that does not trap, pass fpe_shim=False.")
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        src = Path(tmp) / "shim.c"
        src.write_text(_SHIM_SOURCE)
        out = Path(tmp) / "shim.so"
        run = subprocess.run([cc, "-shared", "-fPIC", "-O2", "-o", str(out), str(src)],
                             capture_output=True, text=True, timeout=120)
        if run.returncode != 0 or not out.is_file():
            raise RuntimeError(f"building the XFOIL floating-point shim with {cc} failed:\n{run.stderr.strip()}")
        os.replace(out, target)
    return target


@dataclass
class Polar:
    """XFOIL's results for a batch: ``cl``, ``cd`` (NaN where it has none) and
    ``status`` (:data:`STATUS` codes), each (N,)."""

    cl: np.ndarray
    cd: np.ndarray
    status: np.ndarray

    @property
    def reasons(self) -> list[str]:
        """``status`` in words."""
        return [STATUS[int(s)] for s in self.status]


class Xfoil:
    """Runs XFOIL on outlines, one child process per shape, ``workers`` at once.

    Args:
        re, alpha, mach: the flow (Reynolds number, angle of attack in
            degrees, Mach number).
        iterations: XFOIL's ``iter`` (viscous Newton iterations).
        timeout: seconds a shape may take before its process is killed.
        workers: processes at once (default: the cores this process may use).
        executable: the XFOIL program (default ``xfoil`` on PATH).
        fpe_shim: preload the no-op ``_gfortran_set_fpe`` (needed by Debian's
            build; see :func:`fpe_shim`), or a path to such a library.
    """

    def __init__(self, *, re: float = 1e6, alpha: float = 2.7, mach: float = 0.0, iterations: int = 100,
                 timeout: float = 30.0, workers: int | None = None, executable: str | None = None,
                 fpe_shim: bool | str = True):
        self.executable = find_xfoil(executable)
        if not (np.isfinite(re) and re > 0):
            raise ValueError(f"re must be a positive number, got {re!r}")
        if not (np.isfinite(mach) and 0 <= mach < 1):
            raise ValueError(f"mach must be in [0, 1), got {mach!r}")
        if not np.isfinite(alpha):
            raise ValueError(f"alpha must be finite, got {alpha!r}")
        if not (np.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
        self.re, self.alpha, self.mach = float(re), float(alpha), float(mach)
        self.iterations = int(iterations)
        self.timeout = float(timeout)
        self.workers = int(workers) if workers else max(1, len(os.sched_getaffinity(0))
                                                       if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
        if fpe_shim is True:
            self.shim = str(globals()["fpe_shim"]())
        elif fpe_shim:
            self.shim = str(fpe_shim)
            if not os.path.isfile(self.shim):
                raise FileNotFoundError(f"fpe_shim {self.shim!r} is not a file")
        else:
            self.shim = None

    def _commands(self, ramp: bool = False) -> str:
        oper = [f"visc {self.re:.6g}", f"iter {self.iterations}"]
        if self.mach > 0:
            oper.append(f"mach {self.mach:.6g}")
        # A warm start: the boundary layer converged at α = 0, then at α/2,
        # starts the solve at α (the RAE2822 base stalls at α 2.7° from cold,
        # its transition point jumping between two panels, and converges so).
        alphas = [0.0, self.alpha / 2, self.alpha] if ramp else [self.alpha]
        # plop/g turns graphics off; pacc + file name + blank (no dump file)
        # saves each converged point to polar.txt; blank lines step back out.
        return "\n".join(["plop", "g", "", "load shape.dat", "pane", "oper", *oper,
                          "pacc", "polar.txt", "", *[f"alfa {a:.6g}" for a in alphas], "pacc", "", "quit", ""])

    def _env(self) -> dict:
        env = dict(os.environ)
        if self.shim:
            env["LD_PRELOAD"] = self.shim + (" " + env["LD_PRELOAD"] if env.get("LD_PRELOAD") else "")
        env.pop("DISPLAY", None)  # never open a window
        return env

    def run_one(self, outline: np.ndarray) -> tuple[float, float, int]:
        """``(cl, cd, status)`` of one Selig-ordered outline (P, 2): a cold
        start at α, and where that does not converge, a warm start in a
        fresh process (α = 0, α/2, α)."""
        cl, cd, status = self._attempt(outline, ramp=False)
        if status == NOT_CONVERGED:
            cl, cd, status = self._attempt(outline, ramp=True)
        return cl, cd, status

    def _attempt(self, outline: np.ndarray, ramp: bool) -> tuple[float, float, int]:
        with tempfile.TemporaryDirectory(prefix="udqd-xfoil-") as tmp:
            lines = ["udqd"] + [f"{x:.8f} {y:.8f}" for x, y in outline]
            Path(tmp, "shape.dat").write_text("\n".join(lines) + "\n")
            try:
                proc = subprocess.run([self.executable], input=self._commands(ramp), cwd=tmp, env=self._env(),
                                      capture_output=True, text=True, timeout=self.timeout)
            except subprocess.TimeoutExpired:
                return np.nan, np.nan, TIMEOUT
            except OSError:
                return np.nan, np.nan, CRASHED
            polar = Path(tmp, "polar.txt")
            if proc.returncode != 0:
                return np.nan, np.nan, CRASHED
            if not polar.is_file():
                return np.nan, np.nan, NO_OUTPUT
            return _read_polar(polar.read_text(), self.alpha)

    def run(self, outlines) -> Polar:
        """XFOIL on each outline of a batch (N, P, 2), ``workers`` at once."""
        outlines = np.asarray(outlines, dtype=np.float64)
        n = len(outlines)
        if n == 0:
            return Polar(np.empty(0), np.empty(0), np.empty(0, np.int64))
        if self.workers == 1 or n == 1:
            rows = [self.run_one(o) for o in outlines]
        else:
            with ThreadPoolExecutor(min(self.workers, n)) as pool:
                rows = list(pool.map(self.run_one, outlines))
        cl, cd, st = zip(*rows)
        return Polar(np.array(cl, np.float64), np.array(cd, np.float64), np.array(st, np.int64))


def _read_polar(text: str, alpha: float) -> tuple[float, float, int]:
    """``(cl, cd, status)`` at ``alpha`` from a polar file: XFOIL saves a
    point only when it converged."""
    for line in text.splitlines():
        parts = line.split()
        if len(parts) < 3:
            continue
        try:
            a, cl, cd = float(parts[0]), float(parts[1]), float(parts[2])
        except ValueError:
            continue
        if abs(a - alpha) < 1e-3:
            if np.isfinite(cl) and np.isfinite(cd) and cd > 0:
                return cl, cd, CONVERGED
    return np.nan, np.nan, NOT_CONVERGED
