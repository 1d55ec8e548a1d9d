"""What the fuzz tests share: the example budget of each profile, array
strategies in every memory layout, a sandbox for inputs that could take the
process down, and the "clear exception or correct answer" check.

Profiles (environment variable ``UDQD_FUZZ``):

- ``ci`` (default): derandomised (the same inputs every run), a few hundred
  examples per target; the whole fuzz suite takes a few minutes on a
  2-core machine.
- ``long``: 20 times as many examples, freshly random each run.

Every example must finish within ``DEADLINE`` (hypothesis's per-example
deadline), generous enough for a loaded CI machine yet far below a hang.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import textwrap
from datetime import timedelta
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import udqd

PROFILE = os.environ.get("UDQD_FUZZ", "ci")
if PROFILE not in ("ci", "long"):
    raise RuntimeError(f"UDQD_FUZZ must be 'ci' or 'long', got {PROFILE!r}")
SCALE = 20 if PROFILE == "long" else 1
DEADLINE = timedelta(seconds=10)
ROOT = Path(__file__).resolve().parents[1]


def fuzz(examples: int):
    """Hypothesis settings for a target tried on ``examples`` inputs in CI
    (``20 * examples`` in the long profile)."""
    return settings(
        max_examples=examples * SCALE,
        deadline=DEADLINE,
        derandomize=PROFILE == "ci",
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much,
                               HealthCheck.function_scoped_fixture],
        print_blob=True,
    )


# -- values and arrays ------------------------------------------------------------------------

#: Floats that break naive code: huge, tiny, signed zeros, NaN and infinities.
NASTY = st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e7, -1e7, 1e7 + 1, 1e155, -1e155, 1e300, 1.7e308,
                         -1.7e308, np.nan, np.inf, -np.inf])


def floats(lo=-1e3, hi=1e3, nasty=0.1):
    """Mostly ordinary floats in [lo, hi], sometimes a nasty one."""
    ordinary = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    return st.one_of(ordinary, NASTY) if nasty else ordinary


@st.composite
def laid_out(draw, arr: np.ndarray) -> np.ndarray:
    """The same values as ``arr`` in another memory layout: C, Fortran,
    stepped slices, negative strides, read-only, unaligned, or a list."""
    kind = draw(st.sampled_from(["c", "f", "step", "neg", "readonly", "unaligned", "list"]))
    a = np.array(arr)
    if kind == "f":
        return np.asfortranarray(a)
    if kind == "step":
        big = np.repeat(a, 3, axis=-1) if a.ndim else a
        return big[..., ::3] if a.ndim else big
    if kind == "neg":
        return a[::-1][::-1] if a.ndim else a  # a view with negative strides twice: same values
    if kind == "readonly":
        a.setflags(write=False)
        return a
    if kind == "unaligned" and a.dtype == np.float64:
        buf = np.empty(a.nbytes + 1, dtype=np.uint8)
        u = np.frombuffer(buf.data, dtype=np.uint8, count=a.nbytes, offset=1).view(np.float64).reshape(a.shape)
        u[...] = a
        return u
    if kind == "list" and a.size:  # an empty list has lost its width
        return a.tolist()
    return a


def float_arrays(shape, lo=-1e3, hi=1e3, nasty=0.1):
    return hnp.arrays(np.float64, shape, elements=floats(lo, hi, nasty))


def is_neg_strided(a) -> bool:
    return isinstance(a, np.ndarray) and any(s < 0 for s in a.strides)


# -- the property -------------------------------------------------------------------------------

CLEAR = (ValueError, TypeError, MemoryError, FileNotFoundError)


def clear_or(fn, *args, **kwargs):
    """Run ``fn``: either it returns (the caller then checks the answer) or
    it raises one of the clear exceptions with a message (returns None).
    Anything else (a bare RuntimeError, KeyError, IndexError, a panic) fails."""
    try:
        return ("ok", fn(*args, **kwargs))
    except CLEAR as exc:
        assert str(exc), f"{type(exc).__name__} without a message"
        return ("error", exc)


# -- sandbox: inputs that could exhaust memory or crash run in a child process ----------------

_WORKER = textwrap.dedent(r"""
    import os, pickle, resource, struct, sys, traceback
    cap = int(sys.argv[1])
    if cap:
        vm = [l for l in open('/proc/self/status') if l.startswith('VmSize')][0]
        lim = int(vm.split()[1]) * 1024 + cap
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    import numpy as np, udqd
    out = os.fdopen(1, 'wb'); inp = os.fdopen(0, 'rb')
    while True:
        head = inp.read(8)
        if len(head) < 8:
            break
        code, args = pickle.loads(inp.read(struct.unpack('<Q', head)[0]))
        try:
            ns = {'np': np, 'udqd': udqd}
            exec(code, ns)
            reply = ('ok', repr(ns['main'](*args))[:2000])
        except BaseException as exc:
            reply = ('raised', type(exc).__name__, str(exc)[:2000])
        data = pickle.dumps(reply)
        out.write(struct.pack('<Q', len(data)) + data); out.flush()
""")


class Sandbox:
    """A worker interpreter under an address-space cap that runs one job at
    a time; if a job kills it (abort, segfault) or takes longer than the
    timeout, :meth:`run` says so and the next job gets a fresh worker."""

    def __init__(self, memory_cap_bytes: int = 2 << 30, timeout: float = 60.0):
        self.cap, self.timeout, self.proc = memory_cap_bytes, timeout, None

    def _start(self):
        env = dict(os.environ, PYTHONPATH=str(Path(udqd.__file__).resolve().parents[1]) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                   RAYON_NUM_THREADS="2")
        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER, str(self.cap)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)

    def run(self, code: str, *args):
        """``main(*args)`` of ``code`` in the worker → ``("ok", repr)`` or
        ``("raised", type name, message)``, or ``("died", returncode,
        stderr)`` / ``("hung",)``."""
        import select

        if self.proc is None or self.proc.poll() is not None:
            self._start()
        data = pickle.dumps((textwrap.dedent(code), args))
        try:
            self.proc.stdin.write(struct.pack("<Q", len(data)) + data)
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass
        fd = self.proc.stdout
        ready, _, _ = select.select([fd], [], [], self.timeout)
        if not ready:
            self.proc.kill()
            self.proc.wait()
            self.proc = None
            return ("hung",)
        head = fd.read(8)
        if len(head) < 8:
            rc = self.proc.wait()
            err = self.proc.stderr.read().decode(errors="replace")[-2000:]
            self.proc = None
            return ("died", rc, err)
        return pickle.loads(fd.read(struct.unpack("<Q", head)[0]))

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None


def assert_clean(reply, allowed=("ValueError", "TypeError", "MemoryError")):
    """A sandbox reply is an answer or a clear exception, never a death or a hang."""
    assert reply[0] in ("ok", "raised"), f"the worker {reply[0]}: {reply[1:]}"
    if reply[0] == "raised":
        assert reply[1] in allowed, f"unclear exception {reply[1]}: {reply[2]}"
        assert reply[2], f"{reply[1]} without a message"
