"""The "How to add" recipes of docs/ARCHITECTURE.md, followed in this process: a new kind of task
(one class) and a toy task of it (its registry entry), a toy method (a class, its registry line),
then the comparison commands on them; a new demonstrator; a new learner. A recipe that needs a
step it does not name fails here."""

from __future__ import annotations

import dataclasses
import json
import types

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from flax import struct

import envs
from clfd_jax import agents, claims, compare, config_keys, methods, reproduce
from clfd_jax.agents import learner as learner_seam
from clfd_jax.agents import networks, optim
from clfd_jax.config import ConfigError, load_config, paper_setting
from clfd_jax.human import protocol
from clfd_jax.methods import curriculum, demonstrators
from clfd_jax.methods.clfd import CLfD
from clfd_jax.methods.early import Early
from clfd_jax.methods.offline import OfflineDemos
from envs import oracle, tasks
from envs.base import ObstacleEnv
from envs.point import PointHand
from envs.task_spec import TaskSpec
from tests.conftest import TINY, TINY_METHOD


class Straight(PointHand, ObstacleEnv):
    """A new kind of task, in one class: the hand flies straight to the goal and touches nothing.
    Observation (7): EE position, time feature 1 - t/T, goal. Start vector (3): EE position. On
    the point simulator (``PointHand``), so its programs compile in seconds; its pace fits
    30-step episodes."""

    start_size, time_index, _obs_size, ee_slice = 3, 3, 7, slice(0, 3)
    human_speed, human_noise_share, curriculum_radius = 0.5, 0.2, 0.04

    def qpos_from_start(self, start):
        return start

    def start_of(self, qpos):
        return qpos[:3]

    def _obs(self, pipeline_state, steps):
        return jnp.concatenate([pipeline_state.qpos, self._time_feature(steps), self.goal])

    def _touching(self, pipeline_state, margin=0.0):
        return jnp.zeros((), bool)

    def is_valid_start(self, start):
        return self.in_start_area(start[:2])

    def start_line(self, y):
        return jnp.stack([jnp.asarray(self.spec.start_x), y, jnp.asarray(self.spec.start_z)]).astype(jnp.float32)

    def area_start(self, xy, key):
        return jnp.concatenate([xy, jnp.array([self.spec.start_z])])

    def oracle_action(self, env_state):
        ee = self.state_of(env_state.pipeline_state)
        return oracle.toward(self, self.goal, ee), jnp.asarray(jnp.inf)  # nothing to keep clear of


class Toy(OfflineDemos):
    """AWAC from pool demos given up front, under a name of its own: the smallest new method."""
    name = "toy"
    baseline = False


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy task ``toy`` (a ``Straight`` task, 30-step episodes) and method ``toy``, each added
    the documented way; everything is undone after the test."""
    spec = TaskSpec(name="ToyStraight", goal=(-0.15, 0.0, 0.02), obstacles=(), start_x=0.15, horizon=30)
    monkeypatch.setitem(tasks.TASKS, "toy", tasks.Task("toy", Straight, spec, budget=300, checkpoints=(100, 200),
                                                       paper={"toy": "~50 %"}))
    monkeypatch.setitem(methods.REGISTRY, Toy.name, Toy)
    return tmp_path


RUN = [*TINY, *TINY_METHOD["awac"], "run.eval_every=100", "run.eval_episodes=2", "run.checkpoint_every=100000"]


def test_a_new_task_and_method_run_through_compare_and_reproduce(toy):
    table = compare.main(["--task", "toy", "--seeds", "1", "--methods", "toy", "--out", str(toy / "compare"),
                          "--no-progress", "run.total_env_steps=200", *RUN])
    assert "| toy |" in table and (toy / "compare" / "toy.json").is_file()

    args = ["--tasks", "toy", "--methods", "toy", "--seeds", "2", "--budget", "toy=300", "--out", str(toy / "sweeps"),
            "--docs", str(toy / "docs"), "--no-progress", *RUN]
    ran = reproduce.main(args)
    again = reproduce.main([*args, "--report-only"])
    assert again == ran
    row = next(line for line in again.splitlines() if line.startswith("| ToyStraight | toy |"))
    assert row.rstrip().endswith("| ~50 % |")  # the task record's paper column
    assert " 2 | " in row  # its 2 seeds


def test_the_new_kind_is_what_the_layers_above_ask_of_a_task(toy):
    """The kind answers for itself: the demonstrator's pace, the curriculum's disk radius and its
    proposals (the hand the only body: nothing else moves), the teacher page's scene and view."""
    env = envs.make("toy")
    assert isinstance(env, Straight) and envs.make("ToyStraight").spec == env.spec and env.observation_size == 7
    assert oracle.human_like(env) == (0.1, 0.5)
    cfg = load_config(None, ["env.task=toy", "method.name=clfd"])
    assert cfg.env.task == "ToyStraight" and float(CLfD(cfg, env).hparams().radius) == pytest.approx(0.04)
    centre = env.start_line(jnp.zeros(()))
    starts = jax.jit(lambda k: curriculum.sample_disk(env, k, centre, env.curriculum_radius, 16))(jax.random.PRNGKey(0))
    distance = np.linalg.norm(np.asarray(starts[:, :2] - centre[:2]), axis=-1)
    assert np.all(distance <= 0.04 + 1e-6) and np.all(np.asarray(starts[:, 2]) == np.asarray(centre[2]))
    assert protocol.scene_of(env)["start_parts"] == {"hand": 0}
    assert env.page_view(np.array([0.1, 0.2, 0.3])) == {"ee": [0.1, 0.2, 0.3]}


