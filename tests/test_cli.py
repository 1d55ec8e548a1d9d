"""The udqd command: help and version, arguments checked before any work,
outputs never overwritten silently, Ctrl-C saves and --resume continues,
any task by MODULE:FACTORY."""

import json

import numpy as np
import pytest

import udqd
from udqd.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    return code, capsys.readouterr()


def test_version_and_help_show_defaults(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and udqd.__version__ in capsys.readouterr().out
    for cmd in ("loop", "illuminate", "select", "demo", "table1"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = capsys.readouterr().out
        assert "default" in text and len(text.splitlines()[2]) > 0, cmd


@pytest.mark.parametrize("argv", [
    ["illuminate", "--generations", "0"],
    ["illuminate", "--generations", "-3"],
    ["loop", "--generations-after", "-1"],
    ["illuminate", "--mutation-rate", "nan"],
    ["select", "--run", "x", "--variant", "bogus"],
])
def test_bad_numbers_are_rejected_by_the_parser(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv + ["--out", str(tmp_path / "o")] if argv[0] != "select" else argv)
    assert e.value.code == 2
    assert not (tmp_path / "o").exists()  # nothing was written


def test_inapplicable_and_bad_options_fail_before_work(tmp_path, capsys):
    out = tmp_path / "o"
    code, text = _run(capsys, "illuminate", "--task", "planning", "--heading", "90", "--out", str(out))
    assert code == 2 and "--heading applies to the control task only" in text.err and not out.exists()
    code, text = _run(capsys, "illuminate", "--task", "nope", "--out", str(out))
    assert code == 2 and "unknown task" in text.err and not out.exists()
    f = tmp_path / "file"
    f.write_text("x")
    code, text = _run(capsys, "illuminate", "--out", str(f), "--generations", "1")
    assert code == 2 and "is a file" in text.err
    code, text = _run(capsys, "loop", "--task", "cli_tasks:Sphere", "--out", str(out), "--quiet")
    assert code == 2 and "has no ring exits" in text.err and not out.exists()


def test_any_task_by_module_factory_and_no_silent_overwrite(tmp_path, capsys):
    run = tmp_path / "run"
    code, text = _run(capsys, "illuminate", "--task", "cli_tasks:Sphere", "--task-arg", "dim=4",
                      "--out", str(run), "--quiet")
    assert code == 0, text.err
    meta = json.loads((run / "run.json").read_text())
    assert meta["task"] == "cli_tasks:Sphere" and meta["task_kwargs"] == {"dim": 4} and meta["generations"] == 30
    code, text = _run(capsys, "illuminate", "--task", "cli_tasks:Sphere", "--out", str(run), "--quiet")
    assert code == 2 and "--force" in text.err
    sel = tmp_path / "sel"
    argv = ["select", "--run", str(run), "--selector", "cli_tasks:right_half", "--out", str(sel), "--quiet"]
    code, text = _run(capsys, *argv)  # run.json names the user's factory: it is not imported from the file
    assert code == 2 and "pass --task cli_tasks:Sphere" in text.err and not sel.exists()
    argv += ["--task", "cli_tasks:Sphere"]
    code, text = _run(capsys, *argv)
    assert code == 0, text.err
    m = json.loads((sel / "metrics.json").read_text())
    assert m["selection"] == "right_half" and (sel / "selection.png").exists()
    code, text = _run(capsys, *argv)
    assert code == 2 and "--force" in text.err  # a second select does not overwrite
    code, text = _run(capsys, *argv, "--force")
    assert code == 0
    code, text = _run(capsys, "select", "--run", str(run), "--exit", "1", "--out", str(tmp_path / "s2"),
                      "--task", "cli_tasks:Sphere")
    assert code == 2 and "has no ring exits" in text.err


def test_ctrl_c_saves_and_resume_equals_an_uninterrupted_run(tmp_path, capsys):
    out = tmp_path / "cut"
    code, text = _run(capsys, "illuminate", "--task", "cli_tasks:Interrupted", "--out", str(out), "--quiet")
    assert code == 130
    assert "resume with: udqd illuminate --resume --out" in text.err and (out / "checkpoint.npz").exists()
    assert not (out / "run.npz").exists()
    assert "--task cli_tasks:Interrupted" in text.err  # the resume command names the user's task again
    code, text = _run(capsys, "illuminate", "--resume", "--out", str(out), "--quiet")
    assert code == 2 and "pass --task cli_tasks:Interrupted" in text.err  # run.json never names code to run
    code, text = _run(capsys, "illuminate", "--resume", "--out", str(out), "--quiet", "--task", "cli_tasks:Interrupted")
    assert code == 0, text.err
    assert not (out / "checkpoint.npz").exists()
    whole = tmp_path / "whole"
    code, _ = _run(capsys, "illuminate", "--task", "cli_tasks:Sphere", "--out", str(whole), "--quiet")
    assert code == 0
    import cli_tasks

    a = udqd.MapElites.load(out / "run.npz", cli_tasks.Interrupted())
    b = udqd.MapElites.load(whole / "run.npz", cli_tasks.Sphere())
    assert a.generation == b.generation == 30
    for k, v in b.archive.data().items():
        np.testing.assert_array_equal(a.archive.data()[k], v)


def test_register_command_adds_a_subcommand(capsys):
    from udqd import cli

    cli.register_command("hello-test", help="say hello", description="Say hello.",
                         setup=lambda p: p.add_argument("--name", default="you", help="who"),
                         run=lambda a: print(f"hello {a.name}") or 0)
    try:
        code, text = _run(capsys, "hello-test", "--name", "udqd")
        assert code == 0 and text.out.strip() == "hello udqd"
        with pytest.raises(ValueError):
            cli.register_command("hello-test", help="", description="", setup=None, run=None)
    finally:
        cli._COMMANDS.pop("hello-test")


def test_a_command_with_subcommands_registers_by_the_same_call(capsys):
    from udqd import cli

    def setup(p):
        sub = p.add_subparsers(dest="what", required=True)
        for word in ("hi", "bye"):
            sub.add_parser(word).set_defaults(func=lambda a: print(f"{a.what}!") or 0)

    cli.register_command("greet-test", help="greet", description="Greet.", setup=setup)
    try:
        for word in ("hi", "bye"):
            code, text = _run(capsys, "greet-test", word)
            assert code == 0 and text.out.strip() == f"{word}!"
        with pytest.raises(SystemExit):
            main(["greet-test"])  # its subcommand is required
    finally:
        cli._COMMANDS.pop("greet-test")


def test_every_command_is_registered_one_way_and_set_up_only_when_run():
    from udqd import cli

    assert {"loop", "illuminate", "select", "demo", "ui", "experiment", "table1"} <= set(cli._COMMANDS)
    full = cli.build_parser()
    sub = next(a for a in full._actions if a.dest == "command")
    assert "--session" in sub.choices["ui"].format_help()
    assert "penalty-sweep" in sub.choices["experiment"].format_help()
    only = cli.build_parser("illuminate")
    sub = next(a for a in only._actions if a.dest == "command")
    assert "--generations" in sub.choices["illuminate"].format_help()
    assert "--session" not in sub.choices["ui"].format_help()  # named, not set up
    args = only.parse_args(["illuminate", "--task", "control", "--heading", "45"])
    assert args.func is cli._illuminate and args.heading == 45.0


def test_task_options_read_and_check_the_same_everywhere():
    import argparse

    from udqd import task_options

    p = argparse.ArgumentParser()
    task_options.add_task_options(p)
    task_options.add_descriptor(p)
    args = p.parse_args(["--task", "control", "--heading", "12.5", "--task-arg", "steps=500",
                         "--task-arg", "name=x", "--descriptor", "multiscale"])
    assert task_options.task_kwargs(args) == {"steps": 500, "name": "x", "heading_deg": 12.5,
                                              "descriptor": "multiscale"}
    args = p.parse_args([])
    assert task_options.task_kwargs(args) == {} and args.task == "planning"
    with pytest.raises(ValueError, match="control task only"):
        task_options.task_kwargs(p.parse_args(["--task", "planning", "--heading", "1"]))
    with pytest.raises(ValueError, match="planning and control"):
        task_options.task_kwargs(p.parse_args(["--task", "airfoil", "--descriptor", "multiscale"]))
    for bad in (["--heading", "nan"], ["--task-arg", "no-equals"], ["--task-arg", "1x=2"],
                ["--descriptor", "spiral"]):
        with pytest.raises(SystemExit):
            p.parse_args(bad)


def test_a_run_saves_the_descriptor_it_was_made_with(tmp_path, capsys):
    from udqd import workflow

    for task, want in (("control", "multiscale"), ("planning", "arc")):
        run = tmp_path / task
        extra = ["--task-arg", "steps=20"] if task == "control" else []
        code, text = _run(capsys, "illuminate", "--task", task, *extra, "--generations", "1", "--out", str(run),
                          "--quiet")
        assert code == 0, text.err
        meta = json.loads((run / "run.json").read_text())
        assert meta["task_kwargs"]["descriptor"] == want
        assert workflow.saved_task(meta, None, "run.json").descriptor_kind == want
        old = dict(meta, task_kwargs={k: v for k, v in meta["task_kwargs"].items() if k != "descriptor"})
        assert workflow.saved_task(old, None, "run.json").descriptor_kind == "arc"  # written before it was saved


def test_the_drift_printed_says_what_it_means(tmp_path, capsys):
    code, text = _run(capsys, "loop", "--task", "cli_tasks:Sphere", "--selector", "cli_tasks:right_half",
                      "--variant", "udhm", "--out", str(tmp_path / "loop"), "--quiet")
    assert code == 0, text.err
    lines = text.out.splitlines()
    before = next(i for i, l in enumerate(lines) if l.startswith("before: "))
    assert lines[before + 1].startswith("after: ")
    assert "0 = like the selected elites, 1 = like the deselected ones" in lines[before + 2]


def test_ctrl_c_in_loop_and_resume(tmp_path, capsys):
    import cli_tasks

    cli_tasks.Interrupted.done = False
    out = tmp_path / "loop"
    argv = ["loop", "--task", "cli_tasks:Interrupted", "--selector", "cli_tasks:right_half", "--variant", "udhm",
            "--out", str(out), "--quiet"]
    code, text = _run(capsys, *argv)
    assert code == 130 and "resume with: udqd loop --resume --out" in text.err
    assert "--task cli_tasks:Interrupted --selector cli_tasks:right_half" in text.err  # named again to resume
    assert (out / "checkpoint" / "session.npz").exists() and not (out / "metrics.json").exists()
    code, text = _run(capsys, *argv)
    assert code == 2 and "--force" in text.err  # a new loop does not overwrite the interrupted one
    code, text = _run(capsys, "loop", "--resume", "--out", str(out), "--quiet")
    assert code == 2 and "pass --task cli_tasks:Interrupted" in text.err  # loop.json never names code to run
    code, text = _run(capsys, "loop", "--resume", "--out", str(out), "--quiet", "--task", "cli_tasks:Interrupted")
    assert code == 2 and "pass --selector cli_tasks:right_half" in text.err
    code, text = _run(capsys, "loop", "--resume", "--out", str(out), "--quiet", "--task", "cli_tasks:Interrupted",
                      "--selector", "cli_tasks:right_half")
    assert code == 0, text.err
    m = json.loads((out / "metrics.json").read_text())
    assert m["variant"] == "udhm" and m["selection"] == "right_half"
    back = udqd.DesignSession.load(out / "session", cli_tasks.Interrupted())
    assert back.map_elites.generation == 30 + 10 and back.iteration == 2
    assert not (out / "checkpoint").exists()


def test_wrong_task_options_are_named(tmp_path, capsys):
    code, text = _run(capsys, "illuminate", "--task", "planning", "--task-arg", "wheels=3", "--out", str(tmp_path))
    assert code == 2 and "does not take the options ['wheels']" in text.err
    code, text = _run(capsys, "illuminate", "--task", "control", "--task-arg", "steps=2.5", "--out", str(tmp_path))
    assert code == 2 and "steps must be an integer" in text.err


def test_select_by_mask_and_a_second_round_of_a_session(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["illuminate", "--task", "cli_tasks:Sphere", "--out", str(run), "--quiet"]) == 0
    me = udqd.MapElites.load(run / "run.npz", __import__("cli_tasks").Sphere())
    n = len(me.archive)
    mask = np.zeros(n, bool)
    mask[: n // 3] = True
    np.save(tmp_path / "pick.npy", mask)
    code, text = _run(capsys, "select", "--run", str(run), "--mask", str(tmp_path / "pick.npy"),
                      "--variant", "udhm", "--quiet", "--task", "cli_tasks:Sphere")
    assert code == 0, text.err
    assert "selecting pick: " + f"{n // 3} of {n}" in text.out
    session_dir = run / "select-pick-udhm" / "session"
    cells = udqd.DesignSession.load(session_dir, __import__("cli_tasks").Sphere()).archive.data()["index"][:3]
    (tmp_path / "cells.csv").write_text("index\n" + "\n".join(str(c) for c in cells) + "\n")
    code, text = _run(capsys, "select", "--session", str(session_dir), "--mask", str(tmp_path / "cells.csv"),
                      "--quiet")
    assert code == 2 and "pass --task cli_tasks:Sphere" in text.err
    code, text = _run(capsys, "select", "--session", str(session_dir), "--mask", str(tmp_path / "cells.csv"),
                      "--quiet", "--task", "cli_tasks:Sphere")
    assert code == 0, text.err
    back = udqd.DesignSession.load(session_dir, __import__("cli_tasks").Sphere())
    assert len(back.decisions) == 2 and int(back.decisions[1].selected.sum()) == 3
    with pytest.raises(SystemExit):  # --mask, --exit and --selector exclude each other
        main(["select", "--run", str(run), "--mask", str(tmp_path / "pick.npy"), "--exit", "1"])
    np.save(tmp_path / "short.npy", mask[:-1])
    code, text = _run(capsys, "select", "--run", str(run), "--mask", str(tmp_path / "short.npy"), "--force",
                      "--task", "cli_tasks:Sphere")
    assert code == 2 and "one entry per elite" in text.err


def _same_sessions(a, b):
    assert a.map_elites.generation == b.map_elites.generation and a.iteration == b.iteration
    for k, v in b.archive.data().items():
        np.testing.assert_array_equal(a.archive.data()[k], v)


def test_ctrl_c_after_the_selection_saves_and_resume_equals_an_uninterrupted_loop(tmp_path, capsys):
    import cli_tasks

    common = ["--selector", "cli_tasks:right_half", "--variant", "combined", "--quiet"]
    code, text = _run(capsys, "loop", "--task", "cli_tasks:Sphere", "--out", str(tmp_path / "whole"), *common)
    assert code == 0, text.err
    cli_tasks.Interrupted.done = False
    out = tmp_path / "cut"
    # The first iteration takes about 32 evaluations: the 36th is in the continuation.
    code, text = _run(capsys, "loop", "--task", "cli_tasks:Interrupted", "--task-arg", "stop_at=36",
                      "--out", str(out), *common)
    assert code == 130 and "resume with: udqd loop --resume --out" in text.err, text.err
    assert (out / "checkpoint" / "continue.json").exists() and not (out / "metrics.json").exists()
    assert (out / "before_archive.csv").exists()  # the first iteration's outputs are written
    code, text = _run(capsys, "loop", "--resume", "--out", str(out), "--quiet", "--task", "cli_tasks:Interrupted",
                      "--selector", "cli_tasks:right_half")
    assert code == 0, text.err
    assert "resuming the continuation" in text.out and not (out / "checkpoint").exists()
    a = udqd.DesignSession.load(out / "session", cli_tasks.Interrupted())
    b = udqd.DesignSession.load(tmp_path / "whole" / "session", cli_tasks.Sphere())
    _same_sessions(a, b)
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (out, tmp_path / "whole"))
    assert ma == mb


def test_ctrl_c_in_select_prints_the_resume_command_and_resumes(tmp_path, capsys):
    import cli_tasks

    run = tmp_path / "run"
    code, text = _run(capsys, "illuminate", "--task", "cli_tasks:Interrupted", "--task-arg", "stop_at=1000",
                      "--out", str(run), "--quiet")
    assert code == 0, text.err
    cli_tasks.Interrupted.done = False
    mask = tmp_path / "mine.npy"
    n = len(udqd.MapElites.load(run / "run.npz", cli_tasks.Interrupted()).archive)
    np.save(mask, np.arange(n) % 3 == 0)
    cli_tasks.Interrupted.stop_at_override = 4  # the 4th evaluation after loading: in the continuation
    argv = ["select", "--run", str(run), "--mask", str(mask), "--out", str(tmp_path / "sel"), "--quiet",
            "--task", "cli_tasks:Interrupted"]
    try:
        code, text = _run(capsys, *argv)
    finally:
        cli_tasks.Interrupted.stop_at_override = None
    assert code == 130 and "resume with: udqd select --run" in text.err and "--resume" in text.err
    code, text = _run(capsys, *argv)
    assert code == 2 and "--force" in text.err  # the interrupted select is not overwritten
    code, text = _run(capsys, *argv, "--resume")
    assert code == 0, text.err
    m = json.loads((tmp_path / "sel" / "metrics.json").read_text())
    assert m["selection"] == "mine" and m["generations_after"] == 10
    s = udqd.DesignSession.load(tmp_path / "sel" / "session", cli_tasks.Interrupted())
    assert s.iteration == 2 and s.map_elites.generation == 30 + 10 and len(s.decisions) == 1


def test_a_real_ctrl_c_stops_at_a_generation_and_resumes(tmp_path):
    """SIGINT to a running `udqd illuminate` process: exit 130 with a
    checkpoint at a generation boundary; --resume finishes the run."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    env = dict(os.environ, PYTHONPATH=str(Path(udqd.__file__).resolve().parents[1]))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "udqd.cli", "illuminate", "--generations", "200000", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().startswith(b"illuminating planning")
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert b"resume with: udqd illuminate --resume" in err
    me = udqd.MapElites.load(out / "checkpoint.npz", udqd.tasks.registry.make("planning"))
    assert 0 < me.generation < 200000 and len(me.archive) > 0


def test_space_behaviour_models_what_the_solutions_do(tmp_path, capsys):
    out = tmp_path / "o"
    code, text = _run(capsys, "loop", "--task", "cli_tasks:Sphere", "--selector", "cli_tasks:right_half",
                      "--space", "behaviour", "--out", str(out), "--quiet")
    assert code == 2 and "needs a task with a behaviour descriptor" in text.err and not out.exists()
    code, text = _run(capsys, "loop", "--generations", "300", "--generations-after", "40", "--exit", "2",
                      "--space", "behaviour", "--out", str(out), "--quiet")
    assert code == 0, text.err
    m = json.loads((out / "metrics.json").read_text())
    assert m["space"] == "behaviour" and m["exit"] == 2
    s = udqd.DesignSession.load(out / "session")
    assert [d.space for d in s.decisions] == ["behaviour"]
    assert s.decisions[0].descriptors.shape == (len(s.decisions[0].genomes), 64)
