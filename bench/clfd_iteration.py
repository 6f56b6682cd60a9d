"""Where one clfd iteration's time goes: candidate evaluation, training roll-outs, updates.

    python -m bench clfd_iteration [--task reach_v0] [--updates 500] [section.key=value ...]

Builds the clfd ``Trainer`` of ``--task`` (the paper's setting) and times, each jitted alone on the same state
(``bench.common.timed``: best of ``--repeats`` after a first call; compile time = first call
minus best):
  * ``candidate_eval``: the roll-out of all K x N_eval candidate-evaluation episodes;
  * ``train_rollouts``: the N_train training episodes in one vmapped roll-out;
  * ``updates``: ``--updates`` AWAC updates on balanced batches (the count a typical
    iteration does), and per-update time;
  * ``iteration``: one whole ``Trainer.iteration`` (incl. post-update evaluation and query), with
    what it did (env steps, training / candidate-evaluation / post-update steps, updates).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from bench import common
from clfd_jax.config import load_config
from clfd_jax.core.trainer import Trainer
from clfd_jax.methods import curriculum as C
from clfd_jax.running.runner import load_pool

ITERATION_METRICS = ("env_steps", "train_steps", "eval_steps", "post_steps", "updates", "candidates")
QUICK = (*common.TINY_LEARNER, "curriculum.max_candidates=2", "curriculum.n_eval=2", "curriculum.n_train=2",
         "train.episodes_per_iteration=2")


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    common.add_setting(p, "clfd")
    p.add_argument("--updates", type=int, default=500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    if a.quick:
        a.updates, a.repeats, a.overrides = 4, 1, [*QUICK, *a.overrides]
    a.overrides = common.setting(a)
    cfg = load_config(a.config, a.overrides)
    tr = Trainer(cfg)
    key = jax.random.PRNGKey(0)
    state = tr.init(key, load_pool(cfg, tr.env, key))
    cur, env = cfg.curriculum, tr.env
    K = cur.max_candidates
    rec = common.Record(__name__, argv, {"config": a.config, "overrides": a.overrides, "K": K, "n_eval": cur.n_eval,
                                         "n_train": cur.n_train, "batch_size": cfg.learner.batch_size,
                                         "policy_hidden": list(cfg.learner.policy_hidden), "updates": a.updates}, a.out)
    centres = jnp.broadcast_to(state.strategy.candidates.centre[0], (K, env.start_size))
    eval_starts = jax.vmap(lambda c, k: C.sample_disk(env, k, c, 0.1, cur.n_eval))(centres, jax.random.split(key, K))
    train_starts = eval_starts.reshape(-1, env.start_size)[: cur.n_train]

    candidate_eval = jax.jit(lambda lr, s, k: tr.steps.rollouts(lr, s.reshape(-1, env.start_size), k, False).length)
    rollouts_only = jax.jit(lambda lr, s, k: tr.steps.rollouts(lr, s, k, False).length)
    # D stands in for R too: at init R is empty, and sampling cost does not depend on content.
    updates = jax.jit(lambda st, k: tr.steps.update_loop(st.learner, st.demo_buffer, st.demo_buffer, a.updates, k,
                                                         tr.hp, tr.steps.new_tally())[1]["critic_loss"])
    iteration = jax.jit(lambda st: {k: tr.iteration(st, tr.hp)[1][k] for k in ITERATION_METRICS})
    pieces = {
        "candidate_eval": (candidate_eval, state.learner, eval_starts, key),
        "train_rollouts": (rollouts_only, state.learner, train_starts, key),
        "updates": (updates, state, key),
        "iteration": (iteration, state),
    }
    results = {}
    for name, (fn, *args) in pieces.items():
        results[name], out = common.timed(fn, *args, repeats=a.repeats)
        print(name, {k: round(v, 3) for k, v in results[name].items() if k != "calls_s"}, flush=True)
        rec.save(results)
    results["updates"]["per_update_ms"] = 1e3 * results["updates"]["best_s"] / a.updates
    results["iteration"]["metrics"] = {k: float(v) for k, v in out.items()}  # what the timed iteration did
    return rec.save(results)