def test_a_method_is_a_baseline_only_if_it_says_so(toy):
    assert Toy.name not in claims.BASELINES
    assert set(claims.BASELINES) == {name for name, m in methods.REGISTRY.items() if m.baseline}
    assert "clfd" not in claims.BASELINES


def test_tasks_and_methods_are_refused_by_name_when_not_added():
    with pytest.raises(SystemExit, match="unknown"):
        reproduce.main(["--tasks", "toy", "--report-only"])
    with pytest.raises(SystemExit):
        compare.main(["--task", "toy"])


@dataclasses.dataclass(frozen=True)
class Steady:
    """A new demonstrator, the recipe's way: the scripted expert without noise, at full pace."""
    env: object
    in_graph = True

    def __call__(self, pool, start, key):
        return oracle.demonstrate(self.env, start, key, 0.0, 1.0)


def test_a_new_demonstrator_is_chosen_by_name_and_answers_from_the_start(toy, monkeypatch):
    monkeypatch.setitem(demonstrators.REGISTRY, "steady", (lambda cfg, env, from_pool: Steady(env), ()))
    cfg = load_config(None, [*paper_setting("toy", "clfd"), "curriculum.demonstrator=steady"])
    env = envs.make(cfg.env.task)
    demonstrator = demonstrators.make(cfg, env, from_pool=None)
    assert isinstance(demonstrator, Steady) and demonstrator.in_graph
    assert "curriculum.demonstrator" in demonstrators.config_keys(cfg)
    start = env.start_line(jnp.asarray(0.02))
    demo = jax.jit(demonstrator)(None, start, jax.random.PRNGKey(0))
    assert bool(demo.success)
    np.testing.assert_allclose(np.asarray(demo.states[0]), np.asarray(start), atol=1e-6)  # from exactly the start
    with pytest.raises(ConfigError, match="steady"):  # not added: refused by name
        monkeypatch.delitem(demonstrators.REGISTRY, "steady")
        load_config(None, [*paper_setting("toy", "clfd"), "curriculum.demonstrator=steady"])


# --------------------------------------------------------------------------- a new learner
@dataclasses.dataclass(frozen=True, kw_only=True)
class CloneConfig:
    """Static: the policy's widths, read from the run's ``[learner]`` section."""
    SECTION = "learner"
    policy_hidden: tuple[int, ...] = config_keys.field()


@struct.dataclass
class CloneHparams:
    """Traced: the step size, so a sweep over it shares one program."""
    SECTION = "learner"
    actor_lr: jax.Array = config_keys.field(jnp.float32)


@struct.dataclass
class CloneState:
    params: dict
    opt_state: optax.OptState


