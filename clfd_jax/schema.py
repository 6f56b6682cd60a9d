"""The run configuration's schema: its sections as typed, frozen dataclasses, and how YAML
becomes them (read, merge, coerce, check), and back (save).

    tree, origin = {}, {}
    schema.merge(tree, schema.read_yaml(schema.DEFAULTS_PATH), origin, "defaults.yaml")
    cfg = schema.build(tree, origin, names)  # names: the allowed values the plug-ins define

A key is declared once, here (type, default, range, allowed values, help; ``configs/defaults.yaml``
is written from them, ``python -m clfd_jax.schema --write-defaults``). A bad key or value raises
``ConfigError`` naming the key, where it came from and what is allowed. Lists become tuples, so a
``Config`` is hashable and can be a static argument to ``jax.jit``. The plug-ins' names come in as
``names`` from the loader, so this module imports nothing of them and they can name ``Config``
(docs/ARCHITECTURE.md, "Imports run one way").
"""

from __future__ import annotations

import dataclasses
import difflib
import pathlib
import textwrap
import types
import typing
from typing import Any, Mapping, Optional, Sequence, Union

import yaml

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[1] / "configs"
DEFAULTS_PATH = CONFIG_DIR / "defaults.yaml"

# Which learner each baseline trains (``method.protocol``): ``paper`` gives every baseline its own
# paper's learner and hyperparameters (``configs/protocols/paper/<method>.yaml``, merged over the
# defaults before a run's own file), as the paper ran its comparison; ``shared`` runs every method on
# clfd's stabilised learner (``configs/defaults.yaml [learner]``: LayerNorm critics, 50/50 demo /
# roll-out batches), the ablation that separates the curriculum from the learner. clfd itself
# runs the same learner under both.
PROTOCOLS: tuple[str, ...] = ("paper", "shared")
PROTOCOL_DIR = CONFIG_DIR / "protocols"
# Bare overrides (``key=value``, no section) accepted as aliases of ``section.key=value``.
BARE_ALIASES: dict[str, str] = {"demonstrator": "curriculum.demonstrator"}


class ConfigError(ValueError):
    """A config file, override or value that is malformed or not allowed."""


def _f(default: Any, help: str, *, check: str | None = None, choices: tuple | None = None,
       registry: str | None = None):
    """A key: its default, its help, an optional range check ("positive", "nonnegative", "unit" =
    in [0, 1], "unit_open" = in (0, 1]) and optional allowed values: a tuple, or the name of a list
    the plug-ins define (``registry``: one of ``build``'s ``names``)."""
    return dataclasses.field(default=default,
                             metadata={"help": help, "check": check, "choices": choices, "registry": registry})


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Where a run writes, how long it runs and how often it evaluates (step counts are env steps)."""
    name: Optional[str] = _f(None, "run name (output folder under out_dir); null: <task>_<method>_s<seed>")
    seed: int = _f(0, "PRNG seed of the run", check="nonnegative")
    out_dir: str = _f("runs", "root folder for run outputs")
    total_env_steps: int = _f(200_000, "stop after this many simulated env steps (all of them counted)",
                                       check="positive")
    eval_every: int = _f(1000, "evaluate every this many env steps", check="positive")
    eval_episodes: int = _f(20, "evaluation episodes from the task's start distribution", check="positive")
    checkpoint_every: int = _f(10_000, "write a checkpoint every this many env steps", check="positive")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The task and its physics."""
    task: str = _f("ReachWithObstacleV0", "task: an env name (envs.names()) or its short name (reach_v0, ...)")
    physics: str = _f("default", "physics preset (envs.PHYSICS): default, what the tasks are tuned and tested with; "
                                 "lean and fast trade solver accuracy for speed, which Reach tolerates and Push does "
                                 "not; cg swaps in MuJoCo's CG solver (docs/PERFORMANCE.md)", registry="physics")


@dataclasses.dataclass(frozen=True)
class MethodConfig:
    """The learning method, and the learners the baselines train (the protocol)."""
    name: str = _f("awac", "learning method", registry="methods")
    protocol: str = _f("paper", "paper: each baseline on its own paper's learner and hyperparameters "
                                "(configs/protocols/paper/); shared: every method on clfd's learner ([learner])",
                                choices=PROTOCOLS)


