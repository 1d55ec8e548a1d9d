"""The paper's workflow with checkpoints: illuminate, select, continue.

:func:`run_interruptible` runs MAP-Elites so that a Ctrl-C stops at the end
of a generation and saves a checkpoint; :func:`select_and_continue` applies
a selection to a :class:`~udqd.DesignSession`, continues it and writes the
outputs (pictures, ``metrics.json``, the session); a continuation that a
Ctrl-C stopped is finished by :func:`resume_continuation`. A resumed run
equals an uninterrupted one. ``udqd illuminate|select|loop`` are thin
layers over these.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

#: exit status of a command that a Ctrl-C stopped (128 + SIGINT)
EXIT_INTERRUPTED = 130

#: OUT/checkpoint/: the session, the before archive and continue.json of a stopped continuation
CHECKPOINT = "checkpoint"

DRIFT_NOTE = ("drift: the median over the elites of how far each lies from the selection on the similarity "
              "map, 0 = like the selected elites, 1 = like the deselected ones")


class _StopOnCtrlC:
    """While active, Ctrl-C (SIGINT) asks the run to stop after the
    generation in progress instead of raising in the middle of it, so the
    saved checkpoint is a generation boundary and costs nothing until then.
    A second Ctrl-C raises ``KeyboardInterrupt`` at once (nothing saved)."""

    def __init__(self):
        self.asked = False
        self._old = None

    def _handler(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True
        print("\nstopping after this generation to save a checkpoint (Ctrl-C again to quit without saving)",
              file=sys.stderr)

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def run_interruptible(me, generations: int, *, progress: bool, on_interrupt) -> bool:
    """Run ``me`` (a MapElites) for ``generations``. A Ctrl-C stops it after
    the generation in progress: ``on_interrupt(me)`` is called (to save a
    checkpoint) and False returned; True when all generations ran. A run
    resumed from that checkpoint equals an uninterrupted one."""
    target = me.generation + int(generations)
    with _StopOnCtrlC() as ctrl_c:
        me.run(generations, progress=progress, callback=lambda m: not ctrl_c.asked)
    if me.generation < target:
        on_interrupt(me)
        return False
    return True


def interrupted(what: str, path: Path, resume: str) -> int:
    """Say what a Ctrl-C stopped, where it was saved and how to resume it."""
    print(f"\ninterrupted: {what}; saved {path}", file=sys.stderr)
    print(f"resume with: {resume}", file=sys.stderr)
    return EXIT_INTERRUPTED


def format_metrics(m: dict) -> str:
    """One line of :func:`udqd.metrics.selection_metrics`' numbers."""
    drift = "-" if m["drift"] != m["drift"] else f"{m['drift']:.3f}"
    return f"correct {m['correct']:.1f}%  incorrect {m['incorrect']:.1f}%  drift {drift}  ({m['elites']} elites)"


#: the outputs of each command that ``--force`` must allow to overwrite
RUN_OUTPUTS = ["run.npz", "run.json", "archive.csv"]
SELECT_OUTPUTS = ["metrics.json", "selection.png", "session", "checkpoint"]
LOOP_OUTPUTS = ["loop.json", "before_archive.csv", "metrics.json", "session"]


def saved_task(meta: dict, given, where: str):
    """The task a saved ``run.json`` / ``loop.json`` names: a built-in one from
    its plain settings, the user's own only when ``given`` (``--task``) names
    it again."""
    from .tasks import registry

    kwargs = meta.get("task_kwargs")
    if kwargs is None and meta.get("heading_deg") is not None:
        kwargs = {"heading_deg": meta["heading_deg"]}
    return registry.make_saved(meta.get("task"), kwargs, given=given, where=where)


def _task_flag(name: str) -> str:
    """`` --task NAME`` where a resume needs it (the user's own task), else ''."""
    return f" --task {name}" if isinstance(name, str) and ":" in name else ""


def read_illumination(out, given=None) -> tuple:
    """``(task, meta)`` of the interrupted illumination in ``out``."""
    out = Path(out)
    if not (out / "run.json").exists() or not (out / "checkpoint.npz").exists():
        raise ValueError(f"{out} holds no interrupted run (needs run.json and checkpoint.npz)")
    meta = json.loads((out / "run.json").read_text())
    return saved_task(meta, given, f"the run in {out}"), meta


