"""A trained policy from a run folder: load it, evaluate it, watch its episodes.

    import clfd_jax
    policy = clfd_jax.load_policy("runs/reach_v0_clfd_s0")  # the newest checkpoint's policy
    action = policy(obs)                                    # deterministic; jax.jit(policy) works
    result = policy.evaluate()                              # the evaluation protocol's starts
    result = policy.evaluate([[0.15, 0.05, 0.02]])          # or any starts (env.reset_to vectors)

    python train.py eval runs/reach_v0_clfd_s0                            # success on the protocol's starts
    python train.py eval runs/reach_v0_clfd_s0 --start=0.15,0.1,0.02 --view runs/view/policy.html
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from clfd_jax.config import Config, ConfigError, load_config
from clfd_jax.running.checkpoint import ResumeError, RunCheckpoints
from clfd_jax.running.cli import HelpFormatter


class NoRun(ResumeError):
    """A folder that holds no run (no config.yaml, or no checkpoint)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Policy:
    """A run's trained policy. Calling it maps observations ``[..., obs_size]`` to actions
    ``[..., 3]`` in [-1, 1] (deterministic unless ``deterministic=False`` with a ``key``); it is a
    pure function of its arguments, so it can be jitted and vmapped."""

    run_dir: pathlib.Path
    config: Config
    env_steps: int  # of the checkpoint it was restored from
    state: Any  # the checkpoint's complete TrainState
    trainer: Any  # the run's Trainer (its env, learner and jitted evaluation)

    @property
    def env(self):
        return self.trainer.env

    @property
    def params(self):
        """The learner's state (networks) the policy acts with."""
        return self.state.learner

    def __call__(self, obs, key: jax.Array | None = None, deterministic: bool = True) -> jax.Array:
        key = jax.random.PRNGKey(0) if key is None else key
        return self.trainer.learner.act(self.state.learner, jnp.asarray(obs, jnp.float32), key, deterministic)

    def rollout_policy(self, deterministic: bool = True):
        """This policy as an ``envs.rollout.Policy`` (for ``envs.view.write_rollout`` and
        ``envs.rollout.run_episode``); its carry is unused (pass ``jnp.zeros(())``)."""
        def policy(carry, env_state, key):
            return self(env_state.obs, key, deterministic), carry

        return policy

    def evaluate(self, starts=None, seed: int = 0) -> dict[str, Any]:
        """Deterministic episodes from ``starts`` [N, start_size] (default: the evaluation
        protocol's ``run.eval_episodes`` starts on the start line, as the run evaluated itself):
        the success rate and each episode's start, success and length."""
        protocol = starts is None
        starts = (self.trainer.eval_starts() if protocol
                  else jnp.asarray(starts, jnp.float32).reshape(-1, self.env.start_size))
        if protocol:  # the run's own evaluation (its compiled program, from the compile cache when it ran here)
            key = jax.random.fold_in(self.state.key, 0x5EED)
        else:
            key = jax.random.PRNGKey(seed)
        traj = _rollouts(self.trainer)(self.state.learner, starts, key)
        success, length = np.asarray(traj.success, bool), np.asarray(traj.length, int)
        return {
            "run": str(self.run_dir), "env_steps": self.env_steps, "starts": "protocol" if protocol else "given",
            "success_rate": float(success.mean()),
            "episodes": [{"start": [round(float(v), 4) for v in s], "success": bool(ok), "length": int(n)}
                         for s, ok, n in zip(np.asarray(starts), success, length)],
        }


def _rollouts(trainer):
    """``trainer.steps.rollouts`` jitted for deterministic episodes (one compile per trainer and shape)."""
    if not hasattr(trainer, "_policy_rollouts"):
        trainer._policy_rollouts = jax.jit(
            lambda learner, starts, key: trainer.steps.rollouts(learner, starts, key, True))
    return trainer._policy_rollouts


