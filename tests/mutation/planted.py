"""Planted-mutation run for udqd: plausible bugs, one at a time, each in a
scratch copy of the repository, against the tests that exercise the module.

    PYTHONPATH=python python tests/mutation/planted.py              # Python mutants
    PYTHONPATH=python python tests/mutation/planted.py --rust       # + the Rust ones (rebuilds the extension per mutant)
    PYTHONPATH=python python tests/mutation/planted.py --tests-rev 3bf1e01   # score of an older tests/
    PYTHONPATH=python python tests/mutation/planted.py --only me-sigma-half,metrics-mean

A mutant is *killed* when pytest fails (stops at the first failure, ``-x``)
and *survives* when the tests pass. The record of the survivors and the
decision on each is tests/MUTATION.md.

Why a list of our own and not mutmut: mutmut 3 mutates every operator of
every function and reruns the tests per mutant; the suite takes about a
minute and the machine has 2 shared cores, so a full mutmut run takes hours.
A chosen list of the bugs one would plausibly write (wrong statistic, off by
one, lost state, disabled branch) is repeatable in minutes and says
something about each survivor.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

ME = ["tests/search/test_map_elites.py"]
SESSION = ["tests/test_session.py"]
EXPER = ["tests/experiments/test_experiments.py"]
ROBOT = ["tests/tasks/test_neurocontrol.py"]
BEHAVIOUR = ["tests/udhm/test_behaviour.py"]


@dataclass
class Mutant:
    id: str
    file: str
    edits: list  # (old, new) pairs; each old must occur exactly once
    tests: list
    why: str
    rust: bool = False
    once_survived: bool = False  # one of the nine planted bugs that once survived the suite
    extra: dict = field(default_factory=dict)


MUTANTS = [
    # -- the nine that once survived the suite --------------------------------
    Mutant("table1-resume-reruns", "python/udqd/experiments/runner.py",
           [("done = store.done_keys()", "done = set()")],
           ["tests/experiments/test_experiments_dask.py"], "Table 1 resume re-runs every finished run", once_survived=True),
    Mutant("me-no-periodic-checkpoint", "python/udqd/map_elites.py",
           [("if checkpoint is not None and (g + 1) % int(checkpoint_every) == 0:",
             "if False and checkpoint is not None and (g + 1) % int(checkpoint_every) == 0:")],
           ME, "run(checkpoint_every=k) never saves before the end", once_survived=True),
    Mutant("session-map-cache-off", "python/udqd/session.py",
           [("if self._map_cache is None or self._map_cache[0] != key:", "if True:")],
           SESSION, "similarity_map() cache disabled", once_survived=True),
    Mutant("metrics-drift-mean", "python/udqd/metrics.py",
           [("drift = float(np.median(decision.drift(", "drift = float(np.mean(decision.drift(")],
           SESSION, "selection_metrics drift: median -> mean", once_survived=True),
    Mutant("summarize-mean", "python/udqd/experiments/table1.py",
           [("per_rate = [quantiles(g[metric])[0] for", "per_rate = [float(np.mean(g[metric])) for")],
           EXPER, "table1.summarize: median -> mean", once_survived=True),
    Mutant("me-one-parent", "python/udqd/map_elites.py",
           [('parents = self.archive.sample_elites(n, self.rng)["solution"]',
             'parents = np.repeat(self.archive.sample_elites(1, self.rng)["solution"], n, axis=0)')],
           ME, "all children of a generation drawn from one parent", once_survived=True),
    Mutant("me-sigma-half", "python/udqd/map_elites.py",
           [("sigma = self.mutation_rate * (self._hi - self._lo)", "sigma = 0.5 * self.mutation_rate * (self._hi - self._lo)")],
           ME, "mutation sigma x 0.5", once_survived=True),
    Mutant("me-sigma-double", "python/udqd/map_elites.py",
           [("sigma = self.mutation_rate * (self._hi - self._lo)", "sigma = 2.0 * self.mutation_rate * (self._hi - self._lo)")],
           ME, "mutation sigma x 2"),
    Mutant("robot-sticky-keeps-heading", "rust/src/tasks/robot.rs",
           [("        if self.blocked(next.x, next.y) {\n            return 0.0;\n        }",
             "        if self.blocked(next.x, next.y) {\n            pose.theta = next.theta;\n"
             "            pose.cos = next.cos;\n            pose.sin = next.sin;\n            return 0.0;\n        }")],
           ROBOT, "sticky wall keeps the new heading", rust=True, once_survived=True),
    Mutant("elman-context-previous-hidden", "rust/src/tasks/elman.rs",
           [("    pub context: [f64; N_HID],\n}", "    pub context: [f64; N_HID],\n    h_prev: [f64; N_HID],\n}"),
            ("            context: [0.0; N_HID],\n        };", "            context: [0.0; N_HID],\n            h_prev: [0.0; N_HID],\n        };"),
            ("        let h = tanh_lanes(a);\n", "        let h = tanh_lanes(a);\n        let hp = self.h_prev;\n        self.h_prev.copy_from_slice(&h[..N_HID]);\n"),
            ("b[j] = self.gain * (self.w_hc[j] * h[j] +", "b[j] = self.gain * (self.w_hc[j] * hp[j] +")],
           ROBOT, "Elman context built from the previous hidden state", rust=True, once_survived=True),
    Mutant("descriptor-multiscale-linear", "rust/src/tasks/descriptor.rs",
           [("first * (last / first).powf(j as f64 / (k - 1) as f64)",
             "first + (last - first) * j as f64 / (k - 1) as f64")],
           BEHAVIOUR, "multiscale descriptor at equal steps of arc length, not geometric ones", rust=True),
    Mutant("descriptor-multiscale-past-end-is-start", "rust/src/tasks/descriptor.rs",
           [("        let mut p = points[end];\n        while seg < end {",
             "        let mut p = points[0];\n        while seg < end {")],
           BEHAVIOUR, "multiscale descriptor: beyond the path's end the start, not the end point", rust=True),
    Mutant("robot-wall-test-cache-x-only", "rust/src/tasks/robot.rs",
           [("                    if nx[l] != tried_x[l] || ny[l] != tried_y[l] {",
             "                    if nx[l] != tried_x[l] {")],
           ROBOT, "a lane reuses its last wall test when only x repeats", rust=True),
    Mutant("robot-stale-sensors", "rust/src/tasks/robot.rs",
           [("            if pose != sensed {", "            if pose == sensed {")],
           ROBOT, "sensors not re-read after the robot moved", rust=True),
    Mutant("maze-fine-clearance-from-centre", "rust/src/maze/grid.rs",
           [("let d = point_dist2(c, s.a, e).sqrt() - half_diag - margin;",
             "let d = point_dist2(c, s.a, e).sqrt() - margin;")],
           ["tests/tasks/test_maze.py", "tests/tasks/test_fuzz_maze.py"],
           "the fine clearance map bounds the distance from each sub-cell's centre only", rust=True),
    # -- map_elites.py ----------------------------------------------------------
    Mutant("me-sobol-unscrambled", "python/udqd/map_elites.py",
           [("qmc.Sobol(self.task.solution_dim, scramble=True, seed=self.rng)",
             "qmc.Sobol(self.task.solution_dim, scramble=False, seed=self.rng)")],
           ME, "Sobol initial points not scrambled"),
    Mutant("me-sobol-range", "python/udqd/map_elites.py",
           [("return np.clip(sobol.random(n) * 2 * r - r, self._lo, self._hi)",
             "return np.clip(sobol.random(n) * r, self._lo, self._hi)")],
           ME, "Sobol points in [0, r] instead of [-r, r]"),
    Mutant("me-normal-init-unclipped", "python/udqd/map_elites.py",
           [("return np.clip(self.rng.normal(0.0, self.init_sigma, (n, self.task.solution_dim)), self._lo, self._hi)",
             "return self.rng.normal(0.0, self.init_sigma, (n, self.task.solution_dim))")],
           ME, "normal initial genomes not clipped to the bounds"),
    Mutant("me-no-redraws", "python/udqd/map_elites.py",
           [("while not res.valid.all() and redraws < self.max_redraws:", "while not res.valid.all() and redraws < 0:")],
           ME, "invalid children never redrawn"),
    Mutant("me-redraw-rows-shuffled", "python/udqd/map_elites.py",
           [("x[fill] = cand[ok]", "x[fill] = cand[ok[::-1]]")],
           ME, "redrawn children and their results out of step"),
    Mutant("me-valid-rate-frozen", "python/udqd/map_elites.py",
           [("self._valid_rate = 0.9 * self._valid_rate + 0.1 * float(sub.valid.mean())", "pass")],
           ME, "the valid-rate estimate never updated"),
    Mutant("me-valid-rate-not-restored", "python/udqd/map_elites.py",
           [("        me._valid_rate = valid_rate\n", "")],
           ME, "a resumed run forgets its valid rate"),
    Mutant("me-rng-not-restored", "python/udqd/map_elites.py",
           [("            me.rng.bit_generator.state = rng_state\n", "            pass\n")],
           ME, "a resumed run restarts its random stream"),
    Mutant("me-generation-twice", "python/udqd/map_elites.py",
           [("        self._pending = None\n        self.generation += 1", "        self._pending = None\n        self.generation += 2")],
           ME, "tell() counts two generations"),
    Mutant("me-transform-skipped", "python/udqd/map_elites.py",
           [("        if self.objective_transform is not None:\n            res = self.objective_transform(solutions, res)\n", "")],
           ME + SESSION, "objective transform (drift penalty) not applied on insert"),
    # -- archive.py -------------------------------------------------------------
    Mutant("archive-sample-skips-last", "python/udqd/archives/base.py",
           [("cells = occ[rng.integers(0, occ.shape[0], n)]", "cells = occ[rng.integers(0, max(occ.shape[0] - 1, 1), n)]")],
           ["tests/archives/test_archive.py"], "sample_elites never draws the last elite"),
    # -- metrics.py / users.py ----------------------------------------------------
    Mutant("metrics-incorrect-over-elites", "python/udqd/metrics.py",
           [('"incorrect": 100.0 * int((~hit).sum()) / cells', '"incorrect": 100.0 * int((~hit).sum()) / max(n, 1)')],
           SESSION, "incorrect % of the elites instead of all cells"),
    Mutant("metrics-ring-ignored", "python/udqd/metrics.py",
           [("selector = as_selector(matches, ring)", "selector = as_selector(matches, 1)")],
           SESSION, "selection_metrics ignores ring"),
    Mutant("users-ring-ignored", "python/udqd/users.py",
           [("return exits[:, self.ring - 1] == self.exit", "return exits[:, 0] == self.exit")],
           SESSION, "ExitSelector ignores ring"),
    # -- session.py ---------------------------------------------------------------
    Mutant("session-raw-is-penalised", "python/udqd/session.py",
           [("extras = dict(res.extras, raw_objective=raw, penalty=pen)", "extras = dict(res.extras, raw_objective=obj, penalty=pen)")],
           SESSION, "raw_objective stores the penalised objective"),
    Mutant("session-combined-does-not-seed", "python/udqd/session.py",
           [("        if decision.seeds:\n", '        if decision.variant == "seeding":\n')],
           SESSION, "combined does not seed the archive"),
    Mutant("session-no-rescore", "python/udqd/session.py",
           [("            self.archive.replace_contents({k: v[decision.selected] for k, v in d.items()})\n        self._rescore()\n        return decision\n",
             "            self.archive.replace_contents({k: v[decision.selected] for k, v in d.items()})\n        return decision\n")],
           SESSION, "elites not re-scored after a decision"),
    Mutant("session-illuminate-keeps-cache", "python/udqd/session.py",
           [("        self.iteration += 1\n        self._map_cache = None\n", "        self.iteration += 1\n")],
           SESSION, "illuminate() does not drop the similarity-map cache"),
    # -- udhm/ ---------------------------------------------------------------------
    Mutant("udhm-max-sign", "python/udqd/udhm/penalty.py",
           [("new = f * (1.0 + p) if minimize else f * (1.0 - p)", "new = f * (1.0 + p)")],
           ["tests/udhm/test_udhm.py"], "maximised objective penalised upwards"),
    Mutant("gp-trace-upper-triangle-lost", "python/udqd/_gp_likelihood.py",
           [("full = 2.0 * float(np.vdot(k_inv, g))", "full = float(np.vdot(k_inv, g))")],
           ["tests/udhm/test_udhm.py"], "the search's gradient counts K⁻¹'s lower triangle once, not twice"),
    Mutant("gp-jitter-dropped", "python/udqd/_gp_likelihood.py",
           [("k[self._diag] += noise + self.alpha", "k[self._diag] += noise")],
           ["tests/udhm/test_udhm.py"], "the likelihood the search maximises leaves out the regressor's jitter"),
    Mutant("udhm-perplexity-not-reduced", "python/udqd/udhm/tsne.py",
           [("        perplexity = (m - 1) / 3.0\n", "        pass\n")],
           ["tests/udhm/test_udhm.py"], "t-SNE perplexity not reduced for small archives"),
    # -- the gate (variants with gate=True) ------------------------------------------
    Mutant("gate-ignored-at-insertion", "python/udqd/map_elites.py",
           [("            ok = res.valid  # the transform may keep some out (a gated decision)\n",
             "            ok = np.ones(len(res), dtype=bool)\n")],
           BEHAVIOUR, "MapElites inserts the candidates a gated decision rejects"),
    Mutant("gate-threshold-inverted", "python/udqd/udhm/penalty.py",
           [("            rejected |= ~(d < FEASIBLE_DRIFT)", "            rejected |= d < FEASIBLE_DRIFT")],
           BEHAVIOUR, "the gate keeps out the candidates near the selection"),
    Mutant("gate-not-registered", "python/udqd/variants.py",
           [('register(Variant("combined-strict", penalizes=True, seeds=True, rule="feasibility", gate=True,',
             'register(Variant("combined-strict", penalizes=True, seeds=True, rule="feasibility", gate=False,')],
           BEHAVIOUR, "combined-strict has no gate"),
    Mutant("gate-survives-retraction", "python/udqd/udhm/penalty.py",
           [("        if not (dec.penalizes and k):\n            continue\n",
             "        if not k:\n            continue\n")],
           BEHAVIOUR, "a retracted decision still penalises and gates"),
    # -- the drift-first (lexicographic) rule ---------------------------------------
    Mutant("drift-first-objective-first", "python/udqd/udhm/rules.py",
           [("    return level + DRIFT_RESOLUTION * u if minimize else -level + DRIFT_RESOLUTION * u",
             "    return level * DRIFT_RESOLUTION + u if minimize else -level * DRIFT_RESOLUTION + u")],
           BEHAVIOUR, "the objective orders a cell first, the drift only breaks ties"),
    Mutant("drift-first-best-of-chain", "python/udqd/udhm/penalty.py",
           [("                first = t if first is None else np.maximum(first, t)",
             "                first = t if first is None else np.minimum(first, t)")],
           BEHAVIOUR, "chained drift-first decisions use the lowest drift, not the worst"),
    # -- the calibrated rule ----------------------------------------------------------
    Mutant("calibrated-threshold-half", "python/udqd/udhm/rules.py",
           [('register(ThresholdRule("calibrated", lambda decision: decision.held_out_drift(),',
             'register(ThresholdRule("calibrated", lambda decision: FEASIBLE_DRIFT,')],
           BEHAVIOUR, "the calibrated rule keeps Deb's ½ instead of the held-out drift"),
    Mutant("calibrated-not-held-out", "python/udqd/udhm/projection.py",
           [("                out[:, c] = y - inv @ (y - self.y_mean[c]) / np.diag(inv)",
             "                out[:, c] = y")],
           BEHAVIOUR, "the threshold is the trained elites' own drift, not the held-out one"),
    # -- the runner's sharing and its settings -------------------------------------
    Mutant("runner-children-lost", "python/udqd/experiments/runner.py",
           [("                                                s.descriptor, s.children,\n",
             "                                                s.descriptor,\n")],
           ["tests/experiments/test_experiments_dask.py"], "first iterations run the paper's 32 children whatever --children says"),
    Mutant("baseline-shared-across-distances", "python/udqd/experiments/runs.py",
           [('        del d["exit"], d["exit_rule"]', '        del d["exit"], d["exit_rule"], d["mutation_rate"]')],
           EXPER, "the baseline's continuation is shared by every mutation distance, not only by the exits"),
    # -- table1.py ----------------------------------------------------------------
    Mutant("table1-same-seed-every-replicate", "python/udqd/experiments/runs.py",
           [("me = MapElites(t, seed=seed + replicate)", "me = MapElites(t, seed=seed)")],
           EXPER, "every replicate runs with the same seed"),
    Mutant("table1-headings", "python/udqd/experiments/runs.py",
           [("heading_deg=30.0 + 60.0 * replicate", "heading_deg=30.0 * (replicate + 1)")],
           EXPER, "robot replicates start at the wrong headings"),
]


def scratch_copy(dst: Path, tests_rev: str | None):
    for name in ("python", "rust", "benches"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("Cargo.toml", "Cargo.lock", "pyproject.toml"):
        shutil.copy2(ROOT / name, dst / name)
    if tests_rev is None:
        shutil.copytree(ROOT / "tests", dst / "tests", ignore=shutil.ignore_patterns("__pycache__", "mutation"))
    else:
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", tests_rev, "tests"], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dst)], input=arch, check=True)


def apply(m: Mutant, dst: Path):
    p = dst / m.file
    text = p.read_text()
    for old, new in m.edits:
        n = text.count(old)
        if n != 1:
            raise SystemExit(f"{m.id}: the text to replace occurs {n} times in {m.file} (the source moved?)")
        text = text.replace(old, new)
    p.write_text(text)


def build_extension(dst: Path, target: Path) -> float:
    """Quick build of the mutated crate into ``target`` (cached between
    mutants), copied over the scratch copy's extension."""
    t = time.time()
    env = dict(os.environ, CARGO_TARGET_DIR=str(target), CARGO_PROFILE_RELEASE_LTO="false",
               CARGO_PROFILE_RELEASE_CODEGEN_UNITS="16")
    subprocess.run(["nice", "cargo", "build", "--quiet", "--release", "--features", "extension-module", "--lib"],
                   cwd=dst, env=env, check=True)
    shutil.copy2(target / "release" / "libudqd.so", dst / "python" / "udqd" / "_core.abi3.so")
    return time.time() - t


