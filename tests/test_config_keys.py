"""Each config key is declared once, as a field of its section in ``clfd_jax/schema.py`` (type,
default, range, help): ``configs/defaults.yaml`` is what the schema writes, a settings class of a
learner or a method names no key of its own (it reads its section's key of its field's name), every
key it reads is the schema's, and a key is static or traced alike wherever it is read; and each
class name is used once."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import pathlib
import typing

import numpy as np
import yaml

from clfd_jax import config_keys, schema

ROOT = pathlib.Path(__file__).resolve().parents[1]
SOURCES = sorted(p for folder in ("clfd_jax", "envs", "bench") for p in (ROOT / folder).rglob("*.py"))
REWRITE = "the text (run python -m clfd_jax.schema --write-defaults)"
SETTINGS_MODULES = ("clfd_jax.agents.awac", "clfd_jax.agents.sac", "clfd_jax.agents.ddpgfd_bc",
                    "clfd_jax.methods.clfd", "clfd_jax.methods.early")


def drift(text: str) -> list[str]:
    """What a defaults file ``text`` says otherwise than the schema: each key whose value differs,
    is missing or is extra, or, when the values agree, that the text is not the one the schema writes."""
    doc, want = yaml.safe_load(text) or {}, yaml.safe_load(schema.defaults_yaml())
    keys = {(s, k) for tree in (doc, want) for s, body in tree.items() for k in (body or {})}
    found = sorted(f"{s}.{k}" for s, k in keys if doc.get(s, {}).get(k, ...) != want.get(s, {}).get(k, ...))
    return found or ([] if text == schema.defaults_yaml() else [REWRITE])


def test_defaults_yaml_is_what_the_schema_writes():
    assert drift(schema.DEFAULTS_PATH.read_text()) == []


def test_a_drifted_defaults_file_is_caught():
    text = schema.defaults_yaml()
    assert drift(text.replace("  lam: 0.3\n", "  lam: 0.4\n")) == ["learner.lam"]
    assert drift(text.replace("  utd: 1\n", "")) == ["learner.utd"]
    assert drift(text.replace("  utd: 1\n", "  utd: 1\n  gamma: 0.9\n")) == ["learner.gamma"]
    assert drift(text.replace("  lam: 0.3\n", "  lam: 0.3  # lambda\n")) == [REWRITE]


def duplicate_fields(source: str) -> list[str]:
    """``Class.name`` for each field annotated twice in one class body of ``source`` (Python keeps
    the last one silently)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ClassDef):
            names = [s.target.id for s in node.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)]
            found += [f"{node.name}.{n}" for n in sorted({n for n in names if names.count(n) > 1})]
    return found


def key_strings_in_declarations(source: str) -> list[str]:
    """The string arguments of ``config_keys.field(...)`` calls in ``source``: a key spelled out
    beside the schema's (a declared field reads the key of its own name)."""
    return [a.value for node in ast.walk(ast.parse(source)) if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute) and node.func.attr == "field"
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "config_keys"
            for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]


def test_each_key_is_declared_once_in_the_schema():
    assert duplicate_fields((ROOT / "clfd_jax" / "schema.py").read_text()) == []
    assert {p.name: key_strings_in_declarations(p.read_text()) for p in SOURCES} == {p.name: [] for p in SOURCES}


def test_a_second_declaration_is_caught():
    twice = "class LearnerConfig:\n    lam: float = 0.3\n    tau: float = 0.1\n    lam: float = 1.0\n"
    assert duplicate_fields(twice) == ["LearnerConfig.lam"]
    assert key_strings_in_declarations('x: float = config_keys.field("learner.lam", jnp.float32)') == ["learner.lam"]


def settings_classes() -> list[type]:
    """The dataclasses of the learners and methods that read config keys."""
    return [obj for name in SETTINGS_MODULES for obj in vars(importlib.import_module(name)).values()
            if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == name
            and config_keys.declared(obj)]


def _kind(tp) -> type:
    """The value type of a schema annotation (``Optional[float]`` -> float)."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return args[0] if args and typing.get_origin(tp) is not tuple else tp


def test_settings_read_schema_keys_each_static_or_traced_alike():
    classes = settings_classes()
    assert {c.__name__ for c in classes} >= {"AWACConfig", "AWACHparams", "SACConfig", "SACHparams",
                                             "DDPGfDBCAgentConfig", "DDPGfDBCHparams", "CLfDHparams", "EarlyHparams"}
    dtypes: dict[str, set] = {}
    for cls in classes:
        for key, dtype in config_keys.declared(cls).values():
            dtypes.setdefault(key, set()).add(dtype)
    schema_types = {f"{s}.{k}": _kind(tp) for s, cls in schema.SECTIONS.items()
                    for k, tp in typing.get_type_hints(cls).items()}
    assert set(dtypes) <= set(schema_types), set(dtypes) - set(schema_types)
    assert {k: v for k, v in dtypes.items() if len(v) > 1} == {}  # one way to read a key
    like = {float: np.floating, int: np.integer, bool: np.bool_}
    wrong = {k: (schema_types[k], d) for k, (d,) in dtypes.items()
             if d is not None and not np.issubdtype(d, like[schema_types[k]])}
    assert wrong == {}


def test_each_class_name_is_used_once():
    """One name per class across the package, the tasks and the benchmarks (a schema section and an
    agent's settings, or two agents' states, each under a name of its own)."""
    where: dict[str, list[str]] = {}
    for path in SOURCES:
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef):
                where.setdefault(node.name, []).append(str(path.relative_to(ROOT)))
    assert {name: files for name, files in where.items() if len(files) > 1} == {}
