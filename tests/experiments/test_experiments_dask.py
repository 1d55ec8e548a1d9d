"""The Dask runner end to end: the CLI on a 2-worker LocalCluster through
--scheduler, re-runs, a killed run, changed settings, bad arguments."""

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")
from distributed import LocalCluster  # noqa: E402

import udqd  # noqa: E402
from udqd.cli import main  # noqa: E402
from udqd.experiments import RunStore, runner, table1  # noqa: E402
from udqd.experiments.runs import with_children  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--generations", "200", "--generations-after", "40"]


@pytest.fixture(scope="module")
def cluster():
    # Two single-threaded worker processes, as `udqd experiment` starts by default on 2 cores.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


@pytest.fixture
def counted(monkeypatch):
    """Keys of the runs finished (written to a store) in this process, per call of run_specs."""
    calls = []
    add, run = RunStore.add, runner.run_specs

    def counting_add(self, row):
        calls[-1].append(row["run_key"])
        return add(self, row)

    def counting_run(*a, **kw):
        calls.append([])
        n = run(*a, **kw)
        assert n == len(calls[-1])
        return n

    monkeypatch.setattr(RunStore, "add", counting_add)
    monkeypatch.setattr(runner, "run_specs", counting_run)
    return calls


def _threads():
    from threadpoolctl import threadpool_info

    import udqd

    blas = {p["num_threads"] for p in threadpool_info()} or {1}
    return udqd.num_threads(), max(blas)


def test_quick_end_to_end_on_a_scheduler_address(cluster, tmp_path, capsys):
    out = tmp_path / "exp"
    assert main(["experiment", "table1", "--task", "planning", "--quick", "--out", str(out),
                 "--scheduler", cluster.scheduler_address, *TINY]) == 0
    df = pd.read_parquet(out / "runs.parquet")
    assert len(df) == 1 * 3 * 4 * 4 and df["run_key"].is_unique  # 1 replicate x 3 exits x 4 distances x 4 variants
    assert set(df["mutation_rate"]) == set(table1.DISTANCES["planning"])
    for col in ("task", "exit", "replicate", "variant", "generations", "generations_after", "mutation_rate",
                "penalty_weight", "seed", "version", "exit_rule", "correct", "incorrect", "drift", "seconds"):
        assert col in df
    assert (df["generations"] == 200).all() and (df["generations_after"] == 40).all()
    assert df["correct"].between(0, 100).all() and (df["correct"] + df["incorrect"] <= 100 + 1e-9).all()
    md = (out / "table1.md").read_text()
    assert "## The paper's aggregation (headline)" in md and "## One mutation distance" in md
    assert (out / "table1.png").exists() and (out / "table1.svg").exists()
    assert "wrote" in capsys.readouterr().out
    # connect() left every worker on one Rust thread and one BLAS thread.
    from distributed import Client

    with Client(cluster) as c:
        threads = c.run(_threads)
    assert len(threads) == 2 and all(t == (1, 1) for t in threads.values())

    # The mutation sweep in the same folder reuses Table 1's runs at its distances.
    n_before = len(df)
    assert main(["experiment", "mutation-sweep", "--task", "planning", "--quick", "--out", str(out),
                 "--scheduler", cluster.scheduler_address, "--quiet", *TINY]) == 0
    df = pd.read_parquet(out / "runs.parquet")
    new = 3 * (5 * 3)  # exits x (the 5 distances not in Table 1 x 3 variants); none at 5 % is Table 1's
    assert len(df) == n_before + new
    md = (out / "mutation_sweep.md").read_text()
    assert "Kolmogorov–Smirnov" in md and (out / "mutation_sweep.svg").exists()

    assert main(["experiment", "penalty-sweep", "--task", "planning", "--quick", "--out", str(out),
                 "--scheduler", cluster.scheduler_address, "--quiet", *TINY]) == 0
    assert "| planning | 200 | 1 |" in (out / "penalty_sweep.md").read_text()


def _specs(**kw):
    return table1.specs("planning", 1, exits=(1,), variants=("none", "combined"), distances=(0.05,),
                        generations=150, generations_after=kw.pop("after", 20), **kw)


def test_rerun_skips_and_changed_settings_do_not_mix(tmp_path, counted):
    client = runner.connect(workers=1, quiet=True)
    try:
        store = RunStore(tmp_path)
        first = _specs()
        assert runner.run_specs(first, store, client, progress=False) == 2
        again = RunStore(tmp_path)  # a new command: reads the file
        assert runner.run_specs(first, again, client, progress=False) == 0
        changed = _specs(after=30)
        assert runner.run_specs(changed, again, client, progress=False) == 2
        # Another number of children per generation: new runs, from a first iteration of its own.
        thirty = with_children(first, 30)
        assert runner.run_specs(thirty, again, client, progress=False) == 2
    finally:
        runner.close(client)
    assert [len(c) for c in counted] == [2, 0, 2, 2]
    assert set(counted[2]) == {s.key for s in changed}
    store = RunStore(tmp_path)
    assert len(store) == 6 and set(store.rows([s.key for s in thirty])["children"]) == {30}
    old, new = store.rows([s.key for s in first]), store.rows([s.key for s in changed])
    assert set(old["generations_after"]) == {20} and set(new["generations_after"]) == {30}
    assert len(old) == len(new) == 2
    summary = table1.summarize(new, "single")
    assert summary.loc[("planning", "correct"), "runs"] == 1


