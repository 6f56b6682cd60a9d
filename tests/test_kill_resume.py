"""A training run killed with SIGKILL at any moment, also in the middle of writing a checkpoint,
or stopped with SIGTERM (it saves where it stands first), resumes from its last complete
checkpoint and ends with the metrics of an uninterrupted run (bitwise, CPU); a checkpoint damaged
afterwards (a truncated array file, an emptied metadata file) is moved aside and the next older
one restored; a resume with another config is refused with the reason. The runs train on the
point hand (``conftest.POINT``): what is tested is the runner's, not the physics'."""

from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import time

import jax.numpy as jnp
import pytest

import train
from clfd_jax.config import config_to_dict, load_config, paper_setting
from clfd_jax.running import metrics_log, runner
from clfd_jax.running.checkpoint import ResumeError, RunCheckpoints
from conftest import POINT, POINT_TASK

ARGS = [
    "--task", "reach_v0", "--method", "awac", "learner.policy_hidden=[32]", "learner.critic_hidden=[32]",
    "learner.batch_size=16", "learner.buffer_capacity=5000", "demos.pool_size=4", "demos.num_offline_demos=2",
    "learner.offline_updates=20",
    "train.episodes_per_iteration=2", "run.total_env_steps=1500", "run.eval_every=50", "run.eval_episodes=4",
    "run.checkpoint_every=100", POINT, "--no-progress",
]


def args_config():
    """The config train.py builds from ``ARGS``."""
    return load_config(None, [*paper_setting(ARGS[1], ARGS[3]), *(a for a in ARGS[4:] if not a.startswith("--"))])


RUN = runner.run_name(args_config())  # its folder's name
# Runs train.py in this interpreter after making the second checkpoint save kill the process
# while orbax is still writing it (the save is asynchronous; the kill lands before it is final).
KILL_IN_SECOND_SAVE = """
import os, signal, sys
import orbax.checkpoint as ocp
calls = {"n": 0}
real = ocp.CheckpointManager.wait_until_finished
def wait(self):
    calls["n"] += 1
    if calls["n"] == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return real(self)
ocp.CheckpointManager.wait_until_finished = wait
import train
sys.exit(train.main(sys.argv[1:]))
"""


def _curve(run_dir):
    return [(e["env_steps"], e["success_rate"], e["eval_length"])
            for e in metrics_log.read(run_dir / "metrics.jsonl", "eval")]


def _steps(ckpts):
    return sorted(int(p.name) for p in ckpts.iterdir() if p.name.isdigit()) if ckpts.is_dir() else []


@pytest.fixture(scope="module")
def whole_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    assert train.main([*ARGS, f"run.out_dir={out}"]) == 0
    return out / RUN


@pytest.fixture(scope="module")
def uninterrupted(whole_run):
    return _curve(whole_run)


def _resume_and_compare(run_dir, uninterrupted, capsys):
    assert not (run_dir / "summary.json").exists()  # it was killed before the end
    assert train.main([*ARGS, f"run.out_dir={run_dir.parent}"]) == 1  # a fresh start must not clobber it
    assert "--resume" in capsys.readouterr().err
    assert train.main(["--resume", str(run_dir), "learner.lam=0.5", "--no-progress"]) == 1  # another config: refused
    assert "learner.lam: 0.3 -> 0.5" in capsys.readouterr().err
    assert train.main(["--resume", str(run_dir), "--no-progress"]) == 0
    assert _curve(run_dir) == uninterrupted


