"""History belongs to git: no tracked file speaks of numbered work periods or tickets, or of how
a GPU was obtained. State the fact instead. The words are assembled from ``NUMBERED`` and
``LENDING`` below, so this file passes its own check."""

from __future__ import annotations

import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
NUMBERED = ("session", "issue")  # followed by a number: a work period, a ticket
LENDING = ("device" + " call", "le" + "nt")  # how the GPU machine was obtained (split: see the docstring)
HISTORY = re.compile("|".join([*(rf"{w} ?#?\d+" for w in NUMBERED), *(rf"\b{w}\b" for w in LENDING)]), re.IGNORECASE)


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


@pytest.mark.parametrize("line", [f"{NUMBERED[0].title()} 10's GPU log", f"(H100, {NUMBERED[0]} 7)",
                                  f"{NUMBERED[1]} #8", f"{NUMBERED[1]} 3", f"one {LENDING[0]}",
                                  f"the GPU was not {LENDING[1]}"])
def test_the_pattern_finds_history(line):
    assert HISTORY.search(line)


@pytest.mark.parametrize("line", ["the study session folder", "a per-session token", "an issue with the page",
                                  "silent", "excellent"])
def test_the_pattern_leaves_other_words(line):
    assert not HISTORY.search(line)
