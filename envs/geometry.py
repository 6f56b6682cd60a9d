"""Analytic geometry for obstacle detection and planar path planning.

Obstacles in these tasks are sensors, not solids: touching one ends the episode, so all we need
is an exact overlap test between the moving geometry and each axis-aligned obstacle box. Doing
it analytically (instead of as MuJoCo contacts) keeps the MJX scene small and its step cheap.
All functions are pure JAX and broadcast / vmap cleanly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def aabb_overlap(center_a, half_a, center_b, half_b, margin=0.0):
    """True where two axis-aligned boxes overlap (or come closer than ``margin``)."""
    gap = jnp.abs(center_a - center_b) - (half_a + half_b + margin)
    return jnp.all(gap < 0.0, axis=-1)


def obb_aabb_overlap(center, rot, half, box_center, box_half, margin=0.0):
    """Separating-axis test between an oriented box and an axis-aligned box.

    ``rot`` is the 3x3 rotation matrix of the oriented box (columns are its axes in world
    frame). Fifteen candidate axes: the 3 world axes, the 3 box axes and their 9 cross
    products. Boxes overlap iff no axis separates them.
    """
    world_axes = jnp.eye(3)
    box_axes = rot.T  # rows: the oriented box's axes
    cross = jnp.cross(world_axes[:, None, :], box_axes[None, :, :]).reshape(9, 3)
    axes = jnp.concatenate([world_axes, box_axes, cross], axis=0)
    norms = jnp.linalg.norm(axes, axis=-1, keepdims=True)
    valid = norms[:, 0] > 1e-6  # parallel edges give degenerate cross products
    axes = axes / jnp.maximum(norms, 1e-6)
    delta = jnp.abs(axes @ (center - box_center))
    r_obb = jnp.abs(axes @ box_axes.T) @ half
    r_aabb = jnp.abs(axes) @ box_half
    separated = valid & (delta > r_obb + r_aabb + margin)
    return ~jnp.any(separated)


def quat_to_mat(quat):
    """Rotation matrix from a MuJoCo (w, x, y, z) quaternion."""
    w, x, y, z = quat
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_euler(quat):
    """Roll, pitch, yaw (x-y-z convention, as PyBullet's getEulerFromQuaternion)."""
    w, x, y, z = quat
    roll = jnp.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return jnp.stack([roll, pitch, yaw])


def segment_hits_rect(p, q, rect_center, rect_half):
    """True where the open 2-D segment p->q passes through the interior of a rectangle.

    Slab (Liang-Barsky) clipping of the segment against the rectangle.
    """
    d = q - p
    lo = rect_center - rect_half
    hi = rect_center + rect_half
    safe_d = jnp.where(jnp.abs(d) < 1e-9, 1e-9, d)
    t1 = (lo - p) / safe_d
    t2 = (hi - p) / safe_d
    t_near = jnp.minimum(t1, t2)
    t_far = jnp.maximum(t1, t2)
    # A segment parallel to a slab is inside it for all t, or for none.
    inside_slab = (p > lo) & (p < hi)
    parallel = jnp.abs(d) < 1e-9
    t_near = jnp.where(parallel, jnp.where(inside_slab, -jnp.inf, jnp.inf), t_near)
    t_far = jnp.where(parallel, jnp.where(inside_slab, jnp.inf, -jnp.inf), t_far)
    enter = jnp.max(t_near, axis=-1)
    leave = jnp.min(t_far, axis=-1)
    return (enter < leave) & (leave > 0.0) & (enter < 1.0)


def point_in_rect(p, rect_center, rect_half):
    return jnp.all(jnp.abs(p - rect_center) < rect_half, axis=-1)


def shortest_path_next(start, goal, rect_centers, rect_halves, corner_margin, edge_margin, skip_radius):
    """First waypoint on the shortest 2-D path from ``start`` to ``goal`` around rectangles.

    Floyd-Warshall over a visibility graph of start, goal and the rectangles' corners (pushed out
    by ``corner_margin``): ~10 nodes, cheap enough to replan every control step, so the
    demonstrator is closed-loop. Edges clear every rectangle by ``edge_margin``; edges leaving
    ``start`` by a little less than its current clearance where that is smaller, so a hand that
    strayed inside the margin finds its way out without grazing. Corners within ``skip_radius``
    of ``start`` count as reached. Rectangles come grown by the moving object's half-extent.
    Returns the waypoint (2,) and whether a path exists.
    """
    n_rect = rect_centers.shape[0]
    signs = jnp.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])
    corners = (rect_centers[:, None, :] + signs[None] * (rect_halves[:, None, :] + corner_margin)).reshape(-1, 2)
    corner_ok = ~jnp.any(
        jax.vmap(lambda c: point_in_rect(c, rect_centers, rect_halves + edge_margin))(corners), axis=-1
    )
    nodes = jnp.concatenate([start[None], goal[None], corners], axis=0)
    n = nodes.shape[0]
    node_ok = jnp.concatenate([jnp.array([True, True]), corner_ok])

    def blocked(i_pts, j_pts, margins):
        hits = jax.vmap(
            lambda c, h, m: segment_hits_rect(i_pts, j_pts, c, h + m), in_axes=(0, 0, 0)
        )(rect_centers, rect_halves, margins)
        return jnp.any(hits, axis=0)

    pi = jnp.repeat(nodes[:, None, :], n, axis=1)
    pj = jnp.repeat(nodes[None, :, :], n, axis=0)
    outside = jnp.linalg.norm(jnp.maximum(jnp.abs(start - rect_centers) - rect_halves, 0.0), axis=-1)
    start_margins = jnp.clip(outside - 1e-3, 0.0, edge_margin)
    blocked_strict = blocked(pi, pj, jnp.full(n_rect, edge_margin))
    blocked_loose = blocked(pi, pj, start_margins)
    from_start = (jnp.arange(n)[:, None] == 0) | (jnp.arange(n)[None, :] == 0)
    is_blocked = jnp.where(from_start, blocked_loose, blocked_strict) if n_rect else jnp.zeros((n, n), bool)
    ok = node_ok[:, None] & node_ok[None, :] & ~is_blocked
    dist = jnp.where(ok, jnp.linalg.norm(pi - pj, axis=-1), jnp.inf)
    dist = dist.at[jnp.diag_indices(n)].set(0.0)
    nxt = jnp.broadcast_to(jnp.arange(n)[None, :], (n, n))
    for k in range(n):  # Floyd-Warshall with next-hop reconstruction; n is static and small.
        via = dist[:, k : k + 1] + dist[k : k + 1, :]
        better = via < dist
        dist = jnp.where(better, via, dist)
        nxt = jnp.where(better, nxt[:, k : k + 1], nxt)
    first = nxt[0, 1]
    second = nxt[first, 1]
    first_close = jnp.linalg.norm(nodes[first] - start) < skip_radius
    hop = jnp.where(first_close & (first != 1), second, first)
    return nodes[hop], jnp.isfinite(dist[0, 1])
