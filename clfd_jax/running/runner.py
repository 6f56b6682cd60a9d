"""One training run on the host: demo pool, trainer, evaluation schedule, logs, progress bar.

The jitted work is all in ``Trainer.iteration`` / ``Trainer.evaluate``; this loop only decides
when to evaluate (every ``run.eval_every`` env steps), writes ``metrics.jsonl`` (+ TensorBoard),
shows progress and stops at ``run.total_env_steps``.
"""

from __future__ import annotations

import json
import math
import pathlib
import sys
import time
from typing import Any

import jax
import numpy as np

from clfd_jax import methods
from clfd_jax.analysis import stats
from clfd_jax.running import compile_cache
from clfd_jax.running.checkpoint import ResumeError, RunCheckpoints
from clfd_jax.config import Config, config_to_dict, read_yaml, run_name, save_config
from clfd_jax.running.metrics_log import MetricsLog
from clfd_jax.core.trainer import Trainer, TrainState
from clfd_jax.methods.base import answered_on_host
from envs import demo_pool
from envs.trajectory import Trajectory


class TrainingDiverged(RuntimeError):
    """Losses became NaN or infinite."""


def diverged(first_nonfinite_update):
    """Whether iterations (a scalar or an array of their ``first_nonfinite_update``) had a non-finite
    update: read from that exact integer index, not the ``finite`` fraction (a float division,
    approximate on a GPU)."""
    return np.asarray(first_nonfinite_update) >= 0


def divergence_source(before: TrainState, after: TrainState) -> str:
    """Where a diverged iteration's non-finite values are, for its error message: in the replay
    data, and if so how far into the iteration the first bad roll-out row was written (the
    iteration's first roll-outs ran the last finite policy, so non-finite rows there come from
    the environment), or only in the learner. Host-side, after the fact: training pays nothing."""
    found = []
    for name in ("demo_buffer", "rollout_buffer"):
        buf = getattr(after, name)
        size, capacity = int(buf.size), int(buf.data.reward.shape[0])
        rows = np.concatenate([np.asarray(a).reshape(capacity, -1) for a in jax.device_get(vars(buf.data)).values()], 1)
        bad = np.flatnonzero(~np.isfinite(rows[:size]).all(axis=1))
        if bad.size:
            start = int(getattr(before, name).insert)
            first = int(np.min((bad - start) % capacity))  # in write order from this iteration's first row
            where = f"the first written {first} rows into this iteration" if first < int(after.env_steps - before.env_steps) \
                else "written before this iteration"
            found.append(f"{name}: {bad.size} of {size} rows, {where}")
    if found:
        return "non-finite transitions in the replay data: " + "; ".join(found)
    return "the replay data is finite: the learner itself diverged"


def load_pool(cfg: Config, env, key: jax.Array) -> Trajectory:
    """The task's demo pool: loaded from ``demos.pool_path``, or built with the oracle."""
    D = cfg.demos
    if D.pool_path:
        return demo_pool.load(D.pool_path, env)
    return demo_pool.build(env, key, D.pool_size, D.noise, D.speed)


def initial_state(trainer: Trainer, cfg: Config):
    """A run's state before its first iteration: the demo pool and ``Trainer.init``, both from
    ``run.seed``, with ``cfg``'s traced hyperparameters for a learner's offline phase (a sweep
    builds its runs' states with this too, so they are the same runs)."""
    k_pool, k_init = jax.random.split(jax.random.PRNGKey(cfg.run.seed))
    return trainer.init(k_init, load_pool(cfg, trainer.env, k_pool), trainer.hparams_for(cfg))


def state_template(trainer: Trainer, cfg: Config, sharding=None):
    """The shapes and dtypes of ``initial_state`` (on ``sharding``; default: the first device),
    for a checkpoint to restore into: nothing is simulated, no offline phase runs."""
    sharding = sharding or jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    shapes = jax.eval_shape(trainer.init, jax.random.PRNGKey(0), _pool_shape(cfg, trainer.env), trainer.hparams_for(cfg))
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), shapes)


