"""Run configuration: the YAML layers loaded into the schema's typed, frozen, validated settings.

    cfg = load_config(None, [*paper_setting("push_v1", "awac"), "learner.utd=2", "run.seed=3"])
    save_config(cfg, "runs/x/config.yaml")   # the fully resolved config, loadable again

The schema (``clfd_jax.schema``) types and checks each key without importing the plug-ins; this
loader adds what needs their code (the names they define, the task, the keys a method reads), so
every ``ConfigError`` is raised here, before a run writes anything.
"""

from __future__ import annotations

import dataclasses
import pathlib

from clfd_jax.schema import (
    CONFIG_DIR,
    DEFAULTS_PATH,
    PROTOCOLS,
    Config,
    ConfigError,
    build,
    config_to_dict,
    merge,
    parse_override,
    protocol_free,
    protocol_layer,
    read_yaml,
    runs_of,
    save_config,
    under_other_protocols,
)


def registries() -> dict[str, tuple[str, ...]]:
    """The names a schema field's ``registry`` allows, each read from the code that defines it (on
    first use: the plug-ins import JAX and the envs)."""
    import envs
    from clfd_jax import methods
    from clfd_jax.agents import awac
    from clfd_jax.methods import demonstrators
    from clfd_jax.methods.early import Early

    return {
        "methods": tuple(methods.REGISTRY),
        "demonstrators": tuple(demonstrators.REGISTRY),  # who answers a query: pool, oracle, human
        "early_learners": tuple(Early.LEARNERS),
        "weightings": tuple(awac.WEIGHTINGS),  # how AWAC turns advantages into policy weights
        "physics": tuple(envs.PHYSICS),  # the physics presets a task may be built with
    }


def __getattr__(name: str):
    """Each of ``registries()`` in capitals (``METHODS``, ``DEMONSTRATORS``, ``EARLY_LEARNERS``,
    ``WEIGHTINGS``, ``PHYSICS``)."""
    if name.isupper() and name.lower() in (found := registries()):
        return found[name.lower()]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def paper_setting(task: str | None = None, method: str | None = None) -> list[str]:
    """The overrides that make the defaults the paper's setting of ``task`` and ``method`` (either
    left out: the defaults' own), for every command that takes ``--task`` / ``--method``; the
    names are checked where the config is loaded."""
    return [*([f"env.task={task}"] if task else []), *([f"method.name={method}"] if method else [])]


def _resolve_task(task: str, where: str) -> str:
    """The env name of ``task``, an env or a short name (``envs.tasks.find``)."""
    from envs import tasks  # lazily: it pulls in MuJoCo / MJX

    try:
        return tasks.find(task).env
    except ValueError as e:
        raise ConfigError(f"{where}: {e}") from None


def _build(tree: dict, origin: dict) -> Config:
    """The schema's ``build``, then the task's name (``env.task`` always holds the env name after
    loading, whichever name the layers gave) and the checks across keys."""
    cfg = build(tree, origin, registries())
    env = dataclasses.replace(cfg.env, task=_resolve_task(cfg.env.task, f"env.task (set in {origin[('env', 'task')]})"))
    cur, train, dd = cfg.curriculum, cfg.train, cfg.ddpgfd_bc
    if cur.n_train % train.episodes_per_iteration:
        raise ConfigError(
            f"curriculum.n_train ({cur.n_train}) must be a multiple of train.episodes_per_iteration "
            f"({train.episodes_per_iteration}): the clfd training episodes run in batches of that size"
        )
    if dd.target_low is not None and dd.target_high is not None and dd.target_low >= dd.target_high:
        raise ConfigError(
            f"ddpgfd_bc.target_low ({dd.target_low}) must be below ddpgfd_bc.target_high ({dd.target_high}) "
            f"(set in {origin[('ddpgfd_bc', 'target_low')]} and {origin[('ddpgfd_bc', 'target_high')]}); "
            f"null leaves a side unclipped"
        )
    return dataclasses.replace(cfg, env=env)


