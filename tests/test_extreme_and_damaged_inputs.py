"""Extreme and damaged inputs: mazes and archives too big for memory, Ctrl-C
during long builds, Fortran-ordered arrays, concurrent adds, huge
coordinates and genes, truncated, bit-flipped or edited checkpoints and
sessions, absurd sizes and arguments: each is a clear Python exception or a
right answer, never a crash, a hang or a silent wrong result.

The ones that could hang or kill the process run in a subprocess with a
timeout (a guard against a hang, generous for a loaded 2-core CI machine;
not a speed target)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
import pytest

import udqd
from udqd.tasks import FunctionTask

ROOT = Path(__file__).resolve().parents[1]


def run_python(code: str, timeout: float = 240, memory_cap_gb: float | None = None):
    """Run ``code`` in a fresh interpreter (optionally under an address-space
    cap) and return the CompletedProcess; a hang fails the test."""
    env = dict(os.environ, PYTHONPATH=str(Path(udqd.__file__).resolve().parents[1]) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    pre = ""
    if memory_cap_gb is not None:
        pre = textwrap.dedent(f"""
            import resource
            _vm = [l for l in open('/proc/self/status') if l.startswith('VmSize')][0]
            _used = int(_vm.split()[1]) * 1024
            _cap = _used + int({memory_cap_gb} * 2**30)
            resource.setrlimit(resource.RLIMIT_AS, (_cap, _cap))
        """)
    return subprocess.run([sys.executable, "-c", pre + textwrap.dedent(code)], env=env, capture_output=True,
                          text=True, timeout=timeout)


def checker_pbm(path: Path, size: int = 1504) -> Path:
    """A P4 image of isolated wall pixels (even rows 0xAA bytes, odd rows zero): 4 segments per wall pixel."""
    rb = size // 8
    rows = b"".join((b"\xaa" * rb) if i % 2 == 0 else (b"\x00" * rb) for i in range(size))
    path.write_bytes(b"P4\n%d %d\n" % (size, size) + rows)
    return path


# -- 1. a maze with more than 2 097 152 segments builds ------------------------------------


def test_checkerboard_pbm_builds_and_answers(tmp_path):
    p = checker_pbm(tmp_path / "checker.pbm")
    r = run_python(f"""
        import numpy as np, udqd
        m = udqd.Maze.from_pbm({str(p)!r})
        # 752 x 752 isolated wall pixels, 4 unit edges each.
        print(m.n_segments)
        # Row 0 holds wall pixels at even columns: a ray along y = 0.5 from
        # x = 1.5 (a free pixel) hits the pixel [2, 3) at x = 2.
        print(m.raycast([[1.5, 0.5]], [0.0])[0])
        # Odd rows are free: a ray along y = 1.5 crosses the whole image.
        print(m.raycast([[0.5, 1.5]], [0.0], 1000.0)[0])
    """)
    assert r.returncode == 0, r.stderr
    n, d1, d2 = r.stdout.split()
    assert int(n) == 4 * 752 * 752 > 2_097_152
    assert float(d1) == pytest.approx(0.5)
    assert float(d2) == np.inf


def test_maze_of_2097153_segments_builds():
    r = run_python("""
        import numpy as np, udqd
        m = udqd.Maze((400, 400), (200, 200), [np.array([[0., 0.], [.5, 0.]])] * 2_097_153)
        print(m.n_segments, m.segments_hit([[0.25, -1.0]], [[0.25, 1.0]])[0],
              m.segments_hit([[1.0, -1.0]], [[1.0, 1.0]])[0])
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["2097153", "True", "False"]