def _pool_shape(cfg: Config, env):
    """The shapes and dtypes of the run's demo pool (``load_pool``), without simulating it."""
    from envs import oracle

    if cfg.demos.pool_path:
        return demo_pool.load(cfg.demos.pool_path, env)
    demonstrator = demo_pool.demonstrator(env, *oracle.human_like(env, cfg.demos.noise, cfg.demos.speed))
    return jax.eval_shape(demonstrator, jax.random.split(jax.random.PRNGKey(0), cfg.demos.pool_size))


def say(message: str) -> None:
    """A line for the person at the terminal (stderr, beside the progress bar)."""
    print(message, file=sys.stderr, flush=True)


def _postfix(m: dict[str, Any], success: float) -> dict[str, str]:
    fix = {"success": f"{success:.2f}", "critic": f"{float(m['critic_loss']):.3g}"}
    if "stage" in m:  # curriculum methods
        fix["stage"] = f"{int(m['stage'])}/{int(m['base_length'])}"
        fix["cands"] = str(int(m["candidates"]))
        fix["queries"] = str(int(m["n_queried"]))
    return fix


RESUMABLE_CHANGES = ("run.total_env_steps", "run.out_dir", "run.name")  # where the run lives, how long it goes


def has_checkpoint(out_dir: pathlib.Path) -> bool:
    return (out_dir / "checkpoints").is_dir() and any((out_dir / "checkpoints").glob("*"))


def _check_resumable(cfg: Config, out_dir: pathlib.Path, resume: bool, declared=()) -> None:
    """``declared``: keys the resume command sets itself; one the saved config lacks (added to the
    schema since the run began) is taken as the value the run used, so its record stays true."""
    has_ckpt = has_checkpoint(out_dir)
    if has_ckpt and not resume:
        raise ResumeError(
            f"{out_dir} already holds a run with checkpoints; continue it with `python train.py --resume {out_dir}`, "
            f"or start a new one elsewhere (run.name=... or run.out_dir=...)"
        )
    if resume:
        if not has_ckpt:
            raise ResumeError(f"no checkpoint in {out_dir / 'checkpoints'} to resume from")
        saved = read_yaml(out_dir / "config.yaml")  # as written: a key added since shows as absent
        now = config_to_dict(cfg)
        for name in declared:  # fills only a key the saved config lacks
            section, key = name.split(".", 1)
            saved.setdefault(section, {}).setdefault(key, now[section][key])
        diff = config_changes(saved, now, methods.config_keys(cfg), exempt=RESUMABLE_CHANGES)
        if diff:
            newer = [d.split(":")[0] for d in diff if "(absent)" in d]
            hint = (f"; {', '.join(newer)} came to clfd-jax after this run began: name the value it ran with on "
                    f"the resume command line (`python train.py --resume {out_dir} {newer[0]}=...`)") if newer else ""
            raise ResumeError(
                f"refusing to resume {out_dir}: the config differs from the one it was trained with "
                f"({'; '.join(diff)}); only {', '.join(RESUMABLE_CHANGES)} may change on resume{hint}"
            )


def config_changes(saved: dict, now: dict, reads: frozenset[str] | None = None, exempt=()) -> list[str]:
    """``section.key: saved -> now`` for each key of ``now`` whose value changed, but those in
    ``exempt``; a key ``saved`` lacks (added to the schema since) counts only if the method reads
    it (``reads``, ``methods.config_keys``; None: it counts)."""
    missing = object()
    changes = []
    for section, body in now.items():
        for key, value in body.items():
            name = f"{section}.{key}"
            old = saved.get(section, {}).get(key, missing)
            if name in exempt or old == value or (old is missing and reads is not None and not methods.reads(reads, name)):
                continue
            changes.append(f"{name}: {'(absent)' if old is missing else repr(old)} -> {value!r}")
    return changes