@dataclasses.dataclass(frozen=True)
class DemosConfig:
    """The task's demo pool and the demos given to the learner up front."""
    pool_size: int = _f(60, "demos in the task's demo pool", check="positive")
    num_offline_demos: int = _f(10, "pool demos given to the learner up front", check="nonnegative")
    noise: Optional[float] = _f(None, "oracle noise; null: the task's human-like default", check="nonnegative")
    speed: Optional[float] = _f(None, "oracle speed cap; null: the task's human-like default", check="positive")
    pool_path: Optional[str] = _f(None, "load the demo pool from this .npz; null: build it with the oracle")


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """clfd's learner (AWAC, LayerNorm critics, balanced batches); under protocol paper each baseline's
    own settings are merged over it (configs/protocols/paper/)."""
    policy_hidden: tuple[int, ...] = _f((256, 256, 256, 256), "policy MLP hidden widths", check="positive")
    critic_hidden: tuple[int, ...] = _f((256, 256), "critic MLP hidden widths", check="positive")
    num_critics: int = _f(2, "critics in the ensemble (min over them for targets)", check="positive")
    layer_norm: bool = _f(True, "LayerNorm after each hidden layer of the critics")
    weighting: str = _f("softmax", "advantage weighting of the AWAC policy loss", registry="weightings")
    max_weight: float = _f(100.0, "clip of the advantage weights", check="positive")
    lam: float = _f(0.3, "AWAC temperature lambda", check="positive")
    actor_lr: float = _f(3e-4, "policy learning rate", check="positive")
    critic_lr: float = _f(3e-4, "critic learning rate", check="positive")
    discount: float = _f(0.99, "discount gamma", check="unit_open")
    tau: float = _f(0.005, "Polyak rate of the target critics", check="unit_open")
    policy_weight_decay: float = _f(1e-4, "weight decay of the policy optimiser", check="nonnegative")
    batch_size: int = _f(1024, "transitions per gradient update", check="positive")
    demo_fraction: Optional[float] = _f(0.5, "share of each batch drawn from the demo buffer; null: uniform over D and "
                                             "R together (vanilla AWAC)", check="unit")
    utd: int = _f(1, "gradient updates per env step of training roll-outs", check="positive")
    buffer_capacity: int = _f(1_000_000, "roll-out replay buffer capacity (transitions)", check="positive")
    offline_updates: int = _f(0, "AWAC: updates on the demo buffer alone before the first roll-out (the AWAC paper's "
                                 "offline phase; no env step counts for it); 0: learning starts online",
                                 check="nonnegative")
    offline_batch_size: Optional[int] = _f(None, "AWAC: transitions per offline-phase update (the AWAC code's "
                                                 "bc_batch_size, 128); null: batch_size", check="positive")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """How training roll-outs are batched."""
    episodes_per_iteration: int = _f(20, "training episodes rolled out in one vmapped call before their updates (awac, "
                                         "early, ddpgfd_bc: one such call per iteration)", check="positive")
    rollout_chunk: int = _f(0, "0: every roll-out simulates the whole horizon; k > 0: it stops after the first k-step "
                               "chunk at whose end every episode of its batch is over. Same results; on a GPU it skips "
                               "the steps of finished episodes", check="nonnegative")