def load_config(
    path: str | pathlib.Path | None = None, overrides: list[str] | tuple[str, ...] = (),
    defaults: str | pathlib.Path = DEFAULTS_PATH, unread: str = "refuse",
) -> Config:
    """``defaults``, then the protocol layer of the chosen method and protocol (``protocol_layer``),
    then the file at ``path`` (if any; not merged twice if it *is* the defaults file), then the
    ``section.key=value`` overrides; validated and typed. The method and protocol are read from
    all of them together, so the file or an override may set either.

    ``unread``: what happens to a key the file or an override sets, to another value than the
    defaults and the protocol layer give it, that the run's method does not read: ``refuse`` (a
    ``ConfigError`` naming the key, the method and what to do), or ``ignore`` (for settings given
    to several methods at once, such as a comparison's command line: each reads what applies)."""
    if unread not in ("refuse", "ignore"):
        raise ValueError(f"unread must be 'refuse' or 'ignore', got {unread!r}")
    defaults = pathlib.Path(defaults)
    layers = [(str(defaults), read_yaml(defaults))]
    if path is not None:
        path = pathlib.Path(path)
        if not (path.is_file() and path.resolve() == defaults.resolve()):
            layers.append((str(path), read_yaml(path)))
    for text in overrides:
        section, key, value = parse_override(text)
        layers.append((f"override {text!r}", {section: {key: value}}))
    tree: dict = {}
    origin: dict = {}
    for source, doc in layers:
        merge(tree, doc, origin, source)
    chosen = tree.get("method", {})
    layer = protocol_layer(str(chosen.get("name")), str(chosen.get("protocol")))
    base = layers[:1]  # what the run gets without a file or an override
    if layer is not None:
        base.append((str(layer), read_yaml(layer)))
        tree, origin = {}, {}
        for source, doc in [*base, *layers[1:]]:
            merge(tree, doc, origin, source)
    cfg = _build(tree, origin)
    _check_read(cfg, origin, base, unread)
    return cfg


def _check_read(cfg: Config, origin: dict, base: list[tuple[str, dict]], unread: str) -> None:
    """The checks that depend on which keys the run's method reads (declared where they are read:
    ``clfd_jax.methods.config_keys``), e.g. ``learner.lam`` set under ``ddpgfd_bc`` is refused."""
    from clfd_jax import methods

    keys = methods.config_keys(cfg)
    demos = cfg.demos
    if methods.reads(keys, "demos.num_offline_demos") and demos.num_offline_demos > demos.pool_size:
        raise ConfigError(
            f"demos.num_offline_demos ({demos.num_offline_demos}) must be <= demos.pool_size ({demos.pool_size})"
        )
    if unread == "ignore":
        return
    base_tree, base_origin = {}, {}
    for source, doc in base:
        merge(base_tree, doc, base_origin, source)
    base_cfg = _build(base_tree, base_origin)
    for (section, key), source in origin.items():
        name = f"{section}.{key}"
        if source in base_origin.values() or methods.reads(keys, name):
            continue
        if getattr(getattr(cfg, section), key) == getattr(getattr(base_cfg, section), key):
            continue  # the value it has anyway
        readers = _readers(cfg, name)
        demonstrated = any("curriculum.demonstrator" in r for r in readers)
        raise ConfigError(
            f"{name} (set in {source}) is not read by a run of method {cfg.method.name!r}"
            + (f" with demonstrator {cfg.curriculum.demonstrator!r}" if demonstrated else "")
            + ": it would change nothing; drop it"
            + (f", or set {' or '.join(readers)} for a run that reads it" if readers else "")
        )


def _readers(cfg: Config, name: str) -> list[str]:
    """The settings (method, demonstrator, EARLY's learner) under which a run reads key ``name``."""
    from clfd_jax import methods

    found, names = [], registries()
    for method in names["methods"]:
        for demonstrator in names["demonstrators"]:
            for learner in names["early_learners"]:
                variant = dataclasses.replace(
                    cfg, method=dataclasses.replace(cfg.method, name=method),
                    curriculum=dataclasses.replace(cfg.curriculum, demonstrator=demonstrator),
                    early=dataclasses.replace(cfg.early, learner=learner))
                if methods.reads(methods.config_keys(variant), name):
                    changed = [f"{k}={v}" for k, v, now in (
                        ("method.name", method, cfg.method.name),
                        ("curriculum.demonstrator", demonstrator, cfg.curriculum.demonstrator),
                        ("early.learner", learner, cfg.early.learner)) if v != now]
                    found.append(" ".join(changed))
    fewest = min((len(f.split()) for f in found), default=0)
    return sorted({f for f in found if len(f.split()) == fewest})


def run_name(cfg: Config) -> str:
    """``run.name``, or ``<task>_<method>_s<seed>`` when it is null."""
    if cfg.run.name:
        return cfg.run.name
    from envs import tasks  # lazily: it pulls in MuJoCo / MJX

    return f"{tasks.find(cfg.env.task).short}_{cfg.method.name}_s{cfg.run.seed}"


# the registries in capitals (METHODS, ...) are looked up on access by ``__getattr__``, so not listed
__all__ = [
    "CONFIG_DIR", "DEFAULTS_PATH", "PROTOCOLS",
    "Config", "ConfigError", "config_to_dict", "load_config", "paper_setting", "parse_override", "protocol_free",
    "protocol_layer",
    "read_yaml", "registries", "run_name", "runs_of", "save_config", "under_other_protocols",
]