def load_policy(run_dir: str | pathlib.Path) -> Policy:
    """The policy of the newest checkpoint in ``run_dir`` (a ``train.py`` run folder) that restores
    (``RunCheckpoints.latest``), into a state template built from the run's config with
    ``jax.eval_shape``: nothing is simulated or compiled to load it."""
    from clfd_jax.core.trainer import Trainer
    from clfd_jax.running import runner

    run_dir = pathlib.Path(run_dir)
    check_run_dir(run_dir)
    cfg = load_config(run_dir / "config.yaml", [f"run.out_dir={run_dir.parent}", f"run.name={run_dir.name}"])
    trainer = Trainer(cfg)
    template = runner.state_template(trainer, cfg)
    ckpts = RunCheckpoints(run_dir)
    try:
        restored = ckpts.latest(template)
        step = ckpts.manager.latest_step()
    finally:
        ckpts.close()
    if restored is None:
        raise NoRun(f"{run_dir} has no complete checkpoint yet")
    state, _ = restored
    return Policy(run_dir=run_dir, config=cfg, env_steps=int(step), state=state, trainer=trainer)


def check_run_dir(run_dir: pathlib.Path) -> None:
    """``NoRun`` with what is there instead, unless ``run_dir`` holds a run with checkpoints."""
    if not run_dir.is_dir():
        parent = run_dir.parent if run_dir.parent.is_dir() else None
        runs = sorted(p.name for p in parent.iterdir()
                      if (p / "config.yaml").is_file() or (p / "sweep.yaml").is_file()) if parent else []
        there = f"; runs in {parent}: {', '.join(runs)}" if runs else ""
        raise NoRun(f"no run folder {run_dir}{there}")
    if not (run_dir / "config.yaml").is_file():
        what = "a sweep folder (its points run as one program; each point is a train.py run of its config)" \
            if (run_dir / "sweep.yaml").is_file() else "no run (no config.yaml)"
        raise NoRun(f"{run_dir} holds {what}")
    if not (run_dir / "checkpoints").is_dir() or not any((run_dir / "checkpoints").iterdir()):
        raise NoRun(f"{run_dir} has no checkpoint yet")


def _parse_start(text: str, size: int) -> list[float]:
    try:
        start = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--start must be {size} comma-separated numbers, got {text!r}") from None
    if len(start) != size:
        raise ValueError(f"--start needs {size} numbers for this task, got {len(start)}")
    return start


def _view_paths(out: pathlib.Path, n: int) -> list[pathlib.Path]:
    return [out] if n == 1 else [out.with_name(f"{out.stem}_{i}{out.suffix}") for i in range(n)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python train.py eval", formatter_class=HelpFormatter,
                                description="\n\n".join(__doc__.split("\n\n")[:3]))
    p.add_argument("run_dir", help="a train.py run folder, e.g. runs/reach_v0_clfd_s0")
    p.add_argument("--start", action="append", default=[], metavar="X,Y,Z[,...]",
                   help="a start vector (Reach: ee xyz; Push: cube xyz, ee xyz), repeatable; write --start=-0.1,... "
                        "for a leading minus (default: the evaluation protocol's starts)")
    p.add_argument("--view", metavar="OUT", default=None,
                   help="write the episodes of the --start's (default: the start line's centre) to OUT as "
                        "envs.view does (.html, .gif or .mp4; several starts: OUT_<i>)")
    p.add_argument("--seed", type=int, default=0, help="key of the --start episodes (the env's reset noise)")
    args = p.parse_args(argv)
    from clfd_jax.running import compile_cache
    from envs import view

    compile_cache.enable()
    try:
        policy = load_policy(args.run_dir)
        starts = [_parse_start(s, policy.env.start_size) for s in args.start] or None
    except (ResumeError, ConfigError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    fmt = view.infer_format(args.view) if args.view else None
    if fmt not in (None, "html"):
        try:
            view.check_video(fmt)  # before the (slow) roll-outs
        except view.RenderUnavailable as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
    print(compile_cache.compiling_note(f"the episodes of {policy.run_dir}"), file=sys.stderr, flush=True)
    result = policy.evaluate(starts, seed=args.seed)
    if args.view:
        shown = starts or [np.asarray(policy.env.start_line(0.0)).tolist()]
        key = jax.random.PRNGKey(args.seed)
        result["views"] = []
        for start, out in zip(shown, _view_paths(pathlib.Path(args.view), len(shown))):
            episode = view.write_rollout(policy.env, policy.rollout_policy(), jnp.zeros(()),
                                         np.asarray(start, np.float32),
                                         key, out, fmt)
            result["views"].append({"path": str(out), "success": episode["success"], "length": episode["length"]})
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