@dataclasses.dataclass(frozen=True)
class CurriculumConfig:
    """Method clfd (the paper's Algorithm 1); early reads demo_budget and demonstrator."""
    n_eval: int = _f(10, "N_eval: episodes per candidate curriculum evaluation", check="positive")
    n_train: int = _f(20, "N_train: training episodes from the selected curriculum per iteration", check="positive")
    w: float = _f(0.7, "success-rate threshold of the reachability score and of removal", check="unit_open")
    delta_g: int = _f(10, "stage update size of the base-demo and query-demo stages (steps)", check="positive")
    demo_budget: int = _f(10, "N_d: online demos the method may query", check="nonnegative")
    query_every: int = _f(5, "iterations between queries: n of the text's N_q = n N_train episodes (N_train = 20 "
                             "episodes per iteration; the prototype's n = 5 is a query every 100 episodes); Algorithm "
                             "1's line k % N_train == 0 over iterations reads as query_every = 20", check="positive")
    radius: Optional[float] = _f(None, "curriculum disk radius (m); null: 0.10 for Reach (EE), 0.05 for Push (cube)",
                                       check="positive")
    max_candidates: int = _f(16, "capacity of the candidate curricula list (fixed shapes)", check="positive")
    arc_samples: Optional[int] = _f(None, "proposals on the arc per query (query_rule); null: 64 for uniform, 10 for "
                                          "farthest (curriculum.ARC_SAMPLES)", check="positive")
    query_rule: str = _f("uniform", "query start on the arc: uniform over its valid part (the paper) | farthest: of "
                                    "arc_samples proposals within +-90 degrees, the valid one farthest from the base "
                                    "state (the prototype)", choices=("uniform", "farthest"))
    push_hand: str = _f("centre", "Push curriculum disks and arc queries: behind: the hand behind each sampled cube, "
                                  "away from the goal, just clear of it | offset: the centre's hand-cube offset "
                                  "(invalid around a pushing-contact centre) | centre: the centre's offset where that "
                                  "start is valid, else behind", choices=("behind", "offset", "centre"))
    base_start: str = _f("random", "base demo start: random: from rho_0 (the paper) | centre: the centre of the start "
                                   "line (the prototype)", choices=("random", "centre"))
    demonstrator: str = _f("pool", "who answers queries", registry="demonstrators")
    max_stage: Optional[int] = _f(None, "clfd: the base-demo stage g never passes this (steps back from the base "
                                        "demo's end); null: T_b, Algorithm 1. 1 keeps the curriculum at its easiest "
                                        "stage (a diagnostic)", check="positive")
    count_eval_steps: bool = _f(True, "clfd: curriculum-evaluation roll-outs count toward run.total_env_steps and the "
                                      "env-step axis (the paper does not say; false counts training and demo steps "
                                      "only)")
    # Rules where the authors' code differs from Algorithm 1 as written
    # (configs/variants/clfd_authors.yaml sets them all)
    update_on_eval: bool = _f(False, "clfd: one learner update per curriculum-evaluation step too, candidate and "
                                     "post-update (the authors' code: every simulated step updates); false: after "
                                     "training roll-outs only (Algorithm 1)")
    base_candidate: str = _f("added", "clfd: added: each time the base candidate is trained g advances and a new "
                                      "candidate at s_base[T_b - g] is added (Algorithm 1) | in_place: the authors' "
                                      "code: one base candidate, moved by delta_g only when mastered (q' >= w), never "
                                      "removed; mastered at T_b it becomes the start line within line_width of the "
                                      "base start, widened by line_width at each mastery",
                                      choices=("added", "in_place"))
    line_width: float = _f(0.05, "clfd, base_candidate=in_place: the start-line candidate's half-width and its "
                                 "widening step (m)", check="positive")
    fixed_eval_starts: bool = _f(False, "clfd: each candidate's n_eval evaluation starts are drawn once (when it is "
                                        "added, moved or widened) and reused by its evaluations (the authors' code); "
                                        "false: drawn anew each time")
    score_at_w: str = _f("mastered", "clfd: the reachability score of q == w: mastered (1; Algorithm 1's q >= w) | "
                                     "edge (3; the authors' code's 0 < q <= w)", choices=("mastered", "edge"))
    budget_counts_base: bool = _f(False, "clfd: N_d counts the base demo, so demo_budget - 1 demos are queried (the "
                                         "authors' code); false: demo_budget queried demos besides the base demo")
    disk_draw: str = _f("area", "clfd: a disk start's distance from the centre: area: uniform over the disk | radius: "
                                "r ~ U(0, radius), bunched near the centre (the authors' code)",
                                choices=("area", "radius"))


@dataclasses.dataclass(frozen=True)
class EarlyConfig:
    """Method early (EARLY, Hou et al. 2024)."""
    rho: float = _f(0.3, "EARLY: query when the episode's TD error is in the top rho of the pool", check="unit_open")
    pool_size: int = _f(20, "EARLY: FIFO pool of the last (TD error, start) pairs", check="positive")
    learner: str = _f("awac", "EARLY: which learner it trains; sac = EARLY's own SAC-v1 ([sac]; networks and rates: "
                              "[learner])", registry="early_learners")


@dataclasses.dataclass(frozen=True)
class SACSectionConfig:
    """early.learner=sac: SAC-v1 (Haarnoja et al. 2018a) as EARLY's code runs it; networks and rates:
    [learner]."""
    alpha: float = _f(1.0, "SAC (early.learner=sac): fixed entropy weight alpha (EARLY: 1.0)", check="nonnegative")
    policy_reg: float = _f(1e-3, "SAC: weight of the policy's mean^2 and log_std^2 penalties (SAC-v1: 1e-3)",
                                 check="nonnegative")