def read_run(out, given=None) -> tuple:
    """``(task, meta)`` of the finished illumination in ``out``."""
    out = Path(out)
    if not (out / "run.json").exists() or not (out / "run.npz").exists():
        raise FileNotFoundError(f"{out} holds no finished illuminate run (missing run.json or run.npz); "
                                f"run `udqd illuminate --out {out}` first")
    meta = json.loads((out / "run.json").read_text())
    return saved_task(meta, given, f"the run in {out}"), meta


def run_illumination(task, meta: dict, out, *, progress=True, resume=False, options=None, evaluator=None) -> int:
    """Illuminate ``task`` for ``meta["generations"]`` (seed ``meta["seed"]``,
    MapElites ``options``; ``evaluator``: where evaluations run, e.g. a
    :class:`udqd.DaskEvaluator`), saving ``OUT/run.json`` first, then ``run.npz``,
    ``archive.csv`` and the pictures; ``resume``: continue from
    ``OUT/checkpoint.npz``, which a Ctrl-C writes. Returns the exit status."""
    from ._io import atomic_write_text
    from .map_elites import MapElites
    from .pictures import write_archive_outputs

    out = Path(out)
    generations = int(meta["generations"])
    if resume:
        me = MapElites.load(out / "checkpoint.npz", task, evaluator=evaluator)
        print(f"resuming {meta['task']} at generation {me.generation} of {generations}")
    else:
        me = MapElites(task, seed=meta["seed"], evaluator=evaluator, **(options or {}))
        meta = dict(meta, batch_size=me.batch_size, mutation_rate=me.mutation_rate, init=me.init, n_init=me.n_init)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "run.json", json.dumps(meta, indent=2))
        print(f"illuminating {meta['task']}: {generations} generations x {me.batch_size} children, "
              f"seed {meta['seed']}")
    ok = run_interruptible(me, max(generations - me.generation, 0), progress=progress,
                           on_interrupt=lambda m: m.save(out / "checkpoint.npz"))
    if not ok:
        return interrupted(f"generation {me.generation} of {generations}", out / "checkpoint.npz",
                           f"udqd illuminate --resume --out {out}{_task_flag(meta['task'])}")
    run = me.save(out / "run.npz")
    (out / "checkpoint.npz").unlink(missing_ok=True)
    written = [run, out / "run.json"] + write_archive_outputs(task, me.archive, out, "",
                                                              f"{meta['task']}, {generations} generations")
    st = me.archive.stats
    print(f"archive: {st.num_elites} elites ({st.coverage:.1%} of {me.archive.cells} cells), "
          f"best objective {st.obj_min if me.archive.minimize else st.obj_max:.4g}, {me.evaluations} evaluations")
    for p in written:
        print(f"wrote {p}")
    return 0


def read_loop(out, given=None) -> tuple:
    """``(task, meta)`` of the interrupted loop in ``out``."""
    out = Path(out)
    if not (out / "loop.json").exists() or not (out / CHECKPOINT / "session.npz").exists():
        raise ValueError(f"{out} holds no interrupted loop (needs loop.json and {CHECKPOINT}/session.npz)")
    meta = json.loads((out / "loop.json").read_text())
    return saved_task(meta, given, f"the loop in {out}"), meta


def _loop_resume_command(out: Path, meta: dict) -> str:
    """The command that resumes an interrupted loop: the user's own task and
    selector are named again, since loop.json never names code to run."""
    return f"udqd loop --resume --out {out}{_task_flag(meta['task'])}" + (
        f" --selector {meta['selector']}" if meta.get("selector") else "")