KILLED = """
import sys
from udqd.experiments import RunStore, connect, run_specs, table1
specs = table1.specs("planning", 1, exits=(1,), variants=("none", "combined"), generations=150,
                     generations_after=2000)
client = connect(workers=1, quiet=True)
run_specs(specs, RunStore(sys.argv[1]), client, progress=False)
"""


def test_killed_run_resumes(tmp_path, counted):
    out = tmp_path / "exp"
    env = dict(os.environ, PYTHONPATH=str(Path(udqd.__file__).resolve().parents[1]) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(out)], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 240
        while time.time() < deadline and proc.poll() is None:
            # The bytes are read once: pyarrow opens a path more than once
            # (footer, then pages), and the writer may replace the file in
            # between (each version is whole; two mixed ones are not).
            if (out / "runs.parquet").exists() and len(pd.read_parquet(io.BytesIO((out / "runs.parquet").read_bytes()))) >= 2:
                break
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its cluster, mid-way
        proc.wait()
    kept_keys = pd.read_parquet(out / "runs.parquet")["run_key"].tolist()  # still a whole, readable file
    kept = len(kept_keys)
    # long enough runs (2000 generations after the selection) that the kill
    # lands while some are still to do
    specs = table1.specs("planning", 1, exits=(1,), variants=("none", "combined"), generations=150,
                         generations_after=2000)
    total = len(specs)  # 4 distances x 2 variants
    assert 2 <= kept < total
    client = runner.connect(workers=1, quiet=True)
    try:
        runner.run_specs(specs, RunStore(out), client, progress=False)
    finally:
        runner.close(client)
    assert [len(c) for c in counted] == [total - kept]
    assert not set(counted[0]) & set(kept_keys)  # nothing finished before the kill ran again
    df = pd.read_parquet(out / "runs.parquet")
    assert len(df) == total and set(df["run_key"]) == {s.key for s in specs}


@pytest.mark.parametrize("args, message", [
    (["--replicates", "0"], "--replicates must be 1 or more"),
    (["--generations", "-1"], "--generations must be 0 or more"),
    (["--generations-after", "-3"], "--generations-after must be 0 or more"),
    (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
    (["--workers", "0"], "--workers must be 1 or more"),
    (["--children", "0"], "--children must be 1 or more"),
    (["--out", "FILE"], "is a file"),
    (["--scheduler", "tcp://127.0.0.1:9", "--native-blas"], "--native-blas sets a local cluster's kernels"),
])
def test_bad_arguments_give_one_error_line_before_work(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 1.0)
    (tmp_path / "FILE").write_text("not a folder")
    args = [str(tmp_path / "FILE") if a == "FILE" else a for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "exp")]
    assert main(["experiment", "table1", "--task", "planning", "--quick", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("udqd: error: ") and message in err[0]
    assert not (tmp_path / "exp").exists()  # nothing written


def test_local_workers_run_the_pinned_blas_kernels(monkeypatch):
    """A local cluster's workers compute the model with OpenBLAS's AVX2
    kernels on any CPU that has them, whatever this CPU's own are;
    --native-blas gives them this CPU's own; this process's environment is
    left as it was."""
    from udqd.experiments import blas

    if not blas.can_pin() or "openblas" not in blas.kernels():
        pytest.skip("needs an x86-64 CPU with AVX2 and numpy's OpenBLAS")
    if "OPENBLAS_CORETYPE" in os.environ:
        pytest.skip("this process's own kernels were set by OPENBLAS_CORETYPE")
    import scipy.linalg  # noqa: F401  (its OpenBLAS too, as a model fit loads it)

    own = blas.kernels()  # "<library> <version> <kernels>; ..."
    pinned = "; ".join(" ".join(lib.split()[:2] + [blas.PINNED]) for lib in own.split("; "))
    for native, want in [(False, pinned), (True, own)]:
        client = runner.connect(workers=1, quiet=True, native_blas=native)
        try:
            got = client.run(lambda: (__import__("scipy.linalg"), blas.kernels())[1])
        finally:
            runner.close(client)
        assert "OPENBLAS_CORETYPE" not in os.environ
        assert list(got.values()) == [want], native
    # The user's own choice wins over the pinned kernels.
    assert blas.worker_env() == {"OPENBLAS_CORETYPE": blas.PINNED} and blas.worker_env(native=True) == {}
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Zen")
    assert blas.worker_env() == {}


def test_an_open_question_on_the_cluster_skips_its_finished_jobs(tmp_path, cluster):
    # The CLI through --scheduler: a job's steps are rows; a second command finds them all.
    out = tmp_path / "q"
    args = ["experiment", "retraction", "--task", "planning", "--quick", "--generations", "120",
            "--generations-after", "32", "--out", str(out),
            "--scheduler", cluster.scheduler_address, "--quiet"]
    assert main(args) == 0
    rows = RunStore(out).rows()
    assert len(rows) == 2 * 5 and set(rows["arm"]) == {"retracted", "never"}  # 0, 8, ..., 32 per branch
    mtime = (out / "runs.parquet").stat().st_mtime_ns
    assert main(args) == 0
    assert (out / "runs.parquet").stat().st_mtime_ns == mtime  # nothing ran, nothing rewritten
    assert "## Does the archive return" in (out / "retraction.md").read_text()