def test_ctrl_c_during_big_maze_builds_is_a_keyboard_interrupt(tmp_path):
    import signal
    import time

    p = checker_pbm(tmp_path / "checker.pbm")
    env = dict(os.environ, PYTHONPATH=str(Path(udqd.__file__).resolve().parents[1]))
    # The child first takes Ctrl-C as a program started from a terminal
    # does: neither blocked nor ignored. Both are inherited across exec, and
    # a test run started in the background by a script (`cmd &` without job
    # control ignores SIGINT) would hand the child an ignored SIGINT, so no
    # KeyboardInterrupt: two CI runs started that way hung here.
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import signal
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import udqd
        print("go", flush=True)
        while True:
            m = udqd.Maze.from_pbm({str(p)!r})
            m.walls  # millions of arrays, built with the GIL held
    """)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"go"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode != 0 and b"KeyboardInterrupt" in err, err[-2000:]


# -- 2. an allocation too big for memory is a MemoryError naming the size ----------------


def test_huge_pbm_under_a_memory_cap_is_a_memory_error(tmp_path):
    rng = np.random.default_rng(0)
    w = h = 8000  # random pixels: ~32 M wall segments, several GB of maze
    p = tmp_path / "noise.pbm"
    p.write_bytes(b"P4\n%d %d\n" % (w, h) + rng.integers(0, 256, w * h // 8, dtype=np.uint8).tobytes())
    r = run_python(f"""
        import udqd
        try:
            udqd.Maze.from_pbm({str(p)!r})
        except MemoryError as e:
            print("MemoryError:", e)
    """, memory_cap_gb=1.5)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert re.match(r"MemoryError: .* would need \d+\.\d (MB|GB)", r.stdout), r.stdout


def test_huge_archive_under_a_memory_cap_is_a_memory_error():
    r = run_python("""
        import udqd
        try:
            udqd.GridArchive(14, dims=(20000, 20000))
        except MemoryError as e:
            print("MemoryError:", e)
    """, memory_cap_gb=1.5)
    assert r.returncode == 0, r.stderr[-2000:]
    assert re.match(r"MemoryError: .* would need \d+\.\d (MB|GB)", r.stdout), r.stdout


# -- 3. Fortran-ordered and strided arrays are read as what they mean --------------------


def test_fortran_measures_and_solutions_are_not_scrambled():
    a = udqd.GridArchive(3, (10, 10), ((0, 1), (0, 1)))
    m = np.array([[0.05, 0.95], [0.55, 0.15]])
    np.testing.assert_array_equal(a.index_of(m), [9, 51])
    for variant in (np.asfortranarray(m), m[::-1][::-1], np.repeat(m, 2, axis=1)[:, ::2]):
        np.testing.assert_array_equal(a.index_of(variant), [9, 51])
    a.add(np.asfortranarray([[1.0, 2, 3], [4, 5, 6]]), [0.0, 0.0], m)
    np.testing.assert_array_equal(a.data()["solution"], [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(a.data()["measures"], m)


def test_map_elites_with_fortran_init_and_transposed_measures():
    def fn(x):
        return x.sum(1), np.array([x[:, 0], x[:, 1]]).T  # measures built transposed (F order)

    task = FunctionTask(fn, 3, -1.0, 1.0, minimize=True, measure_ranges=((-1, 1), (-1, 1)))
    x0 = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    me = udqd.MapElites(task, init=np.asfortranarray(x0), seed=0)
    me.initialize()
    d = me.archive.data()
    np.testing.assert_array_equal(d["objective"], d["solution"].sum(1))
    np.testing.assert_array_equal(d["measures"], d["solution"][:, :2])
    np.testing.assert_array_equal(me.archive.index_of(d["measures"]), d["index"])


# -- 4. an archive shared between threads ----------------------------------------------------


def test_concurrent_adds_serialise_and_reads_stay_consistent():
    a = udqd.GridArchive(4, (50, 50), ((0, 1), (0, 1)))
    errors, sizes = [], []
    stop = threading.Event()

    def writer(seed):
        rng = np.random.default_rng(seed)
        for _ in range(6):
            n = 50_000
            try:
                a.add(rng.normal(size=(n, 4)), rng.normal(size=n), rng.uniform(size=(n, 2)))
            except Exception as exc:  # noqa: BLE001 - the test records every failure
                errors.append(exc)

    def reader():
        while not stop.is_set():
            try:
                n, st = len(a), a.stats
                sizes.append((n, st.num_elites))
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)

    ts = [threading.Thread(target=writer, args=(s,)) for s in (1, 2)]
    r = threading.Thread(target=reader)
    r.start()
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    stop.set()
    r.join()
    assert errors == []
    assert all(0 <= n <= 2500 and k <= 2500 for n, k in sizes)
    # Every batch went in: the archive equals one that saw all 12 batches in some order
    # (the best objective per cell does not depend on the order).
    ref = udqd.GridArchive(4, (50, 50), ((0, 1), (0, 1)))
    for seed in (1, 2):
        rng = np.random.default_rng(seed)
        for _ in range(6):
            ref.add(rng.normal(size=(50_000, 4)), rng.normal(size=50_000), rng.uniform(size=(50_000, 2)))
    np.testing.assert_array_equal(a.data()["objective"], ref.data()["objective"])


# -- 5. huge finite genes never make a solution valid ---------------------------------------


def test_huge_finite_coordinates_are_refused_by_queries():
    m = udqd.Maze.multimodal()
    assert m.segments_hit([[200, 200]], [[1e6, 200]])[0]
    for far in (1e150, 1e155, 1e300):
        with pytest.raises(ValueError, match="within"):
            m.segments_hit([[200, 200]], [[far, 200]])
        with pytest.raises(ValueError, match="within"):
            m.raycast([[far, 200]], [0.0])


def test_huge_genes_are_invalid():
    g = np.zeros((2, 14))
    g[0, :7] = 1e155
    g[1, :7] = 1e300
    r = udqd.tasks.PathPlanning().evaluate(g)
    assert not r.valid.any()


# -- 6. corrupt files give a ValueError naming the file ------------------------------------


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    task = FunctionTask(lambda x: (x.sum(1), (x[:, :2] + 1) / 2), 3, -1.0, 1.0, minimize=True)
    me = udqd.MapElites(task, seed=3, n_init=50, batch_size=8)
    me.run(5, progress=False)
    path = me.save(tmp_path_factory.mktemp("run") / "run.npz")
    return task, path


def test_truncated_and_bitflipped_checkpoints_are_value_errors(small_run, tmp_path):
    task, path = small_run
    data = path.read_bytes()
    rng = np.random.default_rng(0)
    cases = [data[: len(data) // 2], data[:100], b"", b"not a zip at all"]
    for _ in range(40):
        b = bytearray(data)
        i = int(rng.integers(len(b)))
        b[i] ^= 1 << int(rng.integers(8))
        cases.append(bytes(b))
    for k, blob in enumerate(cases):
        p = tmp_path / f"bad{k}.npz"
        p.write_bytes(blob)
        try:
            udqd.MapElites.load(p, task)
        except ValueError as exc:
            assert str(p) in str(exc)
        # a flip in padding or an unused header byte may leave the file valid


def test_checkpoint_without_format_is_a_value_error(small_run, tmp_path):
    task, path = small_run
    with np.load(path) as f:
        st = {k: f[k] for k in f.files if k != "format"}
    np.savez(tmp_path / "x.npz", **st)
    with pytest.raises(ValueError, match="x.npz.*format"):
        udqd.MapElites.load(tmp_path / "x.npz", task)


# -- 7. hand-edited checkpoints are refused -----------------------------------------------


def _edited(path, tmp_path, **changes):
    with np.load(path) as f:
        st = {k: f[k] for k in f.files}
    for k, v in changes.items():
        if v is None:
            del st[k]
        else:
            st[k] = v(st[k]) if callable(v) else v
    out = tmp_path / "edited.npz"
    np.savez(out, **st)
    return out


@pytest.mark.parametrize("changes, match", [
    ({"generation": np.array(-5)}, "generation"),
    ({"valid_rate": np.array(np.nan)}, "valid_rate"),
    ({"valid_rate": np.array(-1.0)}, "valid_rate"),
    ({"archive__minimize": np.array(False)}, "minimize"),
    ({"task_spec": None}, "task_spec"),
    ({"archive__index": lambda i: i + 0.5}, "index"),
    ({"archive__measures": lambda m: m[::-1].copy()}, "cell"),
    ({"evaluations": np.array(3.5)}, "evaluations"),
    ({"config": np.array(json.dumps({"batch_size": -1}))}, "config"),
])
def test_edited_checkpoint_fields_are_refused(small_run, tmp_path, changes, match):
    task, path = small_run
    with pytest.raises(ValueError, match=match):
        udqd.MapElites.load(_edited(path, tmp_path, **changes), task)


@pytest.fixture(scope="module")
def small_session(tmp_path_factory):
    task = FunctionTask(lambda x: (x.sum(1), (x[:, :2] + 1) / 2), 3, -1.0, 1.0, minimize=True)
    s = udqd.DesignSession(task, seed=0, n_init=60, batch_size=8, dims=(6, 6))
    s.illuminate(3, progress=False)
    d = tmp_path_factory.mktemp("session")
    s.save(d)
    return task, d


@pytest.mark.parametrize("key, value", [("decisions", -1), ("perplexity", -5), ("decisions", 2),
                                        ("iteration", -1), ("penalty_weight", float("nan"))])
def test_edited_session_meta_is_refused(small_session, tmp_path, key, value):
    task, d = small_session
    with np.load(d / "session.npz") as f:
        st = {k: f[k] for k in f.files}
    meta = json.loads(str(st["meta"]))
    meta[key] = value
    st["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "session.npz", **st)
    with pytest.raises(ValueError, match=key):
        udqd.DesignSession.load(tmp_path, task)


# -- 8. leftovers after a kill ---------------------------------------------------------------


def test_stale_temp_files_are_removed_on_the_next_save(small_run, tmp_path):
    task, path = small_run
    me = udqd.MapElites.load(path, task)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".run.npz.{int(dead.stdout)}.abc123.tmp"
    stale.write_bytes(b"half a checkpoint")
    legacy = tmp_path / ".run.npz.xyz.tmp"  # the old naming, without a pid
    legacy.write_bytes(b"")
    mine = tmp_path / f".run.npz.{os.getpid()}.keep.tmp"  # a live writer's file stays
    mine.write_bytes(b"")
    me.save(tmp_path / "run.npz")
    assert not stale.exists() and not legacy.exists() and mine.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["run.npz", mine.name])


def test_session_summary_is_rebuilt_when_it_lags_the_data(small_session, tmp_path):
    task, d = small_session
    import shutil

    shutil.copytree(d, tmp_path / "s")
    summary = json.loads((tmp_path / "s" / "session.json").read_text())
    summary["generation"] -= 5  # as after a kill between the data and the summary
    (tmp_path / "s" / "session.json").write_text(json.dumps(summary))
    s = udqd.DesignSession.load(tmp_path / "s", task)
    again = json.loads((tmp_path / "s" / "session.json").read_text())
    assert again["generation"] == s.map_elites.generation == summary["generation"] + 5


# -- 9. sizes and argument checks --------------------------------------------------------------


def test_big_empty_archive_is_lazy_and_works():
    a = udqd.GridArchive(14, dims=(10000, 10000))
    assert len(a) == 0 and a.cells == 10**8
    a.add(np.ones((1, 14)), [1.0], [[0.5, 0.5]])
    assert len(a) == 1 and a.data()["index"][0] == 5000 * 10000 + 5000


@pytest.mark.parametrize("dims", [(2**64,), (2**63, 4), (-1,)])
def test_absurd_dims_are_value_errors(dims):
    with pytest.raises(ValueError, match="dims"):
        udqd.GridArchive(1, dims=dims, ranges=((0, 1),) * len(dims))


def test_archive_core_refuses_sizes_itself():
    from udqd._core import ArchiveCore

    with pytest.raises(ValueError, match=r"dims\[0\].*too large"):
        ArchiveCore(1, [2**64], [(0.0, 1.0)])
    with pytest.raises(TypeError, match="dims"):
        ArchiveCore(1, [2.5], [(0.0, 1.0)])
    with pytest.raises(ValueError, match="dims.*2\\^63"):
        ArchiveCore(1, [2**40, 2**40], [(0.0, 1.0)] * 2)


@pytest.mark.parametrize("kwargs, exc", [
    ({"n_nodes": 2.7}, TypeError), ({"n_nodes": "7"}, TypeError), ({"n_nodes": True}, TypeError),
    ({"n_nodes": 0}, ValueError), ({"bound": float("inf")}, ValueError), ({"bound": -1.0}, ValueError),
    ({"bound": "200"}, TypeError),
])
def test_path_planning_arguments(kwargs, exc):
    with pytest.raises(exc):
        udqd.tasks.PathPlanning(**kwargs)


@pytest.mark.parametrize("start", [(1e300, 5.0), (-1.0, 5.0), (5.0, 11.0)])
def test_maze_start_outside_the_world_is_refused(start):
    with pytest.raises(ValueError, match="start"):
        udqd.Maze((10, 10), start, [np.array([[0.0, 0.0], [1.0, 1.0]])])


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", None])
def test_cli_select_on_a_damaged_run_prints_one_error_line(tmp_path, capsys, content):
    from udqd import cli

    (tmp_path / "run.json").write_text(json.dumps({"task": "planning"}))
    if content is None:  # a valid npz without a format entry
        np.savez(tmp_path / "run.npz", generation=np.array(3))
    else:
        (tmp_path / "run.npz").write_bytes(content)
    assert cli.main(["select", "--run", str(tmp_path), "--exit", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("udqd: error:") and "run.npz" in err[0], err


def test_rasterize_of_many_closed_walls_is_the_even_odd_fill():
    # 40 000 unit squares on a 2-unit lattice: rasterizing used to test every
    # pixel against every wall (160 000 x 40 000 crossings tests).
    walls = [np.array([[x, y], [x + 1, y], [x + 1, y + 1], [x, y + 1], [x, y]], float)
             for x in range(0, 400, 2) for y in range(0, 400, 2)]
    m = udqd.Maze((400, 400), (1.5, 1.5), walls)
    img = m.rasterize(1.0)
    want = np.zeros((400, 400), bool)
    want[::2, ::2] = True  # pixel (i, j) has its centre inside the square at (j, i) for even i, j
    np.testing.assert_array_equal(img, want)