def run_loop(task, meta: dict, selector, out, *, progress=True, resume=False) -> int:
    """The paper's loop: a first iteration of ``meta["generations"]``, the
    selection by ``selector`` and ``meta["generations_after"]`` more
    (:func:`select_and_continue`). Saves ``OUT/loop.json`` first; a Ctrl-C
    saves a checkpoint that ``resume=True`` continues. Returns the exit status."""
    from ._io import atomic_write_text
    from .pictures import write_archive_outputs
    from .session import DesignSession

    out = Path(out)
    ckpt = out / CHECKPOINT
    resume_command = _loop_resume_command(out, meta)
    if resume and (ckpt / "continue.json").exists():  # stopped after the selection
        metrics = resume_continuation(out, selector, task, progress=progress, resume_command=resume_command)
        return 0 if metrics is not None else EXIT_INTERRUPTED
    if resume:
        session = DesignSession.load(ckpt, task)
        print(f"resuming the first iteration at generation {session.map_elites.generation} of {meta['generations']}")
    else:
        if meta.get("sail_budget"):  # udqd loop --sail: a session over SAIL
            from .sail import Sail, SailSearch

            search = SailSearch(Sail(task, budget=meta["sail_budget"], seed=meta["seed"]))
            session = DesignSession(task, seed=meta["seed"], map_elites=search)
        else:
            session = DesignSession(task, seed=meta["seed"])  # the task's settings and w_p
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "loop.json", json.dumps(meta, indent=2))
        print(f"{meta['task']}: first iteration, {meta['generations']} generations, seed {meta['seed']}")
    me = session.map_elites
    ok = run_interruptible(me, meta["generations"] - me.generation, progress=progress,
                           on_interrupt=lambda m: session.save(ckpt))
    if not ok:
        return interrupted(f"generation {me.generation} of {meta['generations']}", ckpt, resume_command)
    session.iteration = 1
    for path in write_archive_outputs(task, session.archive, out, "before_", f"{meta['task']}, first iteration"):
        print(f"wrote {path}")
    w = meta["penalty_weight"] if meta["penalty_weight"] is not None else session.penalty_weight
    metrics = select_and_continue(session, selector, meta["variant"], meta["generations_after"], w, out,
                                  progress=progress, resume_command=resume_command, space=meta.get("space", "genome"))
    return 0 if metrics is not None else EXIT_INTERRUPTED


def select_and_continue(session, selector, variant, generations, penalty_weight, out: Path, progress=True,
                        resume_command=None, space="genome") -> dict | None:
    """Select the elites that match ``selector`` (a selector or, for the maze
    tasks, an exit number); the session continues for ``generations``;
    writes the after pictures, the Fig. 6-7 figure, the drift map,
    metrics.json and the session. Returns the metrics. ``space``: the
    selection model describes the genomes or the behaviour descriptors.

    A Ctrl-C during the continuation saves ``OUT/checkpoint`` (resumed by
    :func:`resume_continuation`), prints ``resume_command`` and returns None."""
    from .archives import from_state
    from .metrics import selection_metrics
    from .users import LikeSelection, Mask, as_selector

    selector = as_selector(selector)
    before_archive = from_state(session.archive.state())
    before_coords = session.similarity_map(space)[["tsne_0", "tsne_1"]].to_numpy()
    mask = selector(session.archive)
    print(f"selecting {selector.label}: {int(mask.sum())} of {len(mask)} elites, variant {variant}, "
          f"model on the {space}")
    dec = session.select(mask, variant=variant, penalty_weight=penalty_weight, space=space)
    if isinstance(selector, Mask):  # a fixed mask fits one archive: measure by the decision's model
        selector = LikeSelection(dec, selector.label)
    before = selection_metrics(before_archive, selector, dec)
    plan = {"generations": int(generations), "target": session.map_elites.generation + int(generations),
            "variant": variant, "before": before}
    return _continue(session, selector, plan, before_archive, before_coords, out, progress, resume_command)


def resume_continuation(out: Path, selector, task, progress=True, resume_command=None) -> dict | None:
    """Finish a continuation that a Ctrl-C stopped (``OUT/checkpoint``).
    ``selector`` is the one of the first call; a hand mask is replaced by
    the decision's model, as there."""
    from ._io import load_npz
    from .archives import from_state
    from .session import DesignSession
    from .users import LikeSelection, Mask

    ckpt = Path(out) / CHECKPOINT
    plan = json.loads((ckpt / "continue.json").read_text())
    session = DesignSession.load(ckpt, task)
    before = load_npz(ckpt / "before.npz", "before-selection archive")
    before_archive = from_state({k[len("archive__"):]: v for k, v in before.items() if k.startswith("archive__")})
    if selector is None or isinstance(selector, Mask):
        selector = LikeSelection(session.decisions[-1], plan.get("selection", "hand selection"))
    print(f"resuming the continuation at generation {session.map_elites.generation} of {plan['target']}")
    return _continue(session, selector, plan, before_archive, before["coords"], Path(out), progress, resume_command)


