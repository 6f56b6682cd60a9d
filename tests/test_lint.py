"""The repository passes ``ruff check`` with the rules in pyproject.toml (line length, unused names,
import order), so a change that breaks them fails the suite, not a reviewer's eye."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_ruff_check_passes():
    pytest.importorskip("ruff", reason="ruff is not installed (pip install -e '.[test]' installs it)")
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, f"ruff check (`ruff check --fix` sorts imports):\n{out.stdout}{out.stderr}"
