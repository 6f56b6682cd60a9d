"""Methods end to end on tiny networks: Algorithm 1's iteration-level rules, env-step
accounting, no recompiles, and short ``train.py`` runs of every method. All on the point hand
(``conftest.POINT``: the Reach task's rules without MJX compiles); none of it is about physics."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import train
from clfd_jax.config import METHODS, load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from clfd_jax.methods import curriculum as C
from clfd_jax.running import metrics_log
from envs import demo_pool, oracle
from conftest import POINT, POINT_TASK


@pytest.fixture(scope="module")
def clfd(fns, tiny):
    cfg = load_config(None, [*paper_setting("reach_v0", "clfd"), *tiny("clfd", POINT)])
    trainer = Trainer(cfg)
    assert trainer.env.spec.name == POINT_TASK
    pool = demo_pool.build(trainer.env, jax.random.PRNGKey(0), size=4)
    return trainer, trainer.init(jax.random.PRNGKey(1), pool)


def _with(trainer, **method_hp):
    return trainer.hp.replace(method=trainer.hp.method.replace(**{k: jnp.asarray(v, getattr(trainer.hp.method, k).dtype)
                                                                  for k, v in method_hp.items()}))


def test_a_second_demo_pool_reuses_the_compiled_demonstrator(clfd):
    """A sweep builds one pool per seed: the oracle roll-out compiles once, not once per pool."""
    trainer, _ = clfd
    demonstrator = demo_pool.demonstrator(trainer.env, *oracle.human_like(trainer.env))
    assert demonstrator._cache_size() == 1  # the fixture's pool
    demo_pool.build(trainer.env, jax.random.PRNGKey(7), size=4)
    assert demonstrator._cache_size() == 1


def test_init_puts_the_base_demo_in_D_and_one_candidate(clfd):
    trainer, state = clfd
    s = state.strategy
    assert int(state.demo_buffer.size) == int(s.base_length) > 0
    assert np.asarray(s.candidates.active).tolist() == [True, False, False, False]
    np.testing.assert_allclose(s.candidates.centre[0], s.base_states[s.base_length - 1])
    assert int(s.stage) == 1 and int(s.query_stage) == 1 and int(state.env_steps) == 0


def test_iteration_counts_every_step_and_advances_the_base_stage(clfd):
    trainer, state = clfd
    hp = _with(trainer, query_every=1000)  # no query in this iteration
    new, m = trainer.iteration(state, hp)
    n_active_before = int(jnp.sum(state.strategy.candidates.active))
    assert int(m["eval_steps"]) > 0 and n_active_before == 1
    assert int(new.env_steps) == int(m["eval_steps"]) + int(m["train_steps"]) + int(m["post_steps"])
    assert (int(new.strategy.curriculum_eval_steps) == int(m["curriculum_eval_steps"])
            == int(m["eval_steps"]) + int(m["post_steps"]))
    assert int(m["updates"]) == int(m["train_steps"])  # utd 1: one update per training step
    # eval roll-outs of the active candidate and the training roll-outs entered R
    assert int(new.rollout_buffer.size) == int(m["eval_steps"]) + int(m["train_steps"])
    # c* came from the base demo: g advanced by delta_g (capped at T_b), a new base candidate
    T_b = int(state.strategy.base_length)
    assert int(new.strategy.stage) == min(1 + 10, T_b)
    removed = bool(m["removed"])
    assert int(jnp.sum(new.strategy.candidates.active)) == 1 + 1 - int(removed)


def test_max_stage_keeps_the_curriculum_at_its_easiest_stage(clfd):
    """``curriculum.max_stage=1`` (traced): g stays at 1 and no further base candidate is added;
    the candidate trace shows the one evaluated slot."""
    trainer, state = clfd
    new, m = trainer.iteration(state, _with(trainer, query_every=1000, max_stage=1))
    assert int(new.strategy.stage) == 1 and int(m["stage"]) == 1
    assert int(jnp.sum(new.strategy.candidates.active)) == 1 - int(bool(m["removed"]))
    assert np.asarray(m["candidate_origin"]).tolist() == [C.ORIGIN_BASE, -1, -1, -1]
    assert np.isfinite(np.asarray(m["candidate_success"])[0]) and np.isnan(np.asarray(m["candidate_success"])[1:]).all()
    assert trainer.iteration._cache_size() == 1


def test_a_speculative_iteration_simulates_and_updates_nothing(clfd):
    """A run that waits for the others in a vmapped segment (``live`` false) must not lengthen
    their loops: its roll-outs (candidate, training, post-update) hold no step, it runs no update."""
    trainer, state = clfd
    _, m = trainer.iteration(state.replace(live=jnp.zeros((), jnp.bool_)), _with(trainer, query_every=1000))
    assert [int(m[k]) for k in ("eval_steps", "train_steps", "post_steps", "updates")] == [0, 0, 0, 0]
    assert bool(m["curriculum_active"])  # the same state, live, evaluates its candidate (test above)


@pytest.mark.parametrize("w", [1.0, 0.5, 1e-6])
def test_removal_exactly_when_post_update_success_reaches_w(clfd, w):
    trainer, state = clfd
    new, m = trainer.iteration(state, _with(trainer, w=w, query_every=1000))
    removed = float(m["post_success"]) >= w
    assert bool(m["removed"]) == removed
    old = state.strategy.candidates.centre[int(m["selected"])]
    cands = new.strategy.candidates
    still_there = bool(jnp.any(cands.active & jnp.all(cands.centre == old, axis=1)))
    assert still_there == (not removed)  # (a freed slot may hold the next base candidate)


def test_empty_list_trains_from_rho0_without_queries(clfd):
    trainer, state = clfd
    s = state.strategy
    none_active = s.candidates.replace(active=jnp.zeros_like(s.candidates.active))
    empty = state.replace(strategy=s.replace(candidates=none_active))
    new, m = trainer.iteration(empty, _with(trainer, query_every=1))
    assert not bool(m["curriculum_active"])
    assert int(m["eval_steps"]) == 0 and int(m["post_steps"]) == 0
    assert int(new.strategy.n_queried) == 0 and int(new.strategy.stage) == 1
    assert int(new.env_steps) == int(m["train_steps"]) > 0


def test_queries_respect_the_budget_and_feed_D_and_C(clfd):
    trainer, state = clfd
    hp = _with(trainer, query_every=1, demo_budget=1, w=1.0)  # w = 1: candidates stay, queries can happen
    d_before = int(state.demo_buffer.size)
    queried = []
    for _ in range(3):
        state, m = trainer.iteration(state, hp)
        queried.append(bool(m["queried"]))
    s = state.strategy
    assert int(s.n_queried) == sum(queried) == 1 and queried[0]
    assert int(state.demo_buffer.size) > d_before
    assert int(jnp.sum(s.candidates.origin[s.candidates.active] == C.ORIGIN_QUERY)) == 1
    np.testing.assert_allclose(s.query_starts[0],
                               s.candidates.centre[jnp.argmax(s.candidates.origin == C.ORIGIN_QUERY)])
    assert int(s.query_stage) == min(1 + 10, int(s.base_length))
    assert bool(jnp.all(jnp.isnan(s.query_starts[1:])))


def test_evaluation_steps_can_be_left_out_of_the_budget_without_a_recompile(clfd):
    """curriculum.count_eval_steps=false: only training (and demo) steps advance env_steps; the
    same roll-outs happen, so the two settings differ only in the count."""
    trainer, state = clfd
    n = trainer.iteration._cache_size()
    new, m = trainer.iteration(state, _with(trainer, query_every=1000, count_eval_steps=False))
    assert int(m["eval_steps"]) > 0 and int(m["post_steps"]) > 0
    assert int(new.env_steps) == int(m["train_steps"])
    assert trainer.iteration._cache_size() == max(n, 1)


def test_no_recompile_across_iterations_and_hparams(clfd):
    trainer, state = clfd
    state, _ = trainer.iteration(state, trainer.hp)
    n = trainer.iteration._cache_size()
    for w in (0.5, 0.9):
        state, _ = trainer.iteration(state, _with(trainer, w=w, delta_g=5))
    state, _ = trainer.evaluate(state)
    assert trainer.iteration._cache_size() == n == 1


def test_a_method_runs_through_the_shared_steps_not_the_trainer(clfd, monkeypatch):
    """The Trainer hands its ``methods.Steps`` to the method's iteration: the roll-outs and updates
    every method shares live below the methods, and no method gets the Trainer to call back."""
    from clfd_jax.methods import Steps

    trainer, state = clfd
    seen = []

    def spy(steps, st, hp):
        seen.append(steps)
        return type(trainer.method).iteration(trainer.method, steps, st, hp)
    monkeypatch.setattr(trainer.method, "iteration", spy)
    jax.eval_shape(lambda st, hp: trainer.iteration_fn(st, hp), state, trainer.hp)  # traced anew, not cached
    assert seen == [trainer.steps] and type(seen[0]) is Steps


def test_the_progress_bar_shows_what_the_method_names():
    """The runner shows a method's own fields (``Method.progress``); a method that names none adds none."""
    from clfd_jax import methods

    cfg = load_config(None, [*paper_setting("reach_v0", "awac"), POINT])
    assert methods.make(cfg, None).progress({"critic_loss": 1.0}) == {}
    clfd = methods.REGISTRY["clfd"].progress(None, {"stage": 2, "base_length": 9, "candidates": 3, "n_queried": 1})
    assert clfd == {"stage": "2/9", "cands": "3", "queries": "1"}