def _truncate_lines(path: pathlib.Path, n: int) -> None:
    """Drops metric rows written after the checkpoint being resumed (they will be redone)."""
    if path.exists():
        lines = path.read_text().splitlines(keepends=True)[:n]
        path.write_text("".join(lines))


def run(cfg: Config, progress: bool = True, trainer: Trainer | None = None, resume: bool = False,
        teacher=None, stop_after_budget: bool = False, declared=()) -> dict[str, Any]:
    """Trains one run to ``run.total_env_steps``; writes config, metrics, checkpoints and the
    summary; returns the summary. ``resume`` continues from the run folder's newest complete
    checkpoint (bitwise the same metrics as an uninterrupted run). Pass the ``trainer`` of an
    earlier run whose config differs only in ``run.*`` (e.g. another seed) to reuse its
    compiled functions. ``curriculum.demonstrator=human``: queries are answered between
    iterations by ``teacher`` (default: the web interface, ``clfd_jax.human``), each answered
    query is checkpointed; ``stop_after_budget`` ends the run once the demo budget is used.
    ``declared``: the ``section.key`` names the resume command sets (``_check_resumable``)."""
    from tqdm import tqdm

    out_dir = pathlib.Path(cfg.run.out_dir) / run_name(cfg)
    _check_resumable(cfg, out_dir, resume, declared)
    out_dir.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out_dir / "config.yaml")
    trainer = Trainer(cfg) if trainer is None else trainer.for_config(cfg)
    if not trainer.iteration._cache_size():  # a trainer reused from an earlier run has compiled already
        say(compile_cache.compiling_note(f"{cfg.env.task} / {cfg.method.name}: the demo pool, the training "
                                         "iteration and the evaluation"))
    if trainer.learner.offline_updates and not resume:
        rows = trainer.learner.offline_batch_size or cfg.learner.batch_size
        say(f"offline phase: {trainer.learner.offline_updates:,} updates of {rows} rows on the demos before the first "
            "roll-out (learner.offline_updates, offline_batch_size; no env step counts)")
    # A resumed run's state comes from its checkpoint: only its shapes are needed to restore it.
    state = state_template(trainer, cfg) if resume else initial_state(trainer, cfg)
    ckpts = RunCheckpoints(out_dir)
    next_eval, evals, wall0 = 0, [], 0.0
    if resume:
        restored = ckpts.latest(state)  # the newest that restores (a damaged one is moved aside)
        if restored is None:
            raise ResumeError(f"no complete checkpoint in {out_dir / 'checkpoints'} (the run was stopped during its "
                              f"first save); start it anew in an empty folder")
        state, meta = restored
        next_eval, evals, wall0 = meta["next_eval"], meta["evals"], meta["wall_s"]
        _truncate_lines(out_dir / "metrics.jsonl", meta["metric_rows"])
    human = None
    if answered_on_host(trainer.method):  # a person answers the queries (clfd_jax/human/live.py)
        from clfd_jax.human.live import LiveQueries

        human = LiveQueries(cfg, trainer, out_dir, teacher, stop_after_budget)
        human.resume(state)
    log = MetricsLog(out_dir)
    total, every, ckpt_every = cfg.run.total_env_steps, cfg.run.eval_every, cfg.run.checkpoint_every
    # The bar counts the real env steps: the iteration that crosses the budget runs whole, so a run
    # ends a little past ``total``, and the bar's total grows to what it ran.
    bar = tqdm(total=max(total, int(state.env_steps)), initial=int(state.env_steps), unit="step", disable=not progress,
               dynamic_ncols=True)
    t0 = time.perf_counter() - wall0
    next_ckpt = (int(state.env_steps) // ckpt_every + 1) * ckpt_every
    fix: dict[str, str] = {}  # the bar's postfix

    def evaluate():
        nonlocal state
        state, m = trainer.evaluate(state)
        row = {"env_steps": state.env_steps, **m, "wall_s": time.perf_counter() - t0}
        evals.append(log.write("eval", row))

    def checkpoint(final: bool = False):
        meta = {"next_eval": next_eval, "evals": evals, "wall_s": time.perf_counter() - t0, "metric_rows": log.rows}
        ckpts.save(int(state.env_steps), state, meta, replace=final)  # the final one holds the final evaluation

    try:
        while int(state.env_steps) < total:
            if int(state.env_steps) >= next_eval:
                evaluate()
                next_eval = (int(state.env_steps) // every + 1) * every
            before = int(state.env_steps)
            new_state, m = trainer.iteration(state, trainer.hp)
            m = jax.device_get(m)
            if diverged(m["first_nonfinite_update"]):
                checkpoint()  # the state before the diverging iteration: it can be replayed (on another machine)
                log.write("train", m)  # its means over the updates before the NaN (a resume drops this row)
                raise TrainingDiverged(
                    f"The {cfg.method.name} run's losses became NaN/inf between env steps {before} and "
                    f"{int(m['env_steps'])}, first at update {int(m['first_nonfinite_update'])} of the iteration's "
                    f"{int(m['updates'])} "
                    f"({divergence_source(state, new_state)}); {trainer.learner.divergence_advice}, then rerun "
                    f"(metrics so far: {out_dir / 'metrics.jsonl'}; the state before the diverging iteration is "
                    f"the checkpoint of step {before}: `python train.py --resume {out_dir}` repeats that iteration)"
                )
            asked = 0
            if human is not None:  # a Ctrl-C while the person demonstrates redoes this iteration
                new_state, m, asked = human.answer(new_state, m)
            state = new_state
            log.write("train", m)
            bar.total = max(bar.total, int(m["env_steps"]))
            bar.update(int(m["env_steps"]) - bar.n)
            fix = _postfix(m, evals[-1]["success_rate"] if evals else math.nan)
            bar.set_postfix(fix, refresh=False)
            # (a person's demos are never redone; at the end of the budget the final checkpoint follows)
            if (next_ckpt <= int(state.env_steps) < total) or asked:
                checkpoint()
                next_ckpt = (int(state.env_steps) // ckpt_every + 1) * ckpt_every
            if human is not None and human.stop:
                break
        if not evals or evals[-1]["env_steps"] != int(state.env_steps):  # (a resumed finished run has it)
            evaluate()
        bar.set_postfix({**fix, "success": f"{evals[-1]['success_rate']:.2f}"})  # the final evaluation's
        next_eval = (int(state.env_steps) // every + 1) * every  # a resume that goes on does not redo it
        checkpoint(final=True)
    except KeyboardInterrupt:
        checkpoint()  # ``state`` is always the last complete iteration's
        say(f"interrupted at env step {int(state.env_steps)}, saved there; continue with "
            f"`python train.py --resume {out_dir}`")
        raise
    finally:
        bar.close()
        log.close()
        ckpts.close()
        if human is not None:
            human.close()
    steps, success = [e["env_steps"] for e in evals], [e["success_rate"] for e in evals]
    converged = stats.convergence_step(steps, success)
    ran = int(state.env_steps)
    if ran > total:
        say(f"ran {ran} env steps for run.total_env_steps={total}: the iteration that crosses the budget runs whole")
    from clfd_jax.analysis import plots

    plots.run_curve(steps, success, out_dir / "learning_curve.png", f"{cfg.env.task} / {cfg.method.name}, seed {cfg.run.seed}",
                    converged, total)
    summary = {
        "run": run_name(cfg), "task": cfg.env.task, "method": cfg.method.name, "seed": cfg.run.seed,
        "env_steps": ran, "budget_env_steps": total, "final_success": success[-1], "best_success": max(success),
        "convergence_step": converged,
        **({"convergence_note": stats.convergence_note(steps, success)} if converged is None else {}),
        "wall_s": round(time.perf_counter() - t0, 1),
        "out_dir": str(out_dir), "learning_curve": str(out_dir / "learning_curve.png"),
        **trainer.method.artifacts(state, out_dir),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
