"""SAIL's benchmarks (docs/results/sail.md).

``efficiency``: one run of SAIL (its prediction map, every elite re-evaluated
for real, in a fresh copy of the task's map) or of plain MAP-Elites (its
archive's QD score and coverage every ~1 000 true evaluations), written as
JSON; ``report`` turns a folder of them into the comparison (medians over
seeds, the true evaluations MAP-Elites needs to equal SAIL's map).
``predict``: the GP's batch prediction in Rust against scikit-learn's
``predict`` on the same fit, and acquisition illuminations on the airfoil
against MAP-Elites on a cheap task, in one process (with the time of the
airfoil surrogate's one Rust call on the same batches, and of its geometry
and its GPs alone). ``xfoil``: one SAIL design
iteration on the airfoil with XFOIL, and its prediction map against XFOIL
on the map's elites.

    python benches/sail.py efficiency --task airfoil --method sail --seed 0 --out runs/
    python benches/sail.py efficiency --task airfoil --method map-elites --evaluations 100000 --seed 0 --out runs/
    python benches/sail.py report runs/
    python benches/sail.py predict
    python benches/sail.py xfoil --out runs/
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import udqd
from udqd.map_elites import MapElites, default_archive
from udqd.sail import GaussianProcess, Sail


def make_task(name: str, solver: str = "neuralfoil"):
    if name == "airfoil":
        return udqd.tasks.Airfoil(solver=solver)
    if name == "planning":
        return udqd.tasks.PathPlanning()
    raise SystemExit(f"unknown task {name!r}")


def true_map(task, solutions):
    """The task's own map of ``solutions`` evaluated for real."""
    arch = default_archive(task)
    res = task.evaluate(solutions)
    ok = res.valid
    if ok.any():
        arch.add(solutions[ok], res.objective[ok], res.measures[ok],
                 **{k: v[ok] for k, v in res.extras.items() if k in arch.extra_fields})
    return arch, res


def stats(arch) -> dict:
    st = arch.stats
    return {"qd_score": float(st.qd_score), "coverage": float(st.coverage), "elites": int(len(arch))}


def round_options(args) -> dict:
    """The SAIL settings given on the command line (SAIL's defaults where not)."""
    out = {"samples_per_round": args.samples_per_round, "generations": args.generations}
    if args.prediction_generations is not None:
        out["prediction_generations"] = args.prediction_generations
    return out


def add_round_options(p):
    p.add_argument("--samples-per-round", type=int, default=10, help="SAIL's nAdditionalSamples (10)")
    p.add_argument("--generations", type=int, default=256, help="acquisition generations per round (256)")
    p.add_argument("--prediction-generations", type=int, default=None, help="default: twice --generations")


def run_sail(args, task) -> dict:
    t0 = time.perf_counter()
    opts = {}
    if args.task == "planning":  # Sobol samples in ±40 (the bounds ±200 hold almost no valid path); the task's σ
        opts = dict(initial_bounds=(-40.0, 40.0), mutation_rate=task.settings.mutation_rate)
    sail = Sail(task, budget=args.budget, seed=args.seed, kappa=args.kappa, **round_options(args), **opts)
    sail.run(progress=False)
    t_run = time.perf_counter() - t0
    t1 = time.perf_counter()
    pred = sail.prediction_map()
    t_pred = time.perf_counter() - t1
    d = pred.data("dict")
    arch, res = true_map(task, d["solution"])
    ok = res.valid
    err = d["objective"][ok] - res.objective[ok]
    return {"method": "sail", "task": args.task, "seed": args.seed, "budget": args.budget, "kappa": args.kappa,
            "settings": round_options(args),
            "evaluations": sail.evaluations, "observations": len(sail.observations), "rounds": sail.rounds,
            "seconds_run": t_run, "seconds_prediction_map": t_pred,
            "prediction_map": {"predicted": stats(pred), "true": stats(arch),
                               "valid_fraction": float(ok.mean()),
                               "mae": float(np.mean(np.abs(err))) if len(err) else None,
                               "correlation": float(np.corrcoef(d["objective"][ok], res.objective[ok])[0, 1])
                               if ok.sum() > 2 else None},
            "samples_map": stats(sail.archive)}