@struct.dataclass
class CloneMetrics:
    clone_loss: jax.Array
    finite: jax.Array


def _clone_policy(cfg, action_size):
    return networks.MLP(cfg.policy_hidden, out_size=action_size)


def clone_init(key, obs_size, action_size, cfg):
    params = _clone_policy(cfg, action_size).init(key, jnp.zeros((1, obs_size)))
    return CloneState(params, optim.ADAM.init(params))


def _clone_error(params, batch, cfg):
    action = jnp.tanh(_clone_policy(cfg, batch.action.shape[-1]).apply(params, batch.obs))
    return jnp.sum((action - batch.action) ** 2, axis=-1)


def clone_update(state, batch, is_demo, key, hp, cfg):
    """Behaviour cloning of the demo rows: the smallest learner that learns anything here."""
    batch = networks.as_batch(batch)
    loss, grads = jax.value_and_grad(
        lambda p: jnp.sum(_clone_error(p, batch, cfg) * is_demo) / jnp.maximum(is_demo.sum(), 1))(state.params)
    params, opt_state = optim.adam_step(state.params, grads, state.opt_state, hp.actor_lr, None)
    return CloneState(params, opt_state), CloneMetrics(loss, jnp.isfinite(loss))


def clone_act(state, obs, key, cfg, deterministic):
    action_size = state.params["params"]["out"]["kernel"].shape[-1]
    return jnp.tanh(_clone_policy(cfg, action_size).apply(state.params, obs))


def clone_td_error(state, batch, key, hp, cfg):
    return _clone_error(state.params, networks.as_batch(batch), cfg)  # (no critic: the imitation error)


def _clone_learner(cfg):
    return learner_seam.Bound(clone_init, clone_update, clone_act, clone_td_error,
                              config_keys.from_config(CloneConfig, cfg), config_keys.from_config(CloneHparams, cfg),
                              CloneMetrics, "lower learner.actor_lr")


# The agent module the recipe asks for: its keys and ``learner(cfg)``.
CLONE = types.SimpleNamespace(KEYS=config_keys.keys(CloneConfig, CloneHparams), TRACED=config_keys.keys(CloneHparams),
                              learner=_clone_learner)


def test_a_new_learner_runs_under_a_method_that_chooses_it_by_a_key(tmp_path, monkeypatch):
    """ARCHITECTURE's learner recipe: the agent's functions bound by ``learner.Bound``, its line in
    ``agents.LEARNERS``, and EARLY choosing it by ``early.learner``; a run trains it end to end."""
    from clfd_jax.running import runner

    monkeypatch.setitem(agents.LEARNERS, "clone", CLONE)
    monkeypatch.setitem(Early.LEARNERS, "clone", CLONE)
    cfg = load_config(None, [*paper_setting("point_reach_v0", "early"), *TINY, *TINY_METHOD["early"],
                             "early.learner=clone", "run.total_env_steps=200", "run.eval_every=100",
                             "run.eval_episodes=2", "run.checkpoint_every=100000", f"run.out_dir={tmp_path}"],
                      unread="ignore")  # (TINY sets critic widths, which the clone has none of)
    summary = runner.run(cfg, progress=True)
    run_dir = tmp_path / runner.run_name(cfg)
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    train = [r for r in rows if r.get("kind") == "train"]
    assert summary["env_steps"] >= 200 and train and all(r["finite"] == 1.0 for r in train)
    assert any(r["updates"] > 0 and r["clone_loss"] > 0 for r in train)  # its own metrics, logged
    read = Early.config_keys(cfg)
    assert "learner.policy_hidden" in read and "learner.actor_lr" in read and "learner.critic_hidden" not in read
    with pytest.raises(ConfigError, match="learner.critic_hidden"):  # a key it does not read is refused
        load_config(None, [*paper_setting("point_reach_v0", "early"), "early.learner=clone",
                           "learner.critic_hidden=[32]"])
    with pytest.raises(ConfigError, match="clone"):  # not added: refused by name
        monkeypatch.delitem(Early.LEARNERS, "clone")
        load_config(None, [*paper_setting("point_reach_v0", "early"), "early.learner=clone"])
