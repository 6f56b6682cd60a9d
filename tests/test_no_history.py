"""History belongs to git: no tracked file speaks of work periods, issue numbers or of how a GPU
was obtained ("session 7", "issue 8", "device call", "lent"). State the fact instead."""

from __future__ import annotations

import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
HISTORY = re.compile(r"session ?\d+|issue ?#?\d+|device call|\blent\b", re.IGNORECASE)


def tracked_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [f for f in out.decode().split("\0") if f]


def test_no_tracked_file_speaks_of_history():
    me = pathlib.Path(__file__).resolve().relative_to(ROOT).as_posix()
    hits = []
    for name in tracked_files():
        path = ROOT / name
        if name == me or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:  # binary: figures, compressed logs
            continue
        hits += [f"{name}:{i}: {line.strip()[:100]}" for i, line in enumerate(text.splitlines(), 1)
                 if HISTORY.search(line)]
    assert not hits, "history in tracked files (git keeps it; state the fact instead):\n" + "\n".join(hits)


@pytest.mark.parametrize("line", ["Session 10's GPU log", "(H100, session 7)", "issue #8", "issue 3",
                                  "one device call", "the GPU was not lent"])
def test_the_pattern_finds_history(line):
    assert HISTORY.search(line)


@pytest.mark.parametrize("line", ["the study session folder", "a per-session token", "an issue with the page",
                                  "silent", "excellent"])
def test_the_pattern_leaves_other_words(line):
    assert not HISTORY.search(line)