@dataclasses.dataclass(frozen=True)
class DDPGfDBCConfig:
    """Method ddpgfd_bc (DDPGfD-BC, Nair et al. 2018); networks and rates: [learner]."""
    lambda1: float = _f(1e-3, "DDPGfD-BC: weight of the Q term of the actor loss", check="nonnegative")
    exploration_std: float = _f(0.1, "DDPGfD-BC: std of the Gaussian action noise in training roll-outs",
                                     check="nonnegative")
    random_eps: float = _f(0.0, "DDPGfD-BC: probability that a training roll-out action is uniform random in [-1, 1]^3 "
                                "(HER baselines, which Nair et al. built on: 0.3)", check="unit")
    action_l2: float = _f(0.0, "DDPGfD-BC: weight of the action penalty mean(pi(s)^2) in the actor loss, times lambda1 "
                               "(HER baselines: 1.0)", check="nonnegative")
    target_low: Optional[float] = _f(None, "DDPGfD-BC: lower clip of the critic's TD targets (the HER baselines' "
                                           "clip_return: -1/(1-gamma) for their -1/0 rewards); null: none")
    target_high: Optional[float] = _f(None, "DDPGfD-BC: upper clip of the critic's TD targets (HER baselines: 0, their "
                                            "largest return; these tasks: 1000, the success reward); null: none")


@dataclasses.dataclass(frozen=True)
class HumanConfig:
    """demonstrator=human: the teacher's page (clfd_jax/human, docs/HUMAN_STUDY.md)."""
    host: str = _f("127.0.0.1", "demonstrator=human: interface address; anything but localhost needs token (or a "
                                "generated one)")
    port: int = _f(8765, "demonstrator=human: interface port (0: any free port)", check="nonnegative")
    token: Optional[str] = _f(None, "demonstrator=human: per-session token; null: none on localhost, generated "
                                    "otherwise")
    rate: float = _f(25.0, "demonstrator=human: control steps per second shown to the teacher (real time: 25)",
                           check="positive")
    max_attempts: int = _f(20, "demonstrator=human: attempts per query before it is given up (skipped)",
                               check="positive")


@dataclasses.dataclass(frozen=True)
class Config:
    run: RunConfig
    env: EnvConfig
    method: MethodConfig
    demos: DemosConfig
    learner: LearnerConfig
    train: TrainConfig
    curriculum: CurriculumConfig
    early: EarlyConfig
    sac: SACSectionConfig
    ddpgfd_bc: DDPGfDBCConfig
    human: HumanConfig


SECTIONS: dict[str, type] = typing.get_type_hints(Config)  # section name -> its dataclass


def _fields(section: str) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(SECTIONS[section])}


def _hints(section: str) -> dict[str, Any]:
    return typing.get_type_hints(SECTIONS[section])