def test_same_seed_same_result(clfd):
    trainer, state = clfd
    a, ma = trainer.iteration(state, trainer.hp)
    b, mb = trainer.iteration(state, trainer.hp)
    assert float(ma["critic_loss"]) == float(mb["critic_loss"])
    np.testing.assert_array_equal(a.learner.policy_params["params"]["log_std"],
                                  b.learner.policy_params["params"]["log_std"])


# Only clfd in the default suite (suite time on 2 cores: 26-52 s per method with a cold cache): the CLI path
# is the same for every method, AWAC also goes through it in test_kill_resume.py and test_compare.py, and
# each method's iteration has its own tests (test_early.py, test_ddpgfd_bc.py, test_awac.py).
@pytest.mark.parametrize("method", [m if m == "clfd" else pytest.param(m, marks=pytest.mark.slow) for m in METHODS])
def test_train_py_short_run(method, tmp_path, capsys, tiny):
    from clfd_jax.running import runner

    args = [*tiny(method, POINT), "run.total_env_steps=100", "run.eval_every=50", "run.eval_episodes=4",
            f"run.out_dir={tmp_path}"]
    rc = train.main(["--task", "reach_v0", "--method", method, *args])
    out, err = capsys.readouterr()
    assert rc == 0, err
    run_dir = tmp_path / runner.run_name(load_config(None, [*paper_setting("reach_v0", method), *args]))
    summary = json.loads((run_dir / "summary.json").read_text())
    assert out.startswith(f"{run_dir.name}: {method} on {POINT_TASK}") and "success: final" in out
    assert summary["env_steps"] >= 100 and summary["method"] == method
    evals = metrics_log.read(run_dir / "metrics.jsonl", "eval")
    trains = metrics_log.read(run_dir / "metrics.jsonl", "train")
    assert len(evals) >= 2 and trains and all(r["finite"] == 1.0 for r in trains)
    assert (run_dir / "config.yaml").is_file() and any((run_dir / "tb").iterdir())
    assert "step" in err and "success=" in err  # the progress bar
    if method == "clfd":
        assert (run_dir / "query_trace.png").stat().st_size > 0 and summary["base_length"] > 0


