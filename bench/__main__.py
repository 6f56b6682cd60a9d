"""The benchmark suite: ``python -m bench --list``, ``python -m bench <name> [--quick] [--out FILE] [args]``.

Every module of this package but ``common`` is a benchmark: ``main(argv) -> record`` with its
own arguments (``python -m bench <name> --help``), writing one JSON record
(``bench/common.py``). Benchmarks time compilation themselves, so the suite leaves JAX's
persistent compilation cache off (``train_run`` gives its runs a cache folder of their own).
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import pkgutil
import sys

PACKAGE = pathlib.Path(__file__).resolve().parent
NOT_BENCHMARKS = {"common", "__main__"}


def names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules([str(PACKAGE)]) if m.name not in NOT_BENCHMARKS)


def summary(name: str) -> str:
    """The first line of a benchmark's docstring (read without importing it, so without JAX)."""
    import ast

    doc = ast.get_docstring(ast.parse((PACKAGE / f"{name}.py").read_text())) or ""
    return doc.split("\n")[0]


def main(argv: list[str] | None = None) -> dict | None:
    argv = sys.argv[1:] if argv is None else list(argv)
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__.split("\n\n")[0],
                                epilog="benchmarks: " + ", ".join(names()))
    p.add_argument("--list", action="store_true", help="list the benchmarks and what each measures")
    p.add_argument("name", nargs="?", choices=names(), metavar="name")
    a = p.parse_args(argv[:1])
    if a.list or a.name is None:
        width = max(map(len, names()))
        for n in names():
            print(f"{n:<{width}}  {summary(n)}")
        return None
    return importlib.import_module(f"bench.{a.name}").main(argv[1:])


if __name__ == "__main__":
    main()