# ------------------------------------------------------------------------------------ loading
def _suggest(name: str, allowed) -> str:
    close = difflib.get_close_matches(name, list(allowed), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def read_yaml(path: pathlib.Path) -> dict:
    if not path.is_file():
        known = (sorted(str(p.relative_to(CONFIG_DIR)) for p in CONFIG_DIR.glob("**/*.yaml"))
                 if CONFIG_DIR.is_dir() else [])
        raise ConfigError(f"config file {str(path)!r} not found; configs in {CONFIG_DIR}: {', '.join(known)}")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(f"malformed YAML in {path}: {e}; fix the syntax there") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(
            f"{path}: the top level must be a mapping of sections ({', '.join(SECTIONS)}), got {type(doc).__name__}"
        )
    return doc


def merge(tree: dict, doc: dict, origin: dict, source: str) -> None:
    """Merges ``doc`` ({section: {key: value}}) into ``tree``, recording each key's source."""
    for section, body in doc.items():
        if section not in SECTIONS:
            raise ConfigError(
                f"{source}: unknown section {section!r}{_suggest(str(section), SECTIONS)}; "
                f"allowed sections: {', '.join(SECTIONS)}"
            )
        if body is None:
            continue
        if not isinstance(body, dict):
            raise ConfigError(f"{source}: section {section!r} must be a mapping of keys, got {body!r}")
        fields = _fields(section)
        for key, value in body.items():
            if key not in fields:
                raise ConfigError(
                    f"{source}: unknown key {section}.{key}{_suggest(str(key), fields)}; "
                    f"allowed keys in [{section}]: {', '.join(fields)}"
                )
            tree.setdefault(section, {})[key] = value
            origin[(section, key)] = source


def parse_override(text: str) -> tuple[str, str, Any]:
    """``"section.key=value"`` -> (section, key, yaml.safe_load(value)); the bare keys in
    ``BARE_ALIASES`` (``demonstrator=human``) stand for their ``section.key``."""
    name, eq, raw = text.partition("=")
    if eq and name.strip() in BARE_ALIASES:
        name = BARE_ALIASES[name.strip()]
    elif eq and name.strip() and "." not in name:
        raise ConfigError(
            f"override {text!r}: {name.strip()!r} is not a section.key; bare keys allowed: "
            f"{', '.join(BARE_ALIASES)}{_suggest(name.strip(), BARE_ALIASES)} (otherwise write section.key=value, "
            f"e.g. learner.utd=2)"
        )
    parts = name.strip().split(".")
    if not eq or len(parts) != 2 or not all(parts):
        raise ConfigError(f"override {text!r} must look like section.key=value (e.g. learner.utd=2)")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as e:
        raise ConfigError(f"override {text!r}: its value is not valid YAML ({e})") from None
    return parts[0], parts[1], value


# ---------------------------------------------------------------------------------- validation
def _type_name(tp) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return f"{_type_name(inner[0])} or null"
    if origin is tuple:
        return f"a list of {_type_name(args[0]).removeprefix('an ').removeprefix('a ')}s"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}[tp]


def _coerce(value: Any, tp, where: str):
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    bad = ConfigError(f"{where} must be {_type_name(tp)}, got {value!r} ({type(value).__name__})")
    if origin in (Union, types.UnionType):
        if value is None:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        try:
            return _coerce(value, inner, where)
        except ConfigError:
            raise bad from None
    if origin is tuple:
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f"{where} must be a non-empty list, e.g. [256, 256], got {value!r}")
        return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise bad
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, str):  # PyYAML reads 1e6 (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                raise bad from None
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise bad
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):  # PyYAML reads 3e-4 (no dot) as a string
            try:
                return float(value)
            except ValueError:
                pass
        raise bad
    if tp is str:
        if isinstance(value, str):
            return value
        raise bad
    raise TypeError(f"unsupported config type {tp}")


_CHECKS = {
    "positive": (lambda v: v > 0, "> 0"),
    "nonnegative": (lambda v: v >= 0, ">= 0"),
    "unit": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "unit_open": (lambda v: 0 < v <= 1, "in (0, 1]"),
}


def _check(value: Any, field: dataclasses.Field, where: str, names: Mapping[str, Sequence[str]]) -> None:
    registry = field.metadata["registry"]
    choices = tuple(names[registry]) if registry is not None else field.metadata["choices"]
    if choices is not None and value not in choices:
        raise ConfigError(
            f"{where} must be one of {', '.join(map(repr, choices))}, got {value!r}{_suggest(str(value), choices)}"
        )
    check = field.metadata["check"]
    if check is not None and value is not None:
        ok, text = _CHECKS[check]
        for v in value if isinstance(value, tuple) else (value,):
            if not ok(v):
                raise ConfigError(f"{where} must be {text}, got {value!r}")


def build(tree: dict, origin: dict, names: Mapping[str, Sequence[str]]) -> Config:
    """The ``Config`` of a merged ``tree`` (``origin``: each key's source, for the messages), every
    key typed and checked; ``names``: the allowed values of each field's ``registry``. Checks
    across keys and against the plug-ins' code are the loader's."""
    sections = {}
    for section, cls in SECTIONS.items():
        body, hints, kwargs = tree.get(section, {}), _hints(section), {}
        for key, field in _fields(section).items():
            if key not in body:
                raise ConfigError(f"missing key {section}.{key} ({field.metadata['help']}); add it to {DEFAULTS_PATH}")
            try:
                value = _coerce(body[key], hints[key], f"{section}.{key}")
                _check(value, field, f"{section}.{key}", names)
            except ConfigError as e:
                raise ConfigError(f"{e}; set in {origin[(section, key)]}") from None
            kwargs[key] = value
        sections[section] = cls(**kwargs)
    return Config(**sections)


