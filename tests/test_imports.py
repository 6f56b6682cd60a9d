"""No import circle in ``clfd_jax/`` or ``envs/`` (a circle means two modules that cannot be
understood, or loaded, one without the other), and the imports go one way through the layers
(``LAYERS``, lowest first). Every import counts: top level, in a function, under ``TYPE_CHECKING``."""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("clfd_jax", "envs")


def _modules() -> dict[str, pathlib.Path]:
    found = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (``from pkg import mod`` names ``pkg.mod``)."""
    modules = _modules()

    def known(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                deps |= {known(a.name) for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                for a in node.names:
                    full = f"{base}.{a.name}"
                    deps.add(full if full in modules else known(base))
        graph[name] = {d for d in deps if d is not None and d != name}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_circle():
    graph = import_graph()
    found = circles(graph)
    detail = ["; ".join(f"{m} -> {', '.join(sorted(graph[m] & set(c)))}" for m in c) for c in found]
    assert not found, "import circles:\n" + "\n".join(detail)


def test_the_check_finds_a_circle():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


# The layers, lowest first. A module may import from its own layer or a lower one, never from a
# higher one. An entry names a module, or a package with everything under it ("pkg.*"); a module's
# layer is its most specific entry. ``human/`` spans two layers: the teacher's side (the page's
# server and the query answering a run calls) sits below the drivers, its commands (free demos,
# the study, the study's statistics) drive runs and sit on top.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("envs", ("envs", "envs.*")),
    ("config schema", ("clfd_jax.config_keys", "clfd_jax.schema")),
    ("analysis", ("clfd_jax.analysis", "clfd_jax.analysis.*")),
    ("agents", ("clfd_jax.agents", "clfd_jax.agents.*")),
    ("methods", ("clfd_jax.methods", "clfd_jax.methods.*")),
    ("config loader", ("clfd_jax.config",)),
    ("core", ("clfd_jax.core", "clfd_jax.core.*")),
    ("human interface", ("clfd_jax.human", "clfd_jax.human.*")),
    ("running", ("clfd_jax.running", "clfd_jax.running.*")),
    ("commands", ("clfd_jax", "clfd_jax.compare", "clfd_jax.reproduce", "clfd_jax.claims", "clfd_jax.study",
                  "clfd_jax.study.*")),
)


def layer_of(module: str) -> int | None:
    """The index in ``LAYERS`` of the most specific entry naming ``module`` (None: no entry)."""
    best = None  # (specificity, layer)
    for i, (_, entries) in enumerate(LAYERS):
        for entry in entries:
            if entry.endswith(".*"):
                pkg = entry[:-2]
                hit = module == pkg or module.startswith(pkg + ".")
                rank = len(pkg)
            else:
                hit, rank = module == entry, len(entry) + 1
            if hit and (best is None or rank > best[0]):
                best = (rank, i)
    return None if best is None else best[1]


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Each import of a module from a higher layer, as 'importer (layer) -> imported (layer)'."""
    found = []
    for mod in sorted(graph):
        for dep in sorted(graph[mod]):
            a, b = layer_of(mod), layer_of(dep)
            if a is not None and b is not None and b > a:
                found.append(f"{mod} ({LAYERS[a][0]}) -> {dep} ({LAYERS[b][0]})")
    return found


def test_every_module_has_a_layer():
    missing = sorted(m for m in import_graph() if layer_of(m) is None)
    assert not missing, f"modules in no layer of LAYERS: {missing}"


def test_imports_go_down_the_layers():
    found = upward_imports(import_graph())
    assert not found, ("imports from a higher layer (order, lowest first: "
                       + " < ".join(name for name, _ in LAYERS) + "):\n" + "\n".join(found))


def test_the_check_finds_an_upward_import():
    graph = {"clfd_jax.methods.clfd": {"clfd_jax.core.trainer"}, "clfd_jax.core.trainer": {"clfd_jax.methods"}}
    assert upward_imports(graph) == ["clfd_jax.methods.clfd (methods) -> clfd_jax.core.trainer (core)"]
    assert layer_of("clfd_jax.study.session") > layer_of("clfd_jax.running.runner") > layer_of("clfd_jax.human.live")


# ------------------------------------------------------------------ private names stay in their module
SOURCES = ("clfd_jax", "envs", "bench", "train.py")


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _defined_privates(tree: ast.AST) -> set[str]:
    """The private names a file defines: its functions, classes and assignments at any depth
    (module level, class bodies: methods and class attributes) and the ``self._x`` it sets."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
    return {n for n in names if _private(n)}


def _own_object(value: ast.expr) -> bool:
    """``self``, ``cls`` or ``super()``: a class reading its own (or its base's) private names."""
    if isinstance(value, ast.Name):
        return value.id in ("self", "cls")
    return isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "super"


def private_reads(sources: dict[str, str]) -> list[str]:
    """``x._name`` (``x`` a module alias or an object, ``self.trainer`` too; not ``self``, ``cls``,
    ``super()``) in one file, where ``_name`` is private to another file of ``sources`` (path ->
    text) and not defined in the reading file itself: one line each, ``path:line x._name (defined in ...)``."""
    trees = {path: ast.parse(text) for path, text in sources.items()}
    owners: dict[str, set[str]] = {}
    for path, tree in trees.items():
        for name in _defined_privates(tree):
            owners.setdefault(name, set()).add(path)
    found = []
    for path, tree in trees.items():
        own = _defined_privates(tree)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and _private(node.attr) and node.attr not in own
                    and node.attr in owners and not _own_object(node.value)):
                found.append(f"{path}:{node.lineno} {ast.unparse(node.value)}.{node.attr} "
                             f"(defined in {', '.join(sorted(owners[node.attr]))})")
    return sorted(found)


def _project_sources() -> dict[str, str]:
    paths = []
    for entry in SOURCES:
        p = ROOT / entry
        paths += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    return {str(p.relative_to(ROOT)): p.read_text() for p in paths}


def test_no_module_reads_another_modules_private_name():
    """A private name is its module's to change: another module calling it (a module alias's
    ``demo_pool._demonstrator``, an object's ``trainer._iteration``) uses what has no promise."""
    assert private_reads(_project_sources()) == []


def test_the_check_finds_a_private_read():
    sources = {"a.py": "def _helper():\n    pass\n\nclass T:\n    def _step(self):\n        self._n = 1\n",
               "b.py": "import a\n\ndef f(t):\n    a._helper()\n    t._step()\n    return t._n, t._own\n\n_own = 1\n"}
    assert private_reads(sources) == ["b.py:4 a._helper (defined in a.py)", "b.py:5 t._step (defined in a.py)",
                                      "b.py:6 t._n (defined in a.py)"]
    subclass = "import a\n\nclass U(a.T):\n    def g(self):\n        return self.t._step, super()._step\n"
    assert private_reads({**sources, "c.py": subclass}) == [
        *private_reads(sources), "c.py:5 self.t._step (defined in a.py)"]
