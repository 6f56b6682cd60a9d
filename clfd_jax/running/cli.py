"""What the command-line tools share: their help layout, their lists of names, and how they stop."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any, Callable


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """The description as written (its example commands keep their lines) and every option's
    default, where it has one that means something (not None, False or an empty list)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default in (None, False, []) or action.default is argparse.SUPPRESS:
            return action.help or ""
        return super()._get_help_string(action)


def names(text: str, valid, what: str) -> list[str]:
    """The comma-separated names of ``text`` in order, each one of ``valid``; an unknown one stops
    the command with the list of ``what`` it may name."""
    found = [n for n in text.split(",") if n]
    bad = [n for n in found if n not in valid]
    if bad:
        raise SystemExit(f"error: unknown {bad}; {what}: {', '.join(valid)}")
    return found


def add_comparison_arguments(p: argparse.ArgumentParser, protocols, *, out_help: str, progress_help: str,
                             overrides_help: str) -> None:
    """What both comparison commands (``compare``, ``reproduce``) take: ``--protocol`` (one of
    ``protocols``), ``--out``, ``--no-progress`` and the ``section.key=value`` overrides."""
    p.add_argument("--protocol", choices=protocols, default="paper",
                   help="paper: each baseline on its own paper's learner; shared: every method on clfd's learner")
    p.add_argument("--out", default=None, help=out_help)
    p.add_argument("--no-progress", action="store_true", help=progress_help)
    p.add_argument("overrides", nargs="*", metavar="section.key=value", help=overrides_help)


def run_main(main: Callable[[], Any]) -> None:
    """Runs a command's ``main`` as the process. SIGTERM (a scheduler's preemption, ``timeout``,
    ``kill``) stops it as Ctrl-C does, so the run in progress saves its last complete iteration
    first (Python's default ends at once, and the run resumes from its last periodic checkpoint);
    a handler someone else installed is left alone. An interrupt ends the process with exit status
    130 and no traceback (the run or sweep has said what it saved and how to continue); an int
    that ``main`` returns is the exit status, anything else means 0."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        rc = main()
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(rc if isinstance(rc, int) else 0)


def _raise_interrupt(signum, frame):
    signal.signal(signum, signal.SIG_IGN)  # a second SIGTERM must not cut the checkpoint save short
    raise KeyboardInterrupt(f"stopped by signal {signal.Signals(signum).name}")
