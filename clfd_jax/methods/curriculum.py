"""The curriculum rules of the paper's Algorithm 1, as pure functions over fixed-shape arrays.

A curriculum is a start distribution around a centre state: the key position (EE for Reach,
cube for Push: the first three entries of a start vector) uniform in a disk of ``radius``
around the centre's, everything else as in the centre except what the task's kind moves with it
(``env.with_key_position``, ``env.place_hand``: for Push, the hand and the cube's height;
``sample_disk``). A query start lies on the goal-centred arc through a base-demo state
(``sample_arc``). The candidate list is a fixed-capacity table (``Candidates``) with an
``active`` mask, so that every rule here is jittable and vmappable over runs. A start-line
candidate (``ORIGIN_LINE``, the authors' code's last stage) is a segment of the task's start line
instead of a disk (``sample_line``).
``clfd_jax.methods.clfd`` strings these rules into one training iteration.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from envs.base import ObstacleEnv
from envs.sampling import rejection_sample

ORIGIN_BASE, ORIGIN_QUERY, ORIGIN_LINE = 0, 1, 2
SCORE_INACTIVE = -1
WORKSPACE_HALF = 0.25  # curriculum and query samples outside [-0.25, 0.25]^2 are rejected
ARC_HALF_ANGLE = jnp.pi / 2  # "farthest" query rule: proposals within +-90 degrees of the goal-to-state direction
# Proposals on the arc per query when curriculum.arc_samples is null. "uniform": with 64, an arc
# of which a fraction f is valid yields no start with probability (1 - f)^64 (3e-6 for f = 0.18,
# the smallest valid fraction of a non-empty arc measured over oracle base demos of ReachV0 and
# PushV0); "farthest": the prototype's 10.
ARC_SAMPLES = {"uniform": 64, "farthest": 10}
# Push hand placements of sample_disk and sample_arc (curriculum.push_hand; ``env.place_hand``).
PUSH_HANDS = ("centre", "behind", "offset")


@struct.dataclass
class Candidates:
    """The candidate curricula list C as a table of ``capacity`` slots."""

    centre: jax.Array  # [K, start_size]
    active: jax.Array  # [K] bool
    origin: jax.Array  # [K] int32: ORIGIN_BASE or ORIGIN_QUERY
    success: jax.Array  # [K] float32: last measured success rate (NaN before the first)
    score: jax.Array  # [K] int32: last reachability score (SCORE_INACTIVE when inactive)
    dropped: jax.Array  # () int32: candidates that found no free slot (raise max_candidates)
    width: jax.Array  # [K] float32: half-width (m) of an ORIGIN_LINE segment, 0 for a disk
    # [K, n_eval, start_size] evaluation starts kept for reuse (curriculum.fixed_eval_starts) and
    # [K] whether a slot's are drawn yet (a slot added, moved or widened draws new ones)
    starts: jax.Array
    has_starts: jax.Array

    @classmethod
    def create(cls, capacity: int, start_size: int, n_eval: int = 1) -> "Candidates":
        return cls(
            centre=jnp.zeros((capacity, start_size), jnp.float32),
            active=jnp.zeros((capacity,), bool),
            origin=jnp.zeros((capacity,), jnp.int32),
            success=jnp.full((capacity,), jnp.nan, jnp.float32),
            score=jnp.full((capacity,), SCORE_INACTIVE, jnp.int32),
            dropped=jnp.zeros((), jnp.int32),
            width=jnp.zeros((capacity,), jnp.float32),
            starts=jnp.zeros((capacity, n_eval, start_size), jnp.float32),
            has_starts=jnp.zeros((capacity,), bool),
        )


def add_candidate(c: Candidates, centre: jax.Array, origin: int | jax.Array,
                  when: jax.Array | bool = True) -> Candidates:
    """Puts a new active candidate in the first free slot (if ``when``); counts it as dropped
    when the table is full."""
    free = ~c.active
    slot = jnp.argmax(free)
    ok = jnp.asarray(when) & free[slot]
    one = (jnp.arange(c.active.shape[0]) == slot) & ok
    return c.replace(
        centre=jnp.where(one[:, None], centre[None].astype(c.centre.dtype), c.centre),
        active=c.active | one,
        origin=jnp.where(one, jnp.asarray(origin, jnp.int32), c.origin),
        success=jnp.where(one, jnp.nan, c.success),
        dropped=c.dropped + (jnp.asarray(when) & ~free[slot]).astype(jnp.int32),
        width=jnp.where(one, 0.0, c.width),
        has_starts=c.has_starts & ~one,
    )


def reachability_score(q: jax.Array, w: jax.Array, edge_at_w: bool = False) -> jax.Array:
    """2 if q == 0 (not yet reachable), 3 if 0 < q < w (at the edge), 1 if q >= w (mastered).
    ``edge_at_w`` (the authors' code): q == w scores 3, mastered only above w."""
    mastered = q > w if edge_at_w else q >= w
    return jnp.where(mastered, 1, jnp.where(q > 0, 3, 2)).astype(jnp.int32)


def select(key: jax.Array, score: jax.Array, active: jax.Array) -> jax.Array:
    """Index of a highest-scoring active slot, uniformly at random among ties (0 if none active)."""
    score = jnp.where(active, score, SCORE_INACTIVE)
    best = score == jnp.max(score)
    return jax.random.categorical(key, jnp.where(best, 0.0, -jnp.inf))


def advance(stage: jax.Array, delta: jax.Array, base_length: jax.Array) -> jax.Array:
    """min(stage + delta, T_b): stages never pass the start of the base demo."""
    return jnp.minimum(stage + delta, base_length)


def base_state(base_states: jax.Array, base_length: jax.Array, stage: jax.Array) -> jax.Array:
    """s_base[T_b - stage] (``base_states`` is a trajectory's ``states``, [T + 1, start_size])."""
    return base_states[jnp.clip(base_length - stage, 0, base_states.shape[0] - 1)]


def _in_workspace(start: jax.Array) -> jax.Array:
    return jnp.all(jnp.abs(start[:2]) <= WORKSPACE_HALF)


def _valid(env: ObstacleEnv, start: jax.Array) -> jax.Array:
    return env.is_valid_start(start) & _in_workspace(start)


def _place_hand(env: ObstacleEnv, start: jax.Array, push_hand: str) -> jax.Array:
    """The hand of a proposal whose key position moved (``env.with_key_position``), as the task's
    kind places it by the rule ``push_hand`` (``env.place_hand``; Reach starts have no cube: unchanged)."""
    if push_hand not in PUSH_HANDS:
        raise ValueError(f"push_hand must be one of {PUSH_HANDS}, got {push_hand!r}")
    return env.place_hand(start, push_hand, lambda s: _valid(env, s))


DISK_DRAWS = ("area", "radius")


def sample_disk(env: ObstacleEnv, key: jax.Array, centre: jax.Array, radius: jax.Array | float, n: int,
                push_hand: str = "centre", draw: str = "area") -> jax.Array:
    """``n`` valid starts of rho_0(s_0 | centre): the key position uniform over the disk's valid
    part (``draw="area"``; ``"radius"``, the authors' code: distance r ~ U(0, radius), so starts
    bunch near the centre). Push: the hand as ``push_hand`` says (``_place_hand``; ``"offset"``
    is invalid for every cube position when the centre's hand touches the cube). Where fewer than
    ``n`` of the ``8 n`` proposals are valid, valid ones repeat; where none is, every row is the
    centre (a reached state, though possibly not a valid start)."""
    if draw not in DISK_DRAWS:
        raise ValueError(f"draw must be one of {DISK_DRAWS}, got {draw!r}")

    def propose(k):
        k_r, k_a = jax.random.split(k)
        u = jax.random.uniform(k_r)
        r = radius * (jnp.sqrt(u) if draw == "area" else u)
        a = jax.random.uniform(k_a, minval=-jnp.pi, maxval=jnp.pi)
        key_xy = centre[:2] + r * jnp.array([jnp.cos(a), jnp.sin(a)])
        return _place_hand(env, env.with_key_position(centre, key_xy), push_hand)

    starts, ok = rejection_sample(key, propose, lambda s: _valid(env, s), n)
    return jnp.where(jnp.any(ok), starts, centre[None])


def sample_line(env: ObstacleEnv, key: jax.Array, centre: jax.Array, width: jax.Array, n: int) -> jax.Array:
    """``n`` starts uniform on the part of the task's start line within ``width`` of ``centre``'s
    lateral offset (the key position's y): the authors' start-line candidate."""
    half = env.spec.start_half_width
    lo, hi = jnp.maximum(centre[1] - width, -half), jnp.minimum(centre[1] + width, half)
    return jax.vmap(env.start_line)(jax.random.uniform(key, (n,), minval=lo, maxval=hi))


def sample_candidate(env: ObstacleEnv, key: jax.Array, cands: Candidates, i: jax.Array, radius: jax.Array | float,
                     n: int, push_hand: str, draw: str, lines: bool) -> jax.Array:
    """``n`` starts of candidate ``i``: its disk, or its start-line segment where it is one (only
    looked at with ``lines``, the in-place base candidate's rule)."""
    disk = sample_disk(env, key, cands.centre[i], radius, n, push_hand, draw)
    if not lines:
        return disk
    return jnp.where(cands.origin[i] == ORIGIN_LINE, sample_line(env, key, cands.centre[i], cands.width[i], n), disk)


def sample_arc(env: ObstacleEnv, key: jax.Array, reference: jax.Array, n_samples: int,
               rule: str = "uniform", push_hand: str = "centre") -> tuple[jax.Array, jax.Array]:
    """A query start of the same difficulty as ``reference``: on the goal-centred arc through
    it (radius = xy distance to the goal). Push: the hand as ``sample_disk`` places it, the
    reference's hand-cube offset turned with the cube about the goal (``"behind"``: a reference
    from a pushing-contact state would otherwise give no valid start). ``rule="uniform"``: uniform
    over the arc's valid part, the first valid of ``n_samples`` proposals uniform over the whole
    circle (the paper's distribution).
    ``"farthest"``: of ``n_samples`` proposals within +-90 degrees of the goal-to-reference
    direction, the valid one farthest from ``reference`` (the prototype's rule).

    Returns (start, ok); ok is False if no proposal was valid (then start = reference)."""
    goal = jnp.asarray(env.spec.goal[:2], jnp.float32)
    rel = reference[:2] - goal
    radius = jnp.linalg.norm(rel)
    heading = jnp.arctan2(rel[1], rel[0])
    half_angle = {"uniform": jnp.pi, "farthest": ARC_HALF_ANGLE}[rule]
    def propose(k):
        turn = jax.random.uniform(k, minval=-half_angle, maxval=half_angle)
        xy = goal + radius * jnp.array([jnp.cos(heading + turn), jnp.sin(heading + turn)])
        return _place_hand(env, env.with_key_position(reference, xy, turn), push_hand)

    if rule == "uniform":
        starts, ok = rejection_sample(key, propose, lambda s: _valid(env, s), 1, oversample=n_samples)
        return jnp.where(ok[0], starts[0], reference), ok[0]
    proposals = jax.vmap(propose)(jax.random.split(key, n_samples))
    valid = jax.vmap(lambda s: _valid(env, s))(proposals)
    dist = jnp.where(valid, jnp.linalg.norm(proposals[:, :2] - reference[:2], axis=-1), -1.0)
    best = jnp.argmax(dist)
    ok = valid[best]
    return jnp.where(ok, proposals[best], reference), ok
