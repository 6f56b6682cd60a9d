"""Each learner setting has one default, the schema's (``configs/defaults.yaml`` is written from it):
for every task x method x protocol the learner a run trains (``Method.learner()``, as the
Trainer builds it) holds exactly the values that the YAML files give, read here with
``yaml.safe_load`` in the documented merge order, not through ``clfd_jax.config``; no agent class
holds a Python default for a config key; and each learner's divergence advice names only keys it
reads. No env is built: a learner depends on the config alone."""

from __future__ import annotations

import dataclasses
import inspect
import json
import pathlib
import re

import jax.numpy as jnp
import numpy as np
import pytest
import yaml
from flax import struct

from clfd_jax import config_keys, methods
from clfd_jax.agents import LEARNERS
from clfd_jax.config import load_config, paper_setting

CONFIGS = pathlib.Path(__file__).resolve().parents[1] / "configs"
TASKS = ("reach_v0", "reach_v1", "push_v0", "push_v1")
PROTOCOLS = ("paper", "shared")
CASES = [(task, method, protocol) for task in TASKS for method in methods.REGISTRY for protocol in PROTOCOLS]
NULL = {"ddpgfd_bc.target_low": -np.inf, "ddpgfd_bc.target_high": np.inf}  # null: unbounded (configs/defaults.yaml)
# A (task, method) per learner whose run trains it (EARLY under protocol paper: SAC-v1).
LEARNER_CONFIGS = {"awac": ("reach_v0", "awac"), "sac": ("reach_v0", "early"), "ddpgfd_bc": ("reach_v0", "ddpgfd_bc")}


def _read(path: pathlib.Path) -> dict:
    return yaml.safe_load(path.read_text()) or {}


def yaml_values(task: str, method: str, protocol: str) -> dict[str, dict]:
    """configs/defaults.yaml, then configs/protocols/<protocol>/<method>.yaml if there is one, then the
    task and the method, merged key by key, with ``method.protocol`` set to ``protocol``."""
    defaults = _read(CONFIGS / "defaults.yaml")
    layer = CONFIGS / "protocols" / protocol / f"{method}.yaml"
    setting = {"env": {"task": task}, "method": {"name": method, "protocol": protocol}}
    merged: dict[str, dict] = {}
    for doc in (defaults, _read(layer) if layer.is_file() else {}, setting):
        for section, body in doc.items():
            merged.setdefault(section, {}).update(body or {})
    return merged


def learner_name(values: dict[str, dict]) -> str:
    """Which learner a run of these values trains: EARLY's ``early.learner``, DDPGfD-BC's own, else AWAC."""
    method = values["method"]["name"]
    return {"early": values["early"]["learner"], "ddpgfd_bc": "ddpgfd_bc"}.get(method, "awac")


def build(task: str, method: str, overrides=()):
    """The learner of a run of the paper's setting of ``task`` and ``method``, built as the Trainer
    builds it (``Method.learner()``)."""
    cfg = load_config(None, [*paper_setting(task, method), *overrides])
    return methods.make(cfg, None).learner()


def mismatches(learner, values: dict[str, dict]) -> tuple[dict[str, tuple], list[str]]:
    """({key: (the learner's value, the YAML's)} where they differ, every key compared), over the fields
    with a config key of the learner's static config and traced hyperparameters."""
    found, compared = {}, []
    for settings in (learner.static, learner.hparams):
        for field, (key, dtype) in config_keys.declared(type(settings)).items():
            section, name = key.split(".")
            want, got = values[section][name], getattr(settings, field)
            if dtype is None:
                same = got == (tuple(want) if isinstance(want, list) else want)
            else:
                want = NULL[key] if want is None else float(want)
                same = np.asarray(got).dtype == dtype and bool(np.asarray(got) == np.asarray(want, dtype))
            compared.append(key)
            if not same:
                found[key] = (got, want)
    return found, compared


@pytest.mark.parametrize("task, method, protocol", CASES)
def test_a_runs_learner_holds_the_yaml_values(task, method, protocol):
    values = yaml_values(task, method, protocol)
    learner = build(task, method, [f"method.protocol={protocol}"])
    name = learner_name(values)
    assert type(learner.static).__module__ == LEARNERS[name].__name__
    found, compared = mismatches(learner, values)
    assert found == {}
    assert sorted(compared) == sorted(LEARNERS[name].KEYS)  # every key the learner reads was compared


def _changed(key: str, value):
    """Another valid value for ``key`` than ``value``."""
    if key == "learner.weighting":
        return "clip" if value == "softmax" else "softmax"
    if value is None:
        return -500.0 if key.endswith("low") else 500.0
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value / 2 if value else 0.5
    return [*value, 7]


@pytest.mark.parametrize("name, key", [(n, k) for n in sorted(LEARNERS) for k in LEARNERS[n].KEYS])
def test_a_value_the_yaml_does_not_give_is_caught(name, key):
    """The check above fails on a learner built with any one of its keys changed, and names that key."""
    values = yaml_values(*LEARNER_CONFIGS[name], "paper")
    section, field = key.split(".")
    learner = build(*LEARNER_CONFIGS[name], [f"{key}={json.dumps(_changed(key, values[section][field]))}"])
    assert list(mismatches(learner, values)[0]) == [key]


def python_defaults(cls: type) -> list[str]:
    """The fields of ``cls`` with a config key and a default of their own."""
    return [f.name for f in dataclasses.fields(cls) if f.name in config_keys.declared(cls)
            and (f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING)]


def keyword_defaults(fn) -> list[str]:
    """The parameters of ``fn`` with a default, but for a dtype (not a setting)."""
    return [p.name for p in inspect.signature(fn).parameters.values() if p.default is not p.empty and p.name != "dtype"]


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_no_agent_class_has_a_default_for_a_config_key(name):
    learner = build(*LEARNER_CONFIGS[name])
    for cls in (type(learner.static), type(learner.hparams)):
        assert python_defaults(cls) == [], cls
    for constructor in (getattr(type(learner.hparams), "create", None), LEARNERS[name].init):
        assert constructor is None or keyword_defaults(constructor) == [], constructor


def test_a_python_default_is_caught():
    @struct.dataclass
    class WithDefaults:
        SECTION = "learner"
        tau: jnp.ndarray = config_keys.field(jnp.float32, default=0.005)
        scale: float = 3e-3  # a constant of the code, no config key

        @classmethod
        def create(cls, *, tau: float = 0.005, dtype=jnp.float32):
            return cls(tau=jnp.asarray(tau, dtype))

    assert python_defaults(WithDefaults) == ["tau"]
    assert keyword_defaults(WithDefaults.create) == ["tau"]


# --------------------------------------------------------------------------- divergence advice

DOTTED = re.compile(r"\b([a-z][a-z0-9_]*\.[a-z][a-z0-9_]*)\b")


def unread_keys(advice: str, name: str) -> set[str]:
    """The dotted names in ``advice`` that are not config keys learner ``name`` reads."""
    return set(DOTTED.findall(advice)) - set(LEARNERS[name].KEYS)


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_divergence_advice_names_only_keys_the_learner_reads(name):
    advice = build(*LEARNER_CONFIGS[name]).divergence_advice
    assert DOTTED.findall(advice), advice  # it names some knob
    assert unread_keys(advice, name) == set()


def test_advice_naming_another_learners_key_is_caught():
    assert unread_keys("lower learner.actor_lr or raise learner.lam", "sac") == {"learner.lam"}
    assert unread_keys("lower sac.alpha", "ddpgfd_bc") == {"sac.alpha"}