def test_killed_mid_run_resumes_to_the_uninterrupted_metrics(uninterrupted, tmp_path, capsys):
    proc = subprocess.Popen([sys.executable, "train.py", *ARGS, f"run.out_dir={tmp_path}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ.copy())
    ckpts = tmp_path / RUN / "checkpoints"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not _steps(ckpts):
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be killed: " + proc.stderr.read().decode()[-2000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    _resume_and_compare(tmp_path / RUN, uninterrupted, capsys)


def test_sigterm_saves_the_last_complete_iteration_and_resumes_to_the_uninterrupted_metrics(uninterrupted, tmp_path,
                                                                                           capsys):
    """A scheduler's SIGTERM stops a run as Ctrl-C does: it checkpoints where it stands, says so
    and how to continue, and exits 130."""
    proc = subprocess.Popen([sys.executable, "train.py", *ARGS, f"run.out_dir={tmp_path}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ.copy())
    run_dir = tmp_path / RUN
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not _steps(run_dir / "checkpoints"):
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be stopped: " + proc.stderr.read().decode()[-2000:]
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate()[1].decode()
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err, err[-2000:]
    said = re.search(r"interrupted at env step (\d+), saved there; continue with `python train.py --resume (.+)`", err)
    assert said and pathlib.Path(said[2]) == run_dir, err[-2000:]
    assert int(said[1]) in _steps(run_dir / "checkpoints")
    _resume_and_compare(run_dir, uninterrupted, capsys)


def test_killed_during_a_checkpoint_save_resumes_from_the_last_complete_one(uninterrupted, tmp_path, capsys):
    proc = subprocess.run([sys.executable, "-c", KILL_IN_SECOND_SAVE, *ARGS, f"run.out_dir={tmp_path}"],
                          capture_output=True, env=os.environ.copy())
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    run_dir = tmp_path / RUN
    left = sorted(p.name for p in (run_dir / "checkpoints").iterdir())
    assert len(_steps(run_dir / "checkpoints")) == 1 and len(left) == 2, left  # one complete, one cut off mid-write
    _resume_and_compare(run_dir, uninterrupted, capsys)


def test_a_checkpoint_of_another_state_structure_is_refused_with_what_to_do(tmp_path):
    """A checkpoint written by a version whose TrainState had other fields (e.g. before
    ``live``) gets a ResumeError that says so, not orbax's tree diff alone."""
    old = RunCheckpoints(tmp_path)
    old.save(100, {"env_steps": jnp.zeros(())}, {"segment": 1})
    old.close()
    diff = r"live: - Item: True - Metadata: MISSING"
    with pytest.raises(ResumeError, match=rf"another state structure .*{diff}.*start the run anew"):
        RunCheckpoints(tmp_path).latest({"env_steps": jnp.zeros(()), "live": jnp.ones((), bool)})


def test_a_key_newer_than_the_run_must_be_named_on_resume_when_its_method_reads_it(tmp_path):
    """A run folder written before ``learner.offline_batch_size`` existed: today's default would
    silently enter its config record, so the resume asks for the value it ran with; a newer key
    the method does not read (``ddpgfd_bc.lambda1`` under AWAC) is no obstacle."""
    import yaml

    cfg = args_config()
    run_dir = tmp_path / RUN
    (run_dir / "checkpoints" / "100").mkdir(parents=True)
    saved = yaml.safe_load(yaml.safe_dump(config_to_dict(cfg)))
    del saved["learner"]["offline_batch_size"], saved["ddpgfd_bc"]["lambda1"]
    (run_dir / "config.yaml").write_text(yaml.safe_dump(saved))
    with pytest.raises(ResumeError, match=r"learner\.offline_batch_size: \(absent\) -> .*came to clfd-jax after "
                                          r"this run began.*--resume .* learner\.offline_batch_size=\.\.\."):
        runner.check_resumable(cfg, run_dir, resume=True)
    runner.check_resumable(cfg, run_dir, resume=True, declared=["learner.offline_batch_size"])
    with pytest.raises(ResumeError, match=r"learner\.lam: [0-9.]+ -> 2\.0"):  # a key it has may not change
        runner.check_resumable(dataclasses.replace(cfg, learner=dataclasses.replace(cfg.learner, lam=2.0)),
                               run_dir, resume=True, declared=["learner.offline_batch_size", "learner.lam"])


def _truncate_largest_array_file(step_dir):
    data = max((step_dir / "state").rglob("d/*"), key=lambda p: p.stat().st_size)
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])


def _empty_metadata(step_dir):
    (step_dir / "state" / "_METADATA").write_text("")


@pytest.mark.parametrize("damage", [_truncate_largest_array_file, _empty_metadata], ids=["truncated", "emptied"])
def test_a_damaged_checkpoint_is_set_aside_and_the_older_one_restored(damage, tmp_path):
    ckpts = RunCheckpoints(tmp_path)
    for step in (100, 200):
        ckpts.save(step, {"x": jnp.arange(1000.0) + step}, {"step": step})
    ckpts.close()
    damage(tmp_path / "checkpoints" / "200")
    messages = []
    ckpts = RunCheckpoints(tmp_path, log=messages.append)
    state, meta = ckpts.latest({"x": jnp.zeros(1000)})
    assert meta == {"step": 100} and float(state["x"][0]) == 100.0
    assert ckpts.damaged == [tmp_path / "checkpoints_damaged" / "200"] and ckpts.damaged[0].is_dir()
    assert "checkpoint of env step 200 does not restore" in messages[0] and "checkpoints_damaged" in messages[0]
    assert messages[1] == "resuming from the checkpoint of env step 100 instead"
    ckpts.save(200, {"x": jnp.arange(1000.0) + 200}, {"step": 200})  # the step can be written again
    assert ckpts.latest({"x": jnp.zeros(1000)})[1] == {"step": 200}
    ckpts.close()


def test_no_checkpoint_that_restores_is_a_resume_error(tmp_path):
    ckpts = RunCheckpoints(tmp_path)
    ckpts.save(100, {"x": jnp.arange(1000.0)}, {"step": 100})
    ckpts.close()
    _empty_metadata(tmp_path / "checkpoints" / "100")
    with pytest.raises(ResumeError, match="no checkpoint .* restores .*checkpoints_damaged.*start the run anew"):
        RunCheckpoints(tmp_path, log=lambda m: None).latest({"x": jnp.zeros(1000)})


def test_a_resume_past_a_damaged_newest_checkpoint_gives_the_uninterrupted_metrics(whole_run, uninterrupted, tmp_path,
                                                                                    capsys):
    run_dir = tmp_path / whole_run.name
    shutil.copytree(whole_run, run_dir)
    newest = max(_steps(run_dir / "checkpoints"))
    _truncate_largest_array_file(run_dir / "checkpoints" / str(newest))
    assert train.main(["--resume", str(run_dir), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert f"checkpoint of env step {newest} does not restore (OUT_OF_RANGE" in err and "resuming from" in err
    assert "Traceback" not in err
    assert _curve(run_dir) == uninterrupted


def test_a_finished_run_s_policy_loads_evaluates_and_shows_its_episode(whole_run, tmp_path, capsys):
    """``clfd_jax.load_policy``: the newest checkpoint's policy, jittable, with the success the run
    measured at its end on the protocol's starts; ``train.py eval`` and its ``--view``."""
    import json

    import jax
    import numpy as np

    import clfd_jax

    policy = clfd_jax.load_policy(whole_run)
    final = metrics_log.read(whole_run / "metrics.jsonl", "eval")[-1]
    assert policy.env_steps == final["env_steps"]
    assert policy.evaluate()["success_rate"] == final["success_rate"]
    action = jax.jit(policy)(np.zeros(policy.env.observation_size, np.float32))
    assert action.shape == (3,) and bool(np.all(np.abs(action) <= 1))
    out = tmp_path / "episode.html"
    assert train.main(["eval", str(whole_run), "--start=0.15,0.05,0.03", "--view", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["starts"] == "given" and len(result["episodes"]) == 1 and out.stat().st_size > 0
    assert result["views"][0]["length"] == result["episodes"][0]["length"]
    assert train.main(["eval", str(tmp_path / "nothing")]) == 2
    assert "no run folder" in capsys.readouterr().err
    assert train.main(["--resume", str(tmp_path / "nothing")]) == 2
    assert f"no run folder {tmp_path / 'nothing'}" in capsys.readouterr().err


def test_a_train_py_run_prints_no_warning_lines(whole_run, tmp_path):
    """A user's whole command, in its own interpreter (programs from the compile cache the fixture
    filled): a line before compiling, one before AWAC's offline phase, the bar, the summary;
    nothing a user cannot act on."""
    proc = subprocess.run([sys.executable, "train.py", *ARGS[:-1], "run.total_env_steps=200",
                           f"run.out_dir={tmp_path}"],
                          capture_output=True, text=True, env=os.environ.copy(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [line.strip() for line in proc.stderr.replace("\r", "\n").splitlines() if line.strip()]
    assert lines[0].startswith(f"compiling {POINT_TASK} / awac")
    assert lines[1].startswith("offline phase: 20 updates of 128 rows on the demos")
    noise = [line for line in lines if "step/s" not in line and "?step" not in line and not line.startswith("compiling")
             and not line.startswith("ran ") and not line.startswith("offline phase: ")]
    assert noise == [], noise
    assert not any("warn" in line.lower() for line in lines)
    assert "success: final" in proc.stdout and proc.stdout.count("\n") <= 5


def test_an_interrupt_during_a_save_waits_for_the_save_to_finish():
    """Ctrl-C or SIGTERM mid-save is delivered after it: the save is never cut short."""
    from clfd_jax.running.checkpoint import signals_held

    done = []
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # a pytest-xdist worker ignores SIGINT
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_held():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # a signal arriving here would interrupt the block
                done.append(True)
        assert done == [True]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)