def test_a_run_reports_what_it_ran(clfd, tmp_path, capsys, tiny):
    """The bar and summary show the real env steps (the last iteration runs whole) and the final
    evaluation; a learning curve, a reason for a missing convergence step, clfd's query stage and
    demo length per query; strict JSON metrics; a final checkpoint that holds the final evaluation."""
    import orbax.checkpoint as ocp

    from clfd_jax.running import runner

    trainer, _ = clfd
    compiled_before = trainer.iteration._cache_size() > 0
    cfg = load_config(None, [
        *paper_setting("reach_v0", "clfd"), *tiny("clfd", POINT), "curriculum.query_every=1", "curriculum.w=1.0",
        "run.total_env_steps=150", "run.eval_every=50", "run.eval_episodes=4", "run.checkpoint_every=50",
        f"run.out_dir={tmp_path}"])
    summary = runner.run(cfg, progress=True, trainer=trainer)
    err = capsys.readouterr().err
    ran, run_dir = summary["env_steps"], tmp_path / runner.run_name(cfg)
    assert summary["budget_env_steps"] == 150 and ran >= 150
    assert (f"ran {ran} env steps for run.total_env_steps=150" in err) == (ran > 150)
    assert (f"compiling {POINT_TASK} / clfd" in err) != compiled_before
    last_bar = [line for line in err.replace("\r", "\n").splitlines() if "step/s" in line][-1]
    assert f"{ran}/{ran}" in last_bar and f"success={summary['final_success']:.2f}" in last_bar
    assert f"stage={summary['final_stage']}/{summary['base_length']}" in last_bar  # clfd's own fields (Method.progress)
    assert "warning" not in err.lower()
    assert (run_dir / "learning_curve.png").stat().st_size > 0
    assert summary["learning_curve"].endswith("learning_curve.png")
    assert summary["convergence_step"] is None and summary["convergence_note"]
    assert summary["queries"] and all(q["demo_length"] > 0 for q in summary["queries"])
    assert summary["queries"][0]["query_stage"] == 1
    for line in (run_dir / "metrics.jsonl").read_text().splitlines():
        json.loads(line, parse_constant=lambda token: pytest.fail(f"non-JSON token {token} in metrics.jsonl"))
    manager = ocp.CheckpointManager((run_dir / "checkpoints").absolute())
    meta = manager.restore(manager.latest_step(), args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta
    assert manager.latest_step() == ran and meta["evals"][-1]["env_steps"] == ran
    manager.close()
    assert (run_dir / "curriculum_trace.png").stat().st_size > 0
    import clfd_jax  # a clfd run's policy loads (its state's shapes traced without the base demo's retries)

    assert clfd_jax.load_policy(run_dir).env_steps == ran


def test_train_py_reports_bad_configs(capsys):
    assert train.main(["learner.batch_size=0"]) == 2
    assert "learner.batch_size must be > 0" in capsys.readouterr().err
    assert train.main(["method.name=dagger"]) == 2
    assert "awac" in capsys.readouterr().err
    assert train.main(["--task", "reach_v0", "--method", "clfd", "curriculum.n_train=3"]) == 2
    assert "multiple of train.episodes_per_iteration" in capsys.readouterr().err


def _curve(run_dir):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in metrics_log.read(run_dir / "metrics.jsonl")]


