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
from clfd_jax.config import Config, config_to_dict, read_yaml, run_name, save_config
from clfd_jax.core.trainer import Trainer
from clfd_jax.methods.base import answered_on_host
from clfd_jax.methods.steps import TrainState
from clfd_jax.running import compile_cache
from clfd_jax.running.checkpoint import ResumeError, RunCheckpoints
from clfd_jax.running.metrics_log import MetricsLog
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
            where = (f"the first written {first} rows into this iteration"
                     if first < int(after.env_steps - before.env_steps) else "written before this iteration")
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
    shapes = jax.eval_shape(trainer.init, jax.random.PRNGKey(0), _pool_shape(cfg, trainer.env),
                            trainer.hparams_for(cfg))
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


RESUMABLE_CHANGES = ("run.total_env_steps", "run.out_dir", "run.name")  # where the run lives, how long it goes


def has_checkpoint(out_dir: pathlib.Path) -> bool:
    return (out_dir / "checkpoints").is_dir() and any((out_dir / "checkpoints").glob("*"))


def check_resumable(cfg: Config, out_dir: pathlib.Path, resume: bool, declared=()) -> None:
    """Raises ``ResumeError`` unless ``out_dir`` may take this run: a fresh folder, or (``resume``) a
    checkpointed one whose saved config differs only in ``RESUMABLE_CHANGES``. ``declared``: keys
    the resume command sets itself; one the saved config lacks (added to the schema since the run
    began) is taken as the value the run used, so its record stays true."""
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
            if name in exempt or old == value or (old is missing and reads is not None
                                                  and not methods.reads(reads, name)):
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
    ``declared``: the ``section.key`` names the resume command sets (``check_resumable``)."""
    out_dir = pathlib.Path(cfg.run.out_dir) / run_name(cfg)
    check_resumable(cfg, out_dir, resume, declared)
    out_dir.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out_dir / "config.yaml")
    trainer = Trainer(cfg) if trainer is None else trainer.for_config(cfg)
    _announce(trainer, cfg, resume)
    loop = HostLoop(trainer, out_dir, resume, progress, teacher, stop_after_budget)
    try:
        loop.train()
    except KeyboardInterrupt:
        loop.checkpoint()  # ``state`` is always the last complete iteration's
        say(f"interrupted at env step {int(loop.state.env_steps)}, saved there; continue with "
            f"`python train.py --resume {out_dir}`")
        raise
    finally:
        loop.close()
    return write_summary(trainer, loop.state, loop.evals, out_dir, loop.wall_s())


def _announce(trainer: Trainer, cfg: Config, resume: bool) -> None:
    """What the run does before its first iteration that takes a while: the compile, the offline phase."""
    if not trainer.iteration._cache_size():  # a trainer reused from an earlier run has compiled already
        say(compile_cache.compiling_note(f"{cfg.env.task} / {cfg.method.name}: the demo pool, the training "
                                         "iteration and the evaluation"))
    if trainer.learner.offline_updates and not resume:
        rows = trainer.learner.offline_batch_size or cfg.learner.batch_size
        say(f"offline phase: {trainer.learner.offline_updates:,} updates of {rows} rows on the demos before the first "
            "roll-out (learner.offline_updates, offline_batch_size; no env step counts)")


class HostLoop:
    """One run's loop on the host: the state of its last complete iteration, when to evaluate
    and checkpoint (the bookkeeping a checkpoint holds, so a resume goes on identically), the
    metrics log, the progress bar and, for ``demonstrator=human``, the person answering the
    queries (``teacher``, ``stop_after_budget``: ``run``'s)."""

    def __init__(self, trainer: Trainer, out_dir: pathlib.Path, resume: bool, progress: bool, teacher=None,
                 stop_after_budget: bool = False):
        from tqdm import tqdm

        cfg = trainer.cfg
        self.trainer, self.out_dir, self.human = trainer, out_dir, None
        self.ckpts = RunCheckpoints(out_dir)
        self.state, meta = self._restore() if resume else (initial_state(trainer, cfg), None)
        meta = meta or {"next_eval": 0, "evals": [], "wall_s": 0.0}
        self.next_eval, self.evals = meta["next_eval"], meta["evals"]
        if answered_on_host(trainer.method):  # a person answers the queries (clfd_jax/human/live.py)
            from clfd_jax.human.live import LiveQueries

            self.human = LiveQueries(cfg, trainer, out_dir, teacher, stop_after_budget)
            self.human.resume(self.state)
        self.log = MetricsLog(out_dir)
        steps, self.total = int(self.state.env_steps), cfg.run.total_env_steps
        self.eval_every, self.ckpt_every = cfg.run.eval_every, cfg.run.checkpoint_every
        # The bar counts the real env steps: the iteration that crosses the budget runs whole, so a run
        # ends a little past ``total``, and the bar's total grows to what it ran.
        self.bar = tqdm(total=max(self.total, steps), initial=steps, unit="step", disable=not progress,
                        dynamic_ncols=True)
        self.t0 = time.perf_counter() - meta["wall_s"]
        self.next_ckpt = (steps // self.ckpt_every + 1) * self.ckpt_every
        self.fix: dict[str, str] = {}  # the bar's postfix

    def _restore(self):
        """A resumed run's state and bookkeeping, from its newest checkpoint that restores (a damaged
        one is moved aside) into ``state_template``'s shapes; the metric rows written after it go."""
        restored = self.ckpts.latest(state_template(self.trainer, self.trainer.cfg))
        if restored is None:
            raise ResumeError(f"no complete checkpoint in {self.out_dir / 'checkpoints'} (the run was stopped during "
                              f"its first save); start it anew in an empty folder")
        _truncate_lines(self.out_dir / "metrics.jsonl", restored[1]["metric_rows"])
        return restored

    def wall_s(self) -> float:
        return time.perf_counter() - self.t0

    def steps(self) -> int:
        return int(self.state.env_steps)

    def train(self) -> None:
        """Iterations to the budget (or the person's last demo), evaluating on schedule, then the
        final evaluation and checkpoint."""
        while self.steps() < self.total:
            if self.steps() >= self.next_eval:
                self.evaluate()
                self.next_eval = (self.steps() // self.eval_every + 1) * self.eval_every
            asked = self.iterate()
            # (a person's demos are never redone; at the end of the budget the final checkpoint follows)
            if (self.next_ckpt <= self.steps() < self.total) or asked:
                self.checkpoint()
                self.next_ckpt = (self.steps() // self.ckpt_every + 1) * self.ckpt_every
            if self.human is not None and self.human.stop:
                break
        if not self.evals or self.evals[-1]["env_steps"] != self.steps():  # (a resumed finished run has it)
            self.evaluate()
        self.bar.set_postfix({**self.fix, "success": f"{self.evals[-1]['success_rate']:.2f}"})  # the final evaluation's
        # a resume that goes on does not redo it
        self.next_eval = (self.steps() // self.eval_every + 1) * self.eval_every
        self.checkpoint(final=True)

    def iterate(self) -> int:
        """One iteration, its row and the bar; returns how many queries a person answered after it
        (a Ctrl-C while the person demonstrates redoes the iteration)."""
        trainer, before = self.trainer, self.steps()
        new_state, m = trainer.iteration(self.state, trainer.hp)
        m = jax.device_get(m)
        if diverged(m["first_nonfinite_update"]):
            self.checkpoint()  # the state before the diverging iteration: it can be replayed (on another machine)
            self.log.write("train", m)  # its means over the updates before the NaN (a resume drops this row)
            raise TrainingDiverged(
                f"The {trainer.cfg.method.name} run's losses became NaN/inf between env steps {before} and "
                f"{int(m['env_steps'])}, first at update {int(m['first_nonfinite_update'])} of the iteration's "
                f"{int(m['updates'])} ({divergence_source(self.state, new_state)}); "
                f"{trainer.learner.divergence_advice}, "
                f"then rerun (metrics so far: {self.out_dir / 'metrics.jsonl'}; the state before the diverging "
                f"iteration is the checkpoint of step {before}: `python train.py --resume {self.out_dir}` repeats that "
                f"iteration)"
            )
        asked = 0
        if self.human is not None:
            new_state, m, asked = self.human.answer(new_state, m)
        self.state = new_state
        self.log.write("train", m)
        self.bar.total = max(self.bar.total, int(m["env_steps"]))
        self.bar.update(int(m["env_steps"]) - self.bar.n)
        success = self.evals[-1]["success_rate"] if self.evals else math.nan
        critic = {"critic": f"{float(m['critic_loss']):.3g}"} if "critic_loss" in m else {}
        self.fix = {"success": f"{success:.2f}", **critic, **trainer.method.progress(m)}
        self.bar.set_postfix(self.fix, refresh=False)
        return asked

    def evaluate(self) -> None:
        self.state, m = self.trainer.evaluate(self.state)
        self.evals.append(self.log.write("eval", {"env_steps": self.state.env_steps, **m, "wall_s": self.wall_s()}))

    def checkpoint(self, final: bool = False) -> None:
        meta = {"next_eval": self.next_eval, "evals": self.evals, "wall_s": self.wall_s(), "metric_rows": self.log.rows}
        self.ckpts.save(self.steps(), self.state, meta, replace=final)  # the final one holds the final evaluation

    def close(self) -> None:
        self.bar.close()
        self.log.close()
        self.ckpts.close()
        if self.human is not None:
            self.human.close()


def write_summary(trainer: Trainer, state: TrainState, evals: list[dict], out_dir: pathlib.Path,
                  wall_s: float) -> dict[str, Any]:
    """A finished run's ``learning_curve.png`` and ``summary.json`` (with the method's artifacts)."""
    from clfd_jax.analysis import plots

    cfg = trainer.cfg
    steps, success = [e["env_steps"] for e in evals], [e["success_rate"] for e in evals]
    converged = stats.convergence_step(steps, success)
    ran, total = int(state.env_steps), cfg.run.total_env_steps
    if ran > total:
        say(f"ran {ran} env steps for run.total_env_steps={total}: the iteration that crosses the budget runs whole")
    plots.run_curve(steps, success, out_dir / "learning_curve.png",
                    f"{cfg.env.task} / {cfg.method.name}, seed {cfg.run.seed}",
                    converged, total)
    summary = {
        "run": run_name(cfg), "task": cfg.env.task, "method": cfg.method.name, "seed": cfg.run.seed,
        "env_steps": ran, "budget_env_steps": total, "final_success": success[-1], "best_success": max(success),
        "convergence_step": converged,
        **({"convergence_note": stats.convergence_note(steps, success)} if converged is None else {}),
        "wall_s": round(wall_s, 1),
        "out_dir": str(out_dir), "learning_curve": str(out_dir / "learning_curve.png"),
        **trainer.method.artifacts(state, out_dir),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
