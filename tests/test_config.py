"""Configs: defaults and every shipped file load; overrides are typed; every mistake is a clear
ConfigError that names the problem."""

from __future__ import annotations

import dataclasses

import pytest

import envs
from clfd_jax import config as C
from clfd_jax import config_keys, schema
from clfd_jax.config import ConfigError, load_config, paper_setting

SHIPPED = sorted(p for p in C.CONFIG_DIR.glob("*/*.yaml") if p.parent.name != "sweeps")  # (grids: test_sweep.py)


def test_defaults_load_with_the_documented_values():
    cfg = load_config(overrides=["method.protocol=shared"])  # [learner] as written (no protocol layer)
    assert cfg.env.task == "ReachWithObstacleV0" and cfg.method == schema.MethodConfig("awac", "shared")
    L = cfg.learner
    assert L.policy_hidden == (256, 256, 256, 256) and L.critic_hidden == (256, 256)
    assert (L.num_critics, L.layer_norm, L.weighting) == (2, True, "softmax")
    assert (L.max_weight, L.lam, L.actor_lr, L.critic_lr) == (100.0, 0.3, 3e-4, 3e-4)
    assert (L.discount, L.tau, L.policy_weight_decay) == (0.99, 0.005, 1e-4)
    assert (L.batch_size, L.demo_fraction, L.utd, L.buffer_capacity) == (1024, 0.5, 1, 1_000_000)
    assert isinstance(L.max_weight, float) and isinstance(L.buffer_capacity, int)
    d = cfg.demos
    assert (d.pool_size, d.num_offline_demos, d.noise, d.speed, d.pool_path) == (60, 10, None, None, None)
    r = cfg.run
    assert (r.out_dir, r.eval_every, r.eval_episodes) == ("runs", 1000, 20)
    assert cfg.train.episodes_per_iteration == 20
    assert load_config(C.DEFAULTS_PATH, ["method.protocol=shared"]) == cfg
    hash(cfg)  # frozen, tuples: usable as a static jit argument
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.learner.utd = 3


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_shipped_config_loads(path):
    cfg = load_config(path)
    assert cfg.env.task in envs.names()
    assert cfg.method.name in C.METHODS
    # A file overrides only what differs: everything else is the default (and its protocol layer).
    assert cfg.learner == load_config(overrides=[f"method.name={cfg.method.name}"]).learner


ENV_NAMES = {"reach_v0": "ReachWithObstacleV0", "reach_v1": "ReachWithObstacleV1",
             "push_v0": "PushWithObstacleV0", "push_v1": "PushWithObstacleV1"}


class _Started(Exception):
    """Raised in place of a run: the config it was given is its argument."""


def train_config(monkeypatch, argv: list[str]):
    """The config ``train.py argv`` runs (the run itself is not started)."""
    import train
    from clfd_jax.running import runner

    def run(cfg, **kwargs):
        raise _Started(cfg)

    monkeypatch.setattr(runner, "run", run)
    with pytest.raises(_Started) as e:
        train.main(argv)
    return e.value.args[0]


def _flat(cfg) -> dict:
    return {(section, key): v for section, body in C.config_to_dict(cfg).items() for key, v in body.items()}


@pytest.mark.parametrize("method", ["clfd", "awac", "early", "ddpgfd_bc"])
@pytest.mark.parametrize("task", list(ENV_NAMES))
def test_task_and_method_give_the_paper_setting(monkeypatch, task, method):
    """``train.py --task T --method M``: the defaults with env.task and method.name set, nothing else
    (the method's protocol layer comes with its name)."""
    cfg = train_config(monkeypatch, ["--task", task, "--method", method])
    assert cfg == load_config(C.DEFAULTS_PATH, [f"env.task={task}", f"method.name={method}"])
    on_the_default_task = _flat(load_config(C.DEFAULTS_PATH, [f"method.name={method}"]))
    differences = {k: v for k, v in _flat(cfg).items() if v != on_the_default_task[k]}
    assert differences == ({} if task == "reach_v0" else {("env", "task"): ENV_NAMES[task]})
    assert on_the_default_task[("env", "task")] == "ReachWithObstacleV0"