def test_a_diverging_run_stops_with_what_to_do(clfd, tmp_path, tiny):
    """Losses that become NaN/inf end the run with a message naming the knobs to change; the
    metrics written so far stay. (The learning rates are traced: no recompile.)"""
    from clfd_jax.running import runner

    trainer, _ = clfd
    cfg = load_config(None,
                      [*paper_setting("reach_v0", "clfd"), *tiny("clfd", POINT), "learner.critic_lr=1e30",
                       "learner.actor_lr=1e30", "run.total_env_steps=2000", f"run.out_dir={tmp_path}"])
    with pytest.raises(runner.TrainingDiverged,
                       match=r"became NaN/inf between env steps 0 and \d+, first at update \d+ of the iteration's \d+ "
                             r"\((the replay data is finite|non-finite transitions).*learner.critic_lr.*"
                             r"checkpoint of step 0: `python train.py --resume"):
        runner.run(cfg, progress=False, trainer=trainer)
    run_dir = tmp_path / runner.run_name(cfg)
    assert metrics_log.read(run_dir / "metrics.jsonl", "eval")  # the evaluation at step 0
    diverged, = metrics_log.read(run_dir / "metrics.jsonl", "train")  # the diverged iteration's row
    assert diverged["finite"] < 1.0 and 0 <= diverged["first_nonfinite_update"] < diverged["updates"]
    # The state before the diverging iteration is kept: a resume repeats exactly that iteration.
    with pytest.raises(runner.TrainingDiverged, match="between env steps 0 and"):
        runner.run(cfg, progress=False, trainer=trainer, resume=True)


def test_a_divergence_message_says_whether_the_replay_data_went_bad_first():
    """Non-finite roll-out rows written early in the diverged iteration point at the environment."""
    import types

    import jax.numpy as jnp

    from clfd_jax.agents import buffers
    from clfd_jax.running import runner

    def state(insert, env_steps, nan_row=None):
        buf = buffers.ReplayBuffer.create(32, 4)
        obs = buf.data.obs if nan_row is None else buf.data.obs.at[nan_row, 1].set(jnp.nan)
        buf = buf.replace(data=buf.data.replace(obs=obs), insert=jnp.int32(insert), size=jnp.int32(insert))
        return types.SimpleNamespace(demo_buffer=buffers.ReplayBuffer.create(8, 4), rollout_buffer=buf,
                                     env_steps=jnp.int32(env_steps))

    assert (runner.divergence_source(state(10, 100), state(20, 110))
            == "the replay data is finite: the learner itself diverged")
    message = runner.divergence_source(state(10, 100), state(20, 110, nan_row=15))
    assert "rollout_buffer: 1 of 20 rows, the first written 5 rows into this iteration" in message
    assert "written before this iteration" in runner.divergence_source(state(10, 100), state(20, 110, nan_row=3))