def run_tests(dst: Path, tests: list, timeout: float) -> tuple[str, float, str]:
    env = dict(os.environ, PYTHONPATH=str(dst / "python"), PYTHONDONTWRITEBYTECODE="1")
    env.pop("UDQD_SLOW_TESTS", None)
    t = time.time()
    try:
        r = subprocess.run(["nice", sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                           cwd=dst, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.time() - t, ""
    dt = time.time() - t
    tail = r.stdout.strip().splitlines()
    failed = next((ln.split(" ")[1] for ln in tail if ln.startswith("FAILED") or ln.startswith("ERROR")), "")
    if r.returncode == 0:
        return "survived", dt, ""
    if r.returncode == 1:
        return "killed", dt, failed
    return f"error (pytest rc {r.returncode})", dt, (tail[-1] if tail else r.stderr[-200:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rust", action="store_true", help="include the Rust mutants (rebuild the extension per mutant)")
    ap.add_argument("--only", default="", help="comma-separated mutant ids")
    ap.add_argument("--tests-rev", default=None, help="take tests/ from this git revision (e.g. the score before)")
    ap.add_argument("--timeout", type=float, default=1800,
                    help="seconds per test run (a loaded machine makes the suite several times slower)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run (known to pass)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if (args.rust or not m.rust)]
    if args.only:
        ids = set(args.only.split(","))
        unknown = ids - {m.id for m in MUTANTS}
        if unknown:
            raise SystemExit(f"unknown mutants: {sorted(unknown)}")
        chosen = [m for m in MUTANTS if m.id in ids]
    if args.list:
        for m in chosen:
            print(f"{m.id:34} {m.file:38} {m.why}")
        return 0
    target = ROOT / "target-mutants"
    t0 = time.time()
    results = []
    with tempfile.TemporaryDirectory(prefix="udqd-mut-") as tmp:
        base = Path(tmp) / "base"
        scratch_copy(base, args.tests_rev)
        files = sorted({f for m in chosen for f in m.tests})
        files = [f for f in files if (base / f).exists()]
        if not args.no_baseline:
            status, dt, info = run_tests(base, files, args.timeout)
            print(f"baseline (no mutant) on {' '.join(files)}: {status} in {dt:.0f} s {info}", flush=True)
            if status != "survived":
                print("the unmutated tests do not pass: no score", file=sys.stderr)
                return 2
        for m in chosen:
            dst = Path(tmp) / m.id
            shutil.copytree(base, dst, symlinks=True)
            apply(m, dst)
            build = build_extension(dst, target) if m.rust else 0.0
            tests = [f for f in m.tests if (dst / f).exists()]
            status, dt, info = run_tests(dst, tests, args.timeout)
            results.append((m, status, dt + build, info))
            print(f"{m.id:34} {status:18} {dt + build:6.1f} s  {info}", flush=True)
            shutil.rmtree(dst, ignore_errors=True)
    # Timeouts come from a loaded machine more often than from a mutant that
    # loops: they are neither killed nor survived; rerun them alone.
    def is_killed(status):
        return status.startswith("killed") or status.startswith("error")

    killed = sum(is_killed(r[1]) for r in results)
    decided = sum(r[1] != "timeout" for r in results)
    print(f"\nscore: {killed}/{decided} killed ({100 * killed / max(decided, 1):.0f} %) "
          f"in {time.time() - t0:.0f} s; tests from {args.tests_rev or 'the working tree'}")
    table = [r for r in results if r[0].once_survived and r[1] != "timeout"]
    if table:
        print(f"the nine that once survived: {sum(is_killed(r[1]) for r in table)}/{len(table)} killed")
    for m, status, _, _ in results:
        if not is_killed(status):
            print(f"  {status}: {m.id} ({m.why})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