def test_task_and_method_are_overrides_over_a_config_file_and_refused_by_a_resume(monkeypatch, tmp_path, capsys):
    quick = str(C.CONFIG_DIR / "quickstart.yaml")
    assert train_config(monkeypatch, []) == load_config(quick)  # no option: the quickstart
    on_push = load_config(quick, ["env.task=push_v0"])
    assert train_config(monkeypatch, ["--config", quick, "--task", "push_v0"]) == on_push
    early = load_config(None, [*paper_setting(None, "early"), "run.seed=2"])
    assert train_config(monkeypatch, ["--method", "early", "run.seed=2"]) == early
    import train

    (tmp_path / "config.yaml").write_text("")
    assert train.main(["--resume", str(tmp_path), "--task", "push_v0", "--method", "clfd"]) == 2
    assert "--resume uses the run's own config.yaml; drop --task and --method" in capsys.readouterr().err


def test_an_unknown_task_or_method_on_the_command_line_is_a_config_error(tmp_path, capsys):
    import train

    assert train.main(["--task", "bogus", f"run.out_dir={tmp_path}"]) == 2
    err = capsys.readouterr().err
    assert "config error: env.task (set in override 'env.task=bogus'): unknown task 'bogus'" in err
    assert all(name in err for name in ENV_NAMES)
    assert train.main(["--task", "push_v0", "--method", "dagger", f"run.out_dir={tmp_path}"]) == 2
    err = capsys.readouterr().err
    assert "config error: method.name" in err and all(f"'{m}'" in err for m in C.METHODS)
    assert not any(tmp_path.iterdir())


def test_overrides_are_typed():
    cfg = load_config(
        None,
        [
            *paper_setting("push_v1", "awac"),
            "learner.utd=4",
            "learner.actor_lr=1e-4",  # PyYAML reads this as a string; still a float
            "learner.max_weight=20",  # int where a float is expected
            "learner.policy_hidden=[64, 32]",
            "learner.layer_norm=false",
            "learner.weighting=clip",
            "demos.noise=0.2",
            "run.name=my_run",
            "run.total_env_steps=1e5",
            "env.task=reach_v1",  # short name -> env name
        ],
    )
    L = cfg.learner
    assert L.utd == 4 and type(L.utd) is int
    assert L.actor_lr == 1e-4 and type(L.actor_lr) is float
    assert L.max_weight == 20.0 and type(L.max_weight) is float
    assert L.policy_hidden == (64, 32) and L.layer_norm is False and L.weighting == "clip"
    assert cfg.demos.noise == 0.2 and cfg.run.name == "my_run"
    assert cfg.run.total_env_steps == 100_000 and type(cfg.run.total_env_steps) is int
    assert cfg.env.task == "ReachWithObstacleV1"
    assert C.run_name(cfg) == "my_run"
    assert C.run_name(load_config(None, ["env.task=push_v0", "run.seed=3"])) == "push_v0_awac_s3"
    # The last override wins; null resets an optional key.
    cfg = load_config(None, ["demos.noise=0.1", "demos.noise=null", "run.seed=1", "run.seed=2"])
    assert cfg.demos.noise is None and cfg.run.seed == 2


def test_save_and_load_round_trip(tmp_path):
    cfg = load_config(None, ["learner.critic_hidden=[8]", "demos.speed=0.7"])
    out = tmp_path / "sub" / "config.yaml"
    C.save_config(cfg, out)
    assert load_config(out) == cfg
    d = C.config_to_dict(cfg)
    assert d["learner"]["critic_hidden"] == [8] and set(d) == set(schema.SECTIONS)


def _err(overrides=(), path=None, **kw) -> str:
    with pytest.raises(ConfigError) as e:
        load_config(path, list(overrides), **kw)
    return str(e.value)