def protocol_layer(method: str, protocol: str) -> pathlib.Path | None:
    """The file ``protocol`` merges over the defaults for ``method`` (None: the defaults stand)."""
    path = PROTOCOL_DIR / protocol / f"{method}.yaml"
    return path if path.is_file() else None


def protocol_free(method: str) -> bool:
    """Whether no protocol changes ``method``'s config (clfd): its runs are then the same under
    every protocol, and one run serves the tables of all of them."""
    return all(protocol_layer(method, p) is None for p in PROTOCOLS)


def under_other_protocols(path: pathlib.Path, method: str, protocol: str) -> list[pathlib.Path]:
    """Where a method no protocol changes (``protocol_free``) may already have run under the other
    protocols: ``path`` with each one's name in place of ``protocol``'s (``runs/reproduce/shared``
    -> ``runs/reproduce/paper``); none for a method that a protocol changes."""
    if not protocol_free(method) or protocol not in str(path):
        return []
    return [pathlib.Path(str(path).replace(protocol, other)) for other in PROTOCOLS if other != protocol]


def runs_of(overrides: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The overrides a protocol-free method's runs depend on: all but the protocol's label and the
    runs' folder, so that two records of the same runs under two protocols compare equal."""
    return tuple(o for o in overrides if not o.startswith(("method.protocol=", "run.out_dir=")))


def config_to_dict(cfg: Config) -> dict:
    """Plain nested dict (tuples as lists), the form ``save_config`` writes."""

    def plain(v):
        return list(v) if isinstance(v, tuple) else v

    return {s: {k: plain(v) for k, v in dataclasses.asdict(getattr(cfg, s)).items()} for s in SECTIONS}


def save_config(cfg: Config, path: str | pathlib.Path) -> None:
    """Writes the fully resolved config as YAML (``load_config(path)`` gives ``cfg`` back)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(config_to_dict(cfg), sort_keys=False, default_flow_style=None))


_DEFAULTS_HEADER = """\
# Every config key at its default, written from clfd_jax/schema.py (each key's type, range and help
# are there) by `python -m clfd_jax.schema --write-defaults`; tests/test_config.py checks that the
# two agree. Other files in configs/ are merged over this one and hold only what differs.
"""


class _DefaultsDumper(yaml.SafeDumper):
    """A key a line, a list on its key's line (``policy_hidden: [256, 256]``)."""


_DefaultsDumper.add_representer(
    list, lambda dumper, value: dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=True))


def defaults_yaml() -> str:
    """The text of ``configs/defaults.yaml``: every section (its docstring, then its keys at their defaults)."""
    tree = config_to_dict(Config(**{section: cls() for section, cls in SECTIONS.items()}))
    return _DEFAULTS_HEADER + "".join(
        "\n" + textwrap.fill(SECTIONS[section].__doc__, 100, initial_indent="# ", subsequent_indent="# ") + "\n"
        + yaml.dump({section: body}, Dumper=_DefaultsDumper, sort_keys=False) for section, body in tree.items())


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m clfd_jax.schema``: prints ``defaults_yaml()``; ``--write-defaults`` writes it."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m clfd_jax.schema", description="The config keys at their defaults.")
    p.add_argument("--write-defaults", action="store_true", help=f"write them to {DEFAULTS_PATH} instead of printing")
    if p.parse_args(argv).write_defaults:
        DEFAULTS_PATH.write_text(defaults_yaml())
    else:
        print(defaults_yaml(), end="")


__all__ = [
    "BARE_ALIASES", "CONFIG_DIR", "DEFAULTS_PATH", "PROTOCOLS", "PROTOCOL_DIR", "SECTIONS",
    "Config", "ConfigError", "CurriculumConfig", "DDPGfDBCConfig", "DemosConfig", "EarlyConfig", "EnvConfig",
    "HumanConfig", "LearnerConfig", "MethodConfig", "RunConfig", "SACSectionConfig", "TrainConfig",
    "build", "config_to_dict", "defaults_yaml", "merge", "parse_override", "protocol_free", "protocol_layer",
    "read_yaml", "runs_of", "save_config", "under_other_protocols",
]

if __name__ == "__main__":
    main()
