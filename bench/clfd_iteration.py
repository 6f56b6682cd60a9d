"""Where one clfd iteration's time goes: candidate evaluation, training roll-outs, updates.

    python bench/clfd_iteration.py --out bench/results/clfd_iteration_cpu.json [section.key=value ...]

Builds the clfd ``Trainer`` of ``--config`` (default configs/reach_v0/clfd.yaml) and times, each
jitted alone on the same state (best of ``--repeats`` after a warm-up call, compile time =
first call minus best):
  * ``candidate_eval``: the roll-out of all K x N_eval candidate-evaluation episodes;
  * ``train_rollouts``: the N_train training episodes in one vmapped roll-out;
  * ``updates``: ``--updates`` AWAC updates on balanced batches (the count a typical
    iteration does), and per-update time;
  * ``iteration``: one whole ``Trainer.iteration`` (incl. post-update evaluation and query).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from clfd_jax import curriculum as C  # noqa: E402
from clfd_jax.config import load_config  # noqa: E402
from clfd_jax.runner import load_pool  # noqa: E402
from clfd_jax.trainer import Trainer  # noqa: E402


def timed(fn, *args, repeats):
    t = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t)
    return {"best_s": best, "compile_s": max(first - best, 0.0)}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="configs/reach_v0/clfd.yaml")
    p.add_argument("--updates", type=int, default=500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", required=True)
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    cfg = load_config(a.config, a.overrides)
    tr = Trainer(cfg)
    key = jax.random.PRNGKey(0)
    state = tr.init(key, load_pool(cfg, tr.env, key))
    cur, env = cfg.curriculum, tr.env
    K = cur.max_candidates
    centres = jnp.broadcast_to(state.strategy.candidates.centre[0], (K, env.start_size))
    eval_starts = jax.vmap(lambda c, k: C.sample_disk(env, k, c, 0.1, cur.n_eval))(centres, jax.random.split(key, K))
    train_starts = eval_starts.reshape(-1, env.start_size)[: cur.n_train]

    candidate_eval = jax.jit(lambda l, s, k: tr.rollouts(l, s.reshape(-1, env.start_size), k, False).length)
    rollouts_only = jax.jit(lambda l, s, k: tr.rollouts(l, s, k, False).length)
    # D stands in for R too: at init R is empty, and sampling cost does not depend on content.
    updates = jax.jit(lambda st, k: tr._updates(st.learner, st.demo_buffer, st.demo_buffer, a.updates, k, tr.hp)[1]["critic_loss"])
    iteration = jax.jit(lambda st: tr.iteration(st, tr.hp)[1]["env_steps"])

    res = {
        "machine": {"host": platform.node(), "backend": jax.default_backend(), "device": jax.devices()[0].device_kind},
        "config": a.config, "overrides": a.overrides, "K": K, "n_eval": cur.n_eval, "n_train": cur.n_train,
        "batch_size": cfg.learner.batch_size, "policy_hidden": list(cfg.learner.policy_hidden),
        "candidate_eval": timed(candidate_eval, state.learner, eval_starts, key, repeats=a.repeats),
        "train_rollouts": timed(rollouts_only, state.learner, train_starts, key, repeats=a.repeats),
        "updates": timed(updates, state, key, repeats=a.repeats),
        "iteration": timed(iteration, state, repeats=a.repeats),
    }
    res["updates"]["per_update_ms"] = 1e3 * res["updates"]["best_s"] / a.updates
    res["updates"]["count"] = a.updates
    out = pathlib.Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