def run_map_elites(args, task) -> dict:
    me = MapElites(task, seed=args.seed)
    curve = []
    next_mark = [0]
    t0 = time.perf_counter()

    def record(m):
        if m.evaluations >= next_mark[0]:
            curve.append({"evaluations": int(m.evaluations), **stats(m.archive)})
            next_mark[0] = m.evaluations + args.every
        return m.evaluations < args.evaluations

    me.initialize()
    record(me)
    while me.evaluations < args.evaluations:
        me.step()
        if record(me) is False:
            break
    curve.append({"evaluations": int(me.evaluations), **stats(me.archive)})
    return {"method": "map-elites", "task": args.task, "seed": args.seed, "evaluations": int(me.evaluations),
            "seconds_run": time.perf_counter() - t0, "final": stats(me.archive), "curve": curve}


def efficiency(args):
    task = make_task(args.task)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = run_sail(args, task) if args.method == "sail" else run_map_elites(args, task)
    result.update(host_cpus=os.cpu_count(), load_average=os.getloadavg()[0])
    path = out / f"{args.task}-{args.method}-{args.seed}.json"
    path.write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "curve"}, indent=1))


def needed(curves, qd, key="qd_score"):
    """Per MAP-Elites run, the first recorded evaluation count whose value reaches ``qd`` (None: never)."""
    out = []
    for c in curves:
        hit = [p["evaluations"] for p in c if p[key] >= qd]
        out.append(hit[0] if hit else None)
    return out


def report(args):
    runs = [json.loads(p.read_text()) for p in sorted(Path(args.folder).glob("*.json"))]
    lines = []
    for task in sorted({r["task"] for r in runs if "task" in r}):
        sail = [r for r in runs if r.get("task") == task and r.get("method") == "sail"]
        me = [r for r in runs if r.get("task") == task and r.get("method") == "map-elites"]
        if not sail or not me:
            continue
        s_qd = float(np.median([r["prediction_map"]["true"]["qd_score"] for r in sail]))
        s_cov = float(np.median([r["prediction_map"]["true"]["coverage"] for r in sail]))
        m_qd = float(np.median([r["final"]["qd_score"] for r in me]))
        m_cov = float(np.median([r["final"]["coverage"] for r in me]))
        s_ev = int(np.median([r["evaluations"] for r in sail]))
        m_ev = int(np.median([r["evaluations"] for r in me]))
        need_qd = needed([r["curve"] for r in me], s_qd)
        need_cov = needed([r["curve"] for r in me], s_cov, "coverage")
        lines += [f"### {task}", "",
                  f"SAIL: {len(sail)} seed(s) ({', '.join(str(r['seed']) for r in sail)}), "
                  f"MAP-Elites: {len(me)} seed(s) ({', '.join(str(r['seed']) for r in me)}). SAIL's settings: "
                  + "; ".join(sorted({", ".join(f"{k} {v}" for k, v in r.get("settings", {}).items()) for r in sail}))
                  + ".", "",
                  "| | true evaluations | QD score (median) | coverage (median) |",
                  "|---|---:|---:|---:|",
                  f"| SAIL, prediction map re-evaluated | {s_ev} | {s_qd:.1f} | {s_cov:.1%} |",
                  f"| MAP-Elites | {m_ev} | {m_qd:.1f} | {m_cov:.1%} |",
                  f"| SAIL / MAP-Elites | {s_ev / m_ev:.3g} | {s_qd / m_qd:.1%} | {s_cov / m_cov:.1%} |", "",
                  "Per SAIL seed (prediction map: predicted QD score, true QD score, coverage, "
                  "mean |predicted − true| objective, correlation, seconds):", ""]
        for r in sail:
            p = r["prediction_map"]
            lines.append(f"- seed {r['seed']}: predicted {p['predicted']['qd_score']:.1f}, "
                         f"true {p['true']['qd_score']:.1f}, coverage {p['true']['coverage']:.1%}, "
                         f"MAE {p['mae']:.3g}, r = {p['correlation']:.3f}, "
                         f"{r['seconds_run']:.0f} s run + {r['seconds_prediction_map']:.0f} s map "
                         f"(load average {r['load_average']:.1f})")
        for r in me:
            lines.append(f"- MAP-Elites seed {r['seed']}: QD {r['final']['qd_score']:.1f}, coverage "
                         f"{r['final']['coverage']:.1%}, {r['seconds_run']:.0f} s (load average "
                         f"{r['load_average']:.1f})")
        fmt = lambda v: "never" if v is None else f"{v}"  # noqa: E731
        lines += ["", f"True evaluations MAP-Elites needs to reach SAIL's median QD score ({s_qd:.1f}), per seed: "
                  + ", ".join(fmt(v) for v in need_qd) + "; its coverage (" + f"{s_cov:.1%}): "
                  + ", ".join(fmt(v) for v in need_cov) + ".", ""]
        # A run that never reaches it counts as more than its whole budget.
        med = float(np.median([np.inf if v is None else v for v in need_qd]))
        missed = sum(v is None for v in need_qd)
        if np.isfinite(med):
            lines.append(f"Median over all {len(need_qd)} MAP-Elites seeds: {int(med)} evaluations, "
                         f"{med / s_ev:.1f}x SAIL's {s_ev}" + (f" ({missed} never reach it)." if missed else "."))
        else:
            most = min(r["evaluations"] for r in me)
            lines.append(f"Median over all {len(need_qd)} MAP-Elites seeds: more than {most} evaluations, over "
                         f"{most / s_ev:.0f}x SAIL's {s_ev} ({missed} of {len(need_qd)} never reach it within "
                         "their budget).")
        lines.append("")
    print("\n".join(lines))