def test_unknown_key_and_section():
    msg = _err(["learner.batchsize=3"])
    assert "learner.batchsize" in msg and "batch_size" in msg and "allowed keys" in msg
    assert "override" in msg
    msg = _err(["lerner.utd=3"])
    assert "unknown section 'lerner'" in msg and "learner" in msg
    msg = _err(["utd=3"])
    assert "section.key=value" in msg


def test_unknown_key_in_a_file_names_the_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("learner:\n  utd: 2\n  gamma: 0.9\n")
    msg = _err(path=p)
    assert str(p) in msg and "learner.gamma" in msg and "discount" in msg


def test_wrong_types_name_the_expected_type():
    msg = _err(["learner.batch_size=big"])
    assert "learner.batch_size" in msg and "an integer" in msg and "'big'" in msg
    assert "an integer" in _err(["learner.utd=1.5"])
    assert "true or false" in _err(["learner.layer_norm=1"])
    assert "a number or null" in _err(["demos.noise=abc"])
    assert "list" in _err(["learner.policy_hidden=256"])
    assert "learner.policy_hidden[1]" in _err(["learner.policy_hidden=[256, x]"])
    assert "an integer" in _err(["run.seed=true"])  # bools are not integers


def test_bad_values():
    msg = _err(["learner.weighting=softmx"])
    assert "learner.weighting" in msg and "'softmax'" in msg and "'clip'" in msg
    msg = _err(["learner.batch_size=0"])
    assert "learner.batch_size" in msg and "> 0" in msg
    assert "> 0" in _err(["learner.policy_hidden=[256, -1]"])
    assert "in [0, 1]" in _err(["learner.demo_fraction=1.5"])
    assert "in (0, 1]" in _err(["learner.discount=0"])
    assert "num_offline_demos" in _err(["demos.num_offline_demos=61"])


def test_a_bad_ddpgfd_bc_clip_is_refused_before_the_run_writes_anything(tmp_path, capsys):
    msg = _err(["method.name=ddpgfd_bc", "ddpgfd_bc.target_low=1000", "ddpgfd_bc.target_high=-1120"])
    assert "ddpgfd_bc.target_low (1000.0) must be below ddpgfd_bc.target_high (-1120.0)" in msg
    import train

    argv = ["--task", "reach_v0", "--method", "ddpgfd_bc", f"run.out_dir={tmp_path}", "ddpgfd_bc.target_low=0",
            "ddpgfd_bc.target_high=0"]
    assert train.main(argv) == 2
    assert "config error: ddpgfd_bc.target_low (0.0) must be below" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # no run folder, no config.yaml


def test_unknown_task_lists_the_tasks():
    msg = _err(["env.task=ReachV9"])
    assert "unknown task 'ReachV9'" in msg
    for name in envs.names():
        assert name in msg


def test_physics_preset_is_a_checked_choice():
    assert C.load_config(None, ["env.physics=fast"]).env.physics == "fast"
    assert C.load_config(None, []).env.physics == "default"
    msg = _err(["env.physics=quick"])
    assert "env.physics" in msg and all(f"'{p}'" in msg for p in envs.PHYSICS)


def test_unknown_method_lists_the_methods():
    msg = _err(["method.name=dagger"])
    assert "method.name" in msg and all(f"'{m}'" in msg for m in C.METHODS)


