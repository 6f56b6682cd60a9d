"""The messages between the teacher's page and the host (``teleop.Teleop``).

The client may send only ``control`` (three axes in [-1, 1]), ``choose`` (a start, while one is
asked for) and ``answers`` (a questionnaire form, while one is asked for): ``parse_message``
checks each one (size, JSON, type, fields, ranges) and raises ``ProtocolError`` for anything else;
``validate_answers`` checks a questionnaire's answers against its form. The page is sent the
static scene (``scene_of``) once per connection and, every control step, a frame of hand (and
cube) poses (the task kind's ``page_view``).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

MAX_MESSAGE_BYTES = 64 * 1024  # a questionnaire with long free-text answers fits
MAX_TEXT = 5000


class ProtocolError(ValueError):
    """A client message that is not allowed (its text is sent back to the client)."""


# --------------------------------------------------------------------------- message checks
def _number(x, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not lo <= x <= hi:
        raise ProtocolError(f"{where} must be a finite number in [{lo}, {hi}], got {x!r}")
    return float(x)


def parse_message(text: str) -> dict[str, Any]:
    """Validates one client message; returns it normalised or raises ``ProtocolError``."""
    if len(text) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message of {len(text)} bytes exceeds {MAX_MESSAGE_BYTES}")
    try:
        msg = json.loads(text)
    except json.JSONDecodeError as e:
        raise ProtocolError(f"not JSON ({e})") from None
    if not isinstance(msg, dict) or "type" not in msg:
        raise ProtocolError("a message must be a JSON object with a 'type'")
    kind = msg["type"]
    allowed = {"control": {"type", "axes"}, "choose": {"type", "start"}, "answers": {"type", "form", "answers"}}
    if kind not in allowed:
        raise ProtocolError(f"message type {kind!r} is not accepted; allowed: {', '.join(allowed)}")
    extra = set(msg) - allowed[kind]
    if extra:
        raise ProtocolError(f"{kind} message has unknown fields {sorted(extra)}")
    if kind == "control":
        axes = msg.get("axes")
        if not isinstance(axes, list) or len(axes) != 3:
            raise ProtocolError("control.axes must be a list of 3 numbers in [-1, 1]")
        return {"type": kind, "axes": [_number(a, f"control.axes[{i}]", -1.0, 1.0) for i, a in enumerate(axes)]}
    if kind == "choose":
        start = msg.get("start")
        if not isinstance(start, list) or not 1 <= len(start) <= 16:
            raise ProtocolError("choose.start must be a list of numbers")
        return {"type": kind, "start": [_number(a, f"choose.start[{i}]", -10.0, 10.0) for i, a in enumerate(start)]}
    form, answers = msg.get("form"), msg.get("answers")
    if not isinstance(form, str) or not isinstance(answers, dict):
        raise ProtocolError("answers needs 'form' (a string) and 'answers' (an object)")
    return {"type": kind, "form": form, "answers": answers}


def validate_answers(form: dict[str, Any], answers: dict[str, Any]) -> dict[str, Any]:
    """Checks answers against a form ``{"id", "questions": [{"id", "kind": text|scale|choice, ...}]}``."""
    questions = {q["id"]: q for q in form["questions"]}
    extra = set(answers) - set(questions)
    if extra:
        raise ProtocolError(f"answers for unknown questions {sorted(extra)}")
    out = {}
    for qid, q in questions.items():
        if qid not in answers:
            raise ProtocolError(f"question {qid!r} is not answered")
        a = answers[qid]
        if q["kind"] == "text":
            if not isinstance(a, str) or len(a) > MAX_TEXT:
                raise ProtocolError(f"{qid!r} must be text of at most {MAX_TEXT} characters")
            if q.get("required", True) and not a.strip():
                raise ProtocolError(f"{qid!r} needs an answer")
        elif q["kind"] == "scale":
            lo, hi = q["range"]
            if isinstance(a, bool) or not isinstance(a, int) or not lo <= a <= hi:
                raise ProtocolError(f"{qid!r} must be an integer in [{lo}, {hi}], got {a!r}")
        elif q["kind"] == "choice":
            if a not in q["options"]:
                raise ProtocolError(f"{qid!r} must be one of {q['options']}, got {a!r}")
        out[qid] = a
    return out


# --------------------------------------------------------------------------- scene description
def scene_of(env) -> dict[str, Any]:
    """The static scene the page draws (geometry from the task spec; ``start_parts``: where the
    cube, if any, and the hand begin in a start vector, from the task's kind)."""
    s = env.spec
    return {
        "type": "scene", "task": s.name, "start_parts": env.start_parts, "goal": list(s.goal),
        "obstacles": [{"center": list(b.center), "half": list(b.half)} for b in s.obstacles],
        "success_radius": s.success_radius, "start_area_half": s.start_area_half,
        "ee_low": list(s.ee_low), "ee_high": list(s.ee_high), "cube_half": s.cube_half, "horizon": s.horizon,
        "hand_offsets": np.asarray(env.hand_offsets).tolist(), "hand_halves": np.asarray(env.hand_halves).tolist(),
        "start_line": {"x": s.start_x, "half_width": s.start_half_width, "z": s.start_z},
        "ee_neutral": list(s.ee_neutral),
    }