def predict(args):
    """Rust batch prediction against scikit-learn's predict on the same fit."""
    rng = np.random.default_rng(0)
    rows = ["| training points | batch | spread | scikit-learn predict (ms) | Rust (ms) | ratio |",
            "|---:|---:|---|---:|---:|---:|"]
    d = 10
    for n in args.sizes:
        x = rng.uniform(0, 1, (n, d))
        y = np.sin(3 * x[:, 0]) + x[:, 1] ** 2 + 0.3 * x[:, 2] * x[:, 3]
        gp = GaussianProcess(np.zeros(d), np.ones(d), max_fun=20).fit(x, y)
        q = rng.uniform(0, 1, (args.batch, d))
        p = gp.predictor(True)
        reps = max(3, int(2e8 / (n * n * args.batch)))

        def time_it(fn):
            fn()
            best = np.inf
            for _ in range(3):
                t = time.perf_counter()
                for _ in range(reps):
                    fn()
                best = min(best, (time.perf_counter() - t) / reps)
            return best * 1e3

        t_sk = time_it(lambda: gp.regressor.predict(q, return_std=True))
        t_rs = time_it(lambda: p.predict(q, True))
        rows.append(f"| {n} | {args.batch} | yes | {t_sk:.3f} | {t_rs:.3f} | x{t_sk / t_rs:.2f} |")
        pm = gp.predictor(False)
        t_sk = time_it(lambda: gp.regressor.predict(q))
        t_rs = time_it(lambda: pm.predict(q, False))
        rows.append(f"| {n} | {args.batch} | no | {t_sk:.3f} | {t_rs:.3f} | x{t_sk / t_rs:.2f} |")
    print("\n".join(rows))
    # One acquisition illumination (SAIL's 256 x 128) against MAP-Elites on a cheap task (same generations,
    # batch and map), then the same batches again through the parts of the airfoil's one-call surrogate.
    from udqd.sail.sail import SurrogateTask

    print("\n| training points | acquisition illumination (s) | cheap MAP-Elites (s) | ratio | the one Rust call "
          "(s) | of it, geometry (s) | of it, GPs (s) | load average |\n|---:|---:|---:|---:|---:|---:|---:|---:|")
    cheap = udqd.tasks.FunctionTask(lambda x: (np.sum(x ** 2, 1), x[:, [1, 2]]), 10, 0.0, 1.0, minimize=False)
    task = udqd.tasks.Airfoil()
    for n in args.n_illuminate:
        sail = Sail(task, budget=n, initial_samples=n, seed=0)
        sail.step()  # the initial samples: n true evaluations
        sail.fit()
        batches = []
        plain = SurrogateTask.evaluate

        def recording(self, solutions):
            batches.append(np.array(solutions, dtype=np.float64))
            return plain(self, solutions)

        SurrogateTask.evaluate = recording
        try:
            t = time.perf_counter()
            sail._illuminate(sail.kappa, args.generations, 0)
            t_acq = time.perf_counter() - t
        finally:
            SurrogateTask.evaluate = plain
        t = time.perf_counter()
        MapElites(cheap, default_archive(task).copy_empty(extra_fields={}), batch_size=128, mutation_rate=0.1,
                  init=sail.observations, seed=0).run(args.generations, progress=False)
        t_cheap = time.perf_counter() - t
        sur = sail.surrogate(sail.kappa)
        call = sur.outputs.batch_predictor(sur.gps, sur.kappa)
        log_cd, cl = (gp.predictor(std) for gp, std in zip(sur.gps, (True, False)))

        def replay(fn):
            t = time.perf_counter()
            for b in batches:
                fn(b)
            return time.perf_counter() - t

        t_call = replay(call)
        t_geom = replay(udqd._core.parsec_shapes)
        valid = [b[udqd._core.parsec_shapes(b)[0]] for b in batches]
        t = time.perf_counter()
        for v in valid:
            if len(v):
                log_cd.predict(v, True)
                cl.predict(v, False)
        t_gps = time.perf_counter() - t
        print(f"| {len(sail.observations)} | {t_acq:.2f} | {t_cheap:.2f} | x{t_acq / t_cheap:.1f} | {t_call:.2f} | "
              f"{t_geom:.2f} | {t_gps:.2f} | {os.getloadavg()[0]:.1f} |", flush=True)
    print(f"\n({args.generations} generations x 128; {len(batches)} batches in the last illumination)")