def test_malformed_yaml(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("learner:\n  utd: [1, 2\n")
    msg = _err(path=p)
    assert "malformed YAML" in msg and str(p) in msg and "line" in msg
    p.write_text("- just\n- a list\n")
    assert "mapping" in _err(path=p)
    p.write_text("learner: 3\n")
    assert "section 'learner' must be a mapping" in _err(path=p)
    assert "not valid YAML" in _err(["learner.policy_hidden=[1, 2"])


def test_missing_file_lists_the_configs(tmp_path):
    msg = _err(path=tmp_path / "nope.yaml")
    assert "not found" in msg and "quickstart.yaml" in msg and "protocols/paper/awac.yaml" in msg


def test_incomplete_defaults_are_reported(tmp_path):
    p = tmp_path / "defaults.yaml"
    p.write_text(C.DEFAULTS_PATH.read_text().replace("  utd: 1\n", ""))
    msg = _err(defaults=p)
    assert "missing key learner.utd" in msg


def test_demo_fraction_null_means_uniform_over_both_buffers():
    cfg = load_config(None, ["learner.demo_fraction=null"])
    assert cfg.learner.demo_fraction is None
    with pytest.raises(ConfigError, match="demo_fraction"):
        load_config(None, ["learner.demo_fraction=1.5"])


def test_paper_protocol_gives_each_baseline_its_own_learner():
    shared = {m: load_config(None, [*paper_setting("reach_v1", m), "method.protocol=shared"]) for m in C.METHODS}
    paper = {m: load_config(None, paper_setting("reach_v1", m)) for m in C.METHODS}
    assert all(c.method.protocol == "paper" for c in paper.values())  # the default
    # clfd: its stabilised learner under both; under shared every method has it.
    assert paper["clfd"] == dataclasses.replace(shared["clfd"], method=schema.MethodConfig("clfd", "paper"))
    assert all(c.learner == shared["clfd"].learner for c in shared.values())
    assert (shared["clfd"].learner.layer_norm, shared["clfd"].learner.demo_fraction) == (True, 0.5)
    # AWAC (Nair et al. 2020): no LayerNorm, uniform over D and R together, its offline phase
    # (25,000 updates of 128 rows), otherwise the defaults.
    assert paper["awac"].learner == dataclasses.replace(shared["awac"].learner, layer_norm=False, demo_fraction=None,
                                                        offline_updates=25_000, offline_batch_size=128)
    # DDPGfD-BC (Nair et al. 2018): one 3x256 critic, 3x256 actor, lr 1e-3, 128 demo rows of 1024.
    L, D = paper["ddpgfd_bc"].learner, paper["ddpgfd_bc"].ddpgfd_bc
    assert (L.policy_hidden, L.critic_hidden, L.num_critics, L.layer_norm) == ((256,) * 3, (256,) * 3, 1, False)
    assert (L.actor_lr, L.critic_lr, L.batch_size, L.batch_size * L.demo_fraction) == (1e-3, 1e-3, 1024, 128)
    assert (L.discount, L.tau, D.lambda1, D.exploration_std, D.random_eps, D.action_l2) == (0.98, 0.05,
                                                                                            1e-3, 0.2, 0.3, 1.0)
    assert (D.target_low, D.target_high) == (-1120.0, 1000.0) and shared["ddpgfd_bc"].ddpgfd_bc.target_low is None
    # EARLY decides a query after every episode: one episode per iteration.
    assert paper["early"].train.episodes_per_iteration == 1 and shared["early"].train.episodes_per_iteration == 20
    # EARLY (Hou et al. 2024): SAC-v1, 2x256, lr 3e-4, tau 0.01, batch 128 = 64 + 64.
    L, E = paper["early"].learner, paper["early"]
    assert (E.early.learner, E.sac.alpha, E.sac.policy_reg) == ("sac", 1.0, 0.0)
    assert shared["early"].early.learner == "awac"
    assert (L.policy_hidden, L.critic_hidden, L.layer_norm, L.tau, L.batch_size, L.demo_fraction) == (
        (256, 256), (256, 256), False, 0.01, 128, 0.5)


def test_overrides_and_a_file_win_over_the_protocol_layer(tmp_path):
    assert load_config(None, ["method.name=awac", "learner.layer_norm=true"]).learner.layer_norm
    f = tmp_path / "mine.yaml"
    f.write_text("method:\n  name: awac\nlearner:\n  demo_fraction: 0.25\n")
    cfg = load_config(f)
    assert (cfg.learner.demo_fraction, cfg.learner.layer_norm) == (0.25, False)  # the file, then the layer's
    assert C.protocol_layer("clfd", "paper") is None and C.protocol_layer("awac", "shared") is None


def test_unknown_protocol_lists_the_protocols():
    with pytest.raises(ConfigError, match="method.protocol must be one of 'paper', 'shared'"):
        load_config(overrides=["method.protocol=papr"])


# ------------------------------------------------------------------ keys a method does not read
def test_a_key_the_method_does_not_read_is_refused_with_what_to_do(tmp_path):
    msg = _err(["method.name=ddpgfd_bc", "learner.lam=0.5"])
    assert "learner.lam (set in override 'learner.lam=0.5') is not read by a run of method 'ddpgfd_bc'" in msg
    assert "drop it, or set method.name=awac or method.name=clfd or method.name=early" in msg
    assert "set curriculum.demonstrator=human" in _err(["method.name=clfd", "human.port=9"])
    assert "early.learner=sac" in _err(["method.name=early", "method.protocol=shared", "sac.alpha=0.5"])
    f = tmp_path / "mine.yaml"
    f.write_text("method:\n  name: clfd\nearly:\n  rho: 0.5\n")
    assert f"early.rho (set in {f})" in _err(path=f)
    # the value the run has anyway, and a setting given to several methods at once, are accepted
    assert load_config(None, ["method.name=ddpgfd_bc", "learner.lam=0.3"]).learner.lam == 0.3
    assert load_config(None, ["method.name=ddpgfd_bc", "learner.lam=0.5"], unread="ignore").learner.lam == 0.5
    # the pool must hold the offline demos only where a method takes them
    assert load_config(None, ["method.name=clfd", "demos.pool_size=4"]).demos.pool_size == 4


@pytest.mark.parametrize("method", ["awac", "clfd", "early", "ddpgfd_bc"])
def test_a_saved_config_loads_again(tmp_path, method, tiny):
    """A run's config.yaml holds every key: the unread ones at the values it got them with."""
    cfg = load_config(None, [*paper_setting("push_v1", method), *tiny(method)])
    C.save_config(cfg, tmp_path / "config.yaml")
    assert load_config(tmp_path / "config.yaml") == cfg


def test_every_key_is_read_by_some_run():
    """No dead key: each is read by some method (with some demonstrator and EARLY learner)."""
    from clfd_jax import methods

    cfg = load_config()
    variants = [dataclasses.replace(cfg, method=schema.MethodConfig(m, "paper"),
                                    curriculum=dataclasses.replace(cfg.curriculum, demonstrator=d),
                                    early=dataclasses.replace(cfg.early, learner=lrn))
                for m in C.METHODS for d in C.DEMONSTRATORS for lrn in C.EARLY_LEARNERS]
    read = [methods.config_keys(v) for v in variants]
    dead = [f"{s}.{f.name}" for s, cls in schema.SECTIONS.items() for f in dataclasses.fields(cls)
            if not any(methods.reads(keys, f"{s}.{f.name}") for keys in read)]
    assert not dead


def test_the_lists_of_names_come_from_the_code_that_defines_them():
    from clfd_jax import methods
    from clfd_jax.agents import LEARNERS, awac
    from clfd_jax.core import grid
    from clfd_jax.methods import demonstrators
    from clfd_jax.methods.early import Early

    assert C.METHODS == tuple(methods.REGISTRY) and C.WEIGHTINGS == awac.WEIGHTINGS
    assert C.DEMONSTRATORS == tuple(demonstrators.REGISTRY) and C.EARLY_LEARNERS == tuple(Early.LEARNERS)
    assert C.PHYSICS == tuple(envs.PHYSICS)
    # one list of the plug-ins' registries (the loader's), each of them some key's allowed values
    used = {f.metadata["registry"] for cls in schema.SECTIONS.values() for f in dataclasses.fields(cls)} - {None}
    assert used == set(C.registries())
    traced = {k for m in methods.REGISTRY.values() if m.Hparams for k in config_keys.keys(m.Hparams)}
    traced |= {k for agent in LEARNERS.values() for k in agent.TRACED}
    assert set(grid.TRACED_KEYS) == {"run.seed", *traced}
    assert {"curriculum.w", "early.rho", "learner.lam", "sac.alpha", "ddpgfd_bc.lambda1"} <= set(grid.TRACED_KEYS)
    assert "learner.batch_size" not in grid.TRACED_KEYS  # a shape