@pytest.mark.slow  # (~1.5 min) the default suite has tests/test_kill_resume.py and the sweep's resume
def test_resume_equals_an_uninterrupted_run(clfd, tmp_path, tiny):
    from clfd_jax.running import runner

    trainer, _ = clfd
    common = [*tiny("clfd", POINT), "run.eval_every=100", "run.eval_episodes=4", "run.checkpoint_every=100000",
              f"run.out_dir={tmp_path}"]
    whole = load_config(None, [*paper_setting("reach_v0", "clfd"), *common, "run.total_env_steps=600",
                               "run.name=whole"])
    runner.run(whole, progress=False, trainer=trainer)
    first = load_config(None, [*paper_setting("reach_v0", "clfd"),
                               *common, "run.total_env_steps=250", "run.name=split"])
    runner.run(first, progress=False, trainer=trainer)
    with pytest.raises(runner.ResumeError, match="--resume"):  # a fresh start must not clobber it
        runner.run(first, progress=False, trainer=trainer)
    mismatched = load_config(None,
                             [*paper_setting("reach_v0", "clfd"), *common, "run.total_env_steps=600", "run.name=split",
                              "curriculum.w=0.5"])
    with pytest.raises(runner.ResumeError, match="curriculum.w"):
        runner.run(mismatched, progress=False, trainer=trainer, resume=True)
    runner.run(dataclasses.replace(first,
                                   run=whole.run.__class__(**{**dataclasses.asdict(whole.run), "name": "split"})),
               progress=False, trainer=trainer, resume=True)
    assert _curve(tmp_path / "split") == _curve(tmp_path / "whole")


def test_a_demonstrator_answers_in_the_graph_or_leaves_the_query_to_the_host():
    """pool: the method's pool answer; oracle: the scripted expert at the run's human-like noise and
    speed; human: outside the graph (the iteration reports its queries), the pool before training."""
    import types

    from clfd_jax.methods import demonstrators

    cfg = load_config(None, paper_setting("reach_v0", "clfd"))
    env = types.SimpleNamespace(human_speed=0.12, human_noise_share=0.4)  # a kind's pace and noise

    def made(name):
        run = dataclasses.replace(cfg, curriculum=dataclasses.replace(cfg.curriculum, demonstrator=name))
        from_pool = demonstrators.make(run, env, lambda pool, start: ("from the pool", pool, start))
        return from_pool, demonstrators.config_keys(run)

    (pool, pool_keys), (expert, _), (person, person_keys) = made("pool"), made("oracle"), made("human")
    assert pool.in_graph and pool("P", "s", "k") == ("from the pool", "P", "s")
    assert expert.in_graph and (expert.noise, expert.speed) == oracle.human_like(env)
    assert not person.in_graph and person("P", "s", "k") == ("from the pool", "P", "s")
    assert pool_keys == ("curriculum.demonstrator",) and person_keys == ("curriculum.demonstrator", "human")


def test_awac_s_offline_phase_trains_on_the_demos_before_any_roll_out(tiny):
    """Under the paper's protocol AWAC first updates on D alone (``learner.offline_updates``):
    the learner has done exactly those updates, nothing was simulated or stored in R."""
    cfg = load_config(None, [*paper_setting("reach_v0", "awac"), *tiny("awac", POINT)])
    assert load_config(None, paper_setting("reach_v0", "awac")).learner.offline_updates == 25_000
    trainer = Trainer(cfg)
    pool = demo_pool.build(trainer.env, jax.random.PRNGKey(0), size=4)
    state = trainer.init(jax.random.PRNGKey(1), pool)
    assert int(state.learner.step) == cfg.learner.offline_updates == 20
    assert int(state.env_steps) == 0 and int(state.rollout_buffer.size) == 0 and int(state.demo_buffer.size) > 0
    online = Trainer(load_config(None, [*paper_setting("reach_v0", "awac"),
                                        *tiny("awac", POINT), "learner.offline_updates=0"]))
    assert int(online.init(jax.random.PRNGKey(1), pool).learner.step) == 0


def test_awac_s_offline_phase_draws_its_own_batch_size(tiny):
    """The offline phase's batches are ``learner.offline_batch_size`` rows (the AWAC code's 128
    under the paper's protocol); null is the online batch size."""
    assert load_config(None, paper_setting("reach_v0", "awac")).learner.offline_batch_size == 128
    pool = None

    def params(size):
        cfg = load_config(None, [*paper_setting("reach_v0", "awac"),
                                 *tiny("awac", POINT), f"learner.offline_batch_size={size}"])
        trainer = Trainer(cfg)
        nonlocal pool
        pool = demo_pool.build(trainer.env, jax.random.PRNGKey(0), size=4) if pool is None else pool
        return jax.tree.leaves(trainer.init(jax.random.PRNGKey(1), pool).learner.policy_params)

    online, same, other = params("null"), params(16), params(8)  # tiny: learner.batch_size=16
    assert all(bool((a == b).all()) for a, b in zip(online, same))
    assert not all(bool((a == b).all()) for a, b in zip(online, other))