def xfoil(args):
    """One SAIL design iteration with XFOIL, and the prediction map against XFOIL."""
    task = udqd.tasks.Airfoil(solver="xfoil", timeout=args.timeout)
    t0 = time.perf_counter()
    sail = Sail(task, budget=args.budget, seed=args.seed, **round_options(args))
    sail.run(progress=False)
    t_run = time.perf_counter() - t0
    t1 = time.perf_counter()
    pred = sail.prediction_map()
    t_pred = time.perf_counter() - t1
    d = pred.data("dict")
    if args.check and args.check < len(d["objective"]):  # a random subset of the elites, to bound XFOIL's time
        keep = np.sort(np.random.default_rng(args.seed).choice(len(d["objective"]), args.check, replace=False))
        d = {k: v[keep] for k, v in d.items()}
    t2 = time.perf_counter()
    arch, res = true_map(task, d["solution"])
    t_check = time.perf_counter() - t2
    ok = res.valid
    out = {"method": "sail-xfoil", "budget": args.budget, "seed": args.seed, "settings": round_options(args),
           "evaluations": sail.evaluations,
           "observations": len(sail.observations), "seconds_iteration": t_run, "seconds_prediction_map": t_pred,
           "seconds_check": t_check, "elites": len(pred), "checked": len(d["objective"]),
           "xfoil_converged": float(ok.mean()),
           "mae": float(np.mean(np.abs(d["objective"][ok] - res.objective[ok]))),
           "correlation": float(np.corrcoef(d["objective"][ok], res.objective[ok])[0, 1]),
           "predicted": stats(pred), "true": stats(arch), "load_average": os.getloadavg()[0]}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / f"xfoil-{args.seed}.json").write_text(json.dumps(out, indent=1))
    np.savez(Path(args.out) / f"xfoil-{args.seed}.npz", predicted=d["objective"][ok], true=res.objective[ok])
    print(json.dumps(out, indent=1))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("efficiency")
    e.add_argument("--task", default="airfoil", choices=["airfoil", "planning"])
    e.add_argument("--method", default="sail", choices=["sail", "map-elites"])
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--budget", type=int, default=1000)
    e.add_argument("--kappa", type=float, default=1.0)
    e.add_argument("--evaluations", type=int, default=100_000)
    e.add_argument("--every", type=int, default=1000)
    e.add_argument("--out", default="sail-runs")
    add_round_options(e)
    r = sub.add_parser("report")
    r.add_argument("folder")
    p = sub.add_parser("predict")
    p.add_argument("--sizes", type=int, nargs="+", default=[50, 200, 500, 1000])
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--generations", type=int, default=256)
    p.add_argument("--n-illuminate", type=int, nargs="+", default=[50, 300],
                   help="training points of the acquisition illuminations")
    x = sub.add_parser("xfoil")
    x.add_argument("--budget", type=int, default=1000)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--timeout", type=float, default=10.0, help="seconds per XFOIL run")
    x.add_argument("--check", type=int, default=0, help="re-evaluate only this many elites (0: all)")
    x.add_argument("--out", default="sail-runs")
    add_round_options(x)
    args = ap.parse_args(argv)
    {"efficiency": efficiency, "report": report, "predict": predict, "xfoil": xfoil}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