def _continue(session, selector, plan, before_archive, before_coords, out, progress, resume_command):
    from ._io import atomic_savez, atomic_write_text

    me = session.map_elites
    ckpt = out / CHECKPOINT

    def save(_):
        session.save(ckpt)
        atomic_savez(ckpt / "before.npz", coords=before_coords,
                     **{f"archive__{k}": v for k, v in before_archive.state().items()})
        atomic_write_text(ckpt / "continue.json", json.dumps(dict(plan, selection=selector.label), indent=2))

    print(f"continuing for {plan['target'] - me.generation} generations")
    if not run_interruptible(me, plan["target"] - me.generation, progress=progress, on_interrupt=save):
        interrupted(f"the continuation at generation {me.generation} of {plan['target']}", ckpt,
                    resume_command or "the same command with --resume")
        return None
    session.iteration += 1  # the similarity map's cache is keyed by the generation: no reset needed
    metrics = _write_after(session, selector, plan, before_archive, before_coords, out)
    if ckpt.exists():
        import shutil

        shutil.rmtree(ckpt)
    return metrics


def _write_after(session, selector, plan, before_archive, before_coords, out: Path) -> dict:
    """The outputs of a finished continuation: pictures, metrics.json, the session."""
    from ._io import atomic_write_text
    from .metrics import selection_metrics
    from .pictures import write_selection_pictures
    from .udhm import archive_drift
    from .users import ExitSelector

    task, dec, before = session.task, session.decisions[-1], plan["before"]
    after = selection_metrics(session.archive, selector, dec)
    if dec.space == "behaviour":
        after_coords = dec.predict(session.elite_descriptors())
    else:
        after_coords = dec.predict(session.archive.data("dict", fields="solution"))
    drift = archive_drift(dec, session.archive)
    written = write_selection_pictures(task, selector, (before_archive, before_coords),
                                       (session.archive, after_coords), drift, out)
    metrics = {"selection": selector.label, "variant": plan["variant"], "space": dec.space,
               "penalty_weight": dec.penalty_weight, "generations_after": plan["generations"],
               "before": before, "after": after}
    if isinstance(selector, ExitSelector):
        metrics["exit"] = selector.exit
    # NaN (no drift without a model) is not JSON: write null.
    clean = json.loads(json.dumps(metrics), parse_constant=lambda c: None)
    written.append(atomic_write_text(out / "metrics.json", json.dumps(clean, indent=2)))
    written.append(session.save(out / "session"))
    print(f"before: {format_metrics(before)}")
    print(f"after:  {format_metrics(after)}")
    print(DRIFT_NOTE)
    for p in written:
        print(f"wrote {p}")
    return metrics


def read_mask(path, archive):
    """A hand selection from a file as a :class:`~udqd.users.Mask`: a
    ``.npy`` bool (or 0/1) array with one entry per elite in
    ``archive.data()`` order, or a CSV with one column of cell indices
    (optional header ``index`` or ``cell``)."""
    from .users import Mask, check_mask

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no selection file {path}")
    cells = archive.data("dict", fields="index")
    if path.suffix == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except ValueError as exc:
            raise ValueError(f"{path}: not a plain .npy array ({exc})") from None
        return Mask(check_mask(raw, len(cells), f"{path}: the mask"), path.stem)
    import pandas as pd

    # Read as text: a cell index is a whole number; 18.7 is not cell 18, and
    # a number beyond int64 is an error, not an overflow.
    try:
        col = pd.read_csv(path, header=None, dtype=str, keep_default_na=False).iloc[:, 0].str.strip()
    except (ValueError, pd.errors.ParserError) as exc:
        raise ValueError(f"{path}: expected one column of cell indices ({exc})") from None
    if len(col) and col.iloc[0] in ("index", "cell"):
        col = col.iloc[1:]
    bad = [v for v in col if not (v.isdigit() and len(v) <= 18)]
    if bad:
        raise ValueError(f"{path}: expected one column of cell indices (whole numbers >= 0), got {bad[0]!r}")
    chosen = col.astype(np.int64).to_numpy()
    unknown = np.setdiff1d(chosen, cells)
    if len(unknown):
        raise ValueError(f"{path}: {len(unknown)} cell(s) hold no elite, e.g. {unknown[:5].tolist()}")
    return Mask(np.isin(cells, chosen), path.stem)
