"""The paper's method (Algorithm 1): active curriculum learning from online demonstrations.

``iteration`` is one iteration k of Algorithm 1, in-graph: evaluate the active candidates
(``n_eval`` episodes each, one vmapped roll-out), score them around w and pick c*, train
``n_train`` episodes from c*'s disk, evaluate c* again (removed at >= w; a mastered base candidate
advances the stage g), and every ``query_every`` iterations (its help in ``clfd_jax/schema.py``
gives the paper's two readings of N_q) query a start on the arc through s_base[T_b - g~]. The
curriculum's rules are pure functions in ``methods.curriculum``; a demonstrator outside the graph
(a person) answers the query between iterations through ``methods.demonstrators``. Where the
authors' code differs from Algorithm 1 each rule is a ``[curriculum]`` option (all set in
``configs/variants/clfd_authors.yaml``); the choices where the paper is silent are in
docs/ARCHITECTURE.md.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
from flax import struct

from clfd_jax import config_keys
from clfd_jax.agents import awac, buffers
from clfd_jax.methods import curriculum as C
from clfd_jax.methods import demonstrators, queries
from clfd_jax.methods.base import Method
from envs import demo_pool
from envs.trajectory import Trajectory

if TYPE_CHECKING:
    from clfd_jax.schema import Config


@struct.dataclass
class CLfDHparams:
    """The traced knobs of Algorithm 1 (a sweep vmaps over them)."""

    SECTION = "curriculum"
    w: jax.Array = config_keys.field(jnp.float32)
    delta_g: jax.Array = config_keys.field(jnp.int32)
    radius: jax.Array = config_keys.field(jnp.float32)  # null in the config: the task kind's curriculum_radius
    # at most curriculum.demo_budget of the program (the static capacity)
    demo_budget: jax.Array = config_keys.field(jnp.int32)
    query_every: jax.Array = config_keys.field(jnp.int32)  # iterations between queries
    count_eval_steps: jax.Array = config_keys.field(jnp.bool_)  # evaluation roll-outs count toward the env-step budget
    # the base-demo stage g stops here (null in the config: at T_b, Algorithm 1)
    max_stage: jax.Array = config_keys.field(jnp.int32)


@struct.dataclass
class CLfDState:
    candidates: C.Candidates
    base_states: jax.Array  # [T + 1, start_size] states of the base demo
    base_length: jax.Array  # () int32 T_b
    stage: jax.Array  # () int32 g
    query_stage: jax.Array  # () int32 g~
    n_queried: jax.Array  # () int32
    iteration: jax.Array  # () int32 k
    # () int32 every candidate and post-update evaluation step so far, counted toward env_steps or
    # not (count_eval_steps): a sweep records it per evaluation point, so clfd's curves can also be
    # read on an axis of training and demo steps only, without a second sweep
    curriculum_eval_steps: jax.Array
    query_starts: jax.Array  # [N_d, start_size] queried starts in order (the query trace)
    query_env_steps: jax.Array  # [N_d] int32 env step at which each query was answered
    pool: Trajectory  # the demo pool (the simulated demonstrator's knowledge)


class CLfD(Method):
    name = "clfd"
    baseline = False
    Hparams = CLfDHparams

    def __init__(self, cfg: Config, env):
        self.cfg, self.env, self.cur = cfg, env, cfg.curriculum
        self.demonstrator = demonstrators.make(
            cfg, env, lambda pool, start: demo_pool.partial_from_closest_state(pool, start, env.time_index))

    @classmethod
    def config_keys(cls, cfg: Config) -> tuple[str, ...]:
        return ("curriculum", *demonstrators.config_keys(cfg), *awac.KEYS)

    def learner(self, cfg: Config | None = None):
        return awac.learner(self.cfg if cfg is None else cfg)

    def hparams(self, cfg: Config | None = None) -> CLfDHparams:
        cfg = self.cfg if cfg is None else cfg
        cur = cfg.curriculum
        radius = cur.radius if cur.radius is not None else self.env.curriculum_radius
        max_stage = cur.max_stage if cur.max_stage is not None else jnp.iinfo(jnp.int32).max
        return config_keys.from_config(CLfDHparams, cfg, radius=radius, max_stage=max_stage)

    def max_demos(self) -> int:
        return 1 + self.cur.demo_budget  # the base demo and every queried one

    def init(self, key: jax.Array, pool: Trajectory) -> tuple[CLfDState, Trajectory]:
        """The base demo (from a rho_0 start, or the centre of the start line: ``base_start``;
        retried with new keys, and for ``random`` a new start, if the demonstrator fails), its
        first candidate at s_base[T_b - 1], an empty query trace."""
        for attempt in range(10):
            k = jax.random.fold_in(key, attempt)
            if self.cur.base_start == "random":
                k_start, k = jax.random.split(k)
                start = self.env.sample_start(k_start)
            else:
                start = self.env.start_line(jnp.zeros(()))
            base = self.demonstrator(pool, start, k)
            # traced (``jax.eval_shape`` of a run's state, to restore a checkpoint into): every
            # attempt has the same shapes, so the first one serves
            if isinstance(base.success, jax.core.Tracer) or bool(base.success):
                break
        else:
            raise RuntimeError("the demonstrator failed the base demo 10 times; lower demos.noise")
        size = self.env.start_size
        one = jnp.ones((), jnp.int32)
        cands = C.add_candidate(C.Candidates.create(self.cur.max_candidates, size, self.cur.n_eval),
                                C.base_state(base.states, base.length, one), C.ORIGIN_BASE)
        trace_starts, trace_steps = queries.empty_trace(self.cur.demo_budget, size)
        state = CLfDState(
            candidates=cands, base_states=base.states, base_length=base.length, stage=one, query_stage=one,
            n_queried=jnp.zeros((), jnp.int32), iteration=jnp.zeros((), jnp.int32),
            curriculum_eval_steps=jnp.zeros((), jnp.int32), query_starts=trace_starts, query_env_steps=trace_steps,
            pool=pool,
        )
        return state, jax.tree.map(lambda x: x[None], base)

    def progress(self, metrics) -> dict[str, str]:
        """The base-demo stage g / T_b, the active candidates, the queries answered."""
        return {"stage": f"{int(metrics['stage'])}/{int(metrics['base_length'])}",
                "cands": str(int(metrics["candidates"])), "queries": str(int(metrics["n_queried"]))}

    def artifacts(self, state, out_dir) -> dict:
        """The query trace plot of a finished run, its curriculum trace beside its learning curve
        (from the run's ``metrics.jsonl``), and the queried starts as JSON-ready lists."""
        from clfd_jax.analysis import plots

        s = jax.device_get(state.strategy)
        plots.query_trace(self.env.spec, s.base_states, s.base_length, s.query_starts, out_dir / "query_trace.png")
        log = out_dir / "metrics.jsonl"
        rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()] if log.exists() else []
        if rows:
            plots.curriculum_trace(self.env.spec, rows, out_dir / "curriculum_trace.png", self.cur.w)
        answered = queries.as_list(s.query_starts, s.query_env_steps)
        return {"queries": query_records(answered, [r for r in rows if r.get("kind") == "train"]),
                "base_length": int(s.base_length), "final_stage": int(s.stage)}

    # ------------------------------------------------------------------ queries
    def query_start(self, s: CLfDState, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(start, ok): a start on the arc of the same difficulty as s_base[T_b - g~]."""
        cur = self.cur
        reference = C.base_state(s.base_states, s.base_length, s.query_stage)
        n = cur.arc_samples if cur.arc_samples is not None else C.ARC_SAMPLES[cur.query_rule]
        return C.sample_arc(self.env, key, reference, n, cur.query_rule, cur.push_hand)

    def answer_query(self, state, start: jax.Array, demo: Trajectory, accept: jax.Array, hp):
        """Adds ``demo`` (answering a query at ``start``) if ``accept``: to D, as a new
        candidate centred on ``start``, to the query trace; advances g~. Its steps count."""
        s: CLfDState = state.strategy
        accept = accept & demo.success
        demo_buffer = buffers.add_trajectories(state.demo_buffer, demo.replace(valid=demo.valid & accept))
        trace = queries.record(s.query_starts, s.query_env_steps, s.n_queried, start[None], accept[None],
                               state.env_steps[None])
        s = s.replace(
            candidates=C.add_candidate(s.candidates, start, C.ORIGIN_QUERY, when=accept),
            query_stage=jnp.where(accept, C.advance(s.query_stage, hp.delta_g, s.base_length), s.query_stage),
            n_queried=s.n_queried + accept.astype(jnp.int32),
            query_starts=trace[0], query_env_steps=trace[1],
        )
        steps = jnp.where(accept, demo.length, 0).astype(jnp.int32)
        return state.replace(strategy=s, demo_buffer=demo_buffer, env_steps=state.env_steps + steps)

    def answer_queries(self, steps, state, starts: jax.Array, demos: Trajectory, want: jax.Array, hp, metrics):
        """``answer_query`` for the one query [1] an iteration asks (``AsksQueries``: a person's
        answer, from the host)."""
        before = state.strategy.n_queried
        state = self.answer_query(state, starts[0], jax.tree.map(lambda x: x[0], demos), want[0], hp.method)
        s = state.strategy
        return state, {**metrics, "queried": s.n_queried > before, "n_queried": s.n_queried,
                       "query_stage": s.query_stage, "candidates": jnp.sum(s.candidates.active)}

    def wants_query(self, s: CLfDState, any_active: jax.Array, hp: CLfDHparams) -> jax.Array:
        budget = hp.demo_budget - (1 if self.cur.budget_counts_base else 0)
        return any_active & (s.iteration % hp.query_every == 0) & (s.n_queried < budget)

    # ------------------------------------------------------------------ one iteration
    def _success_rates(self, steps, learner, starts: jax.Array, key: jax.Array, active: jax.Array):
        """Stochastic-policy roll-outs from starts [K, n, d] of the ``active`` [K] candidates:
        (success rate [K], Trajectory [K*n]). The others' episodes, whose results are discarded,
        are not simulated (length 0), so the roll-out ends with the active ones' episodes."""
        k, n, d = starts.shape
        traj = steps.rollouts(learner, starts.reshape(k * n, d), key, deterministic=False, active=jnp.repeat(active, n))
        return jnp.mean(traj.success.reshape(k, n), axis=1), traj

    def _disk_starts(self, key: jax.Array, cands: C.Candidates, i: jax.Array, n: int, h: CLfDHparams) -> jax.Array:
        """``n`` starts of slot ``i``: its disk, or its start-line segment (``base_candidate=in_place``)."""
        cur = self.cur
        return C.sample_candidate(self.env, key, cands, i, h.radius, n, cur.push_hand, cur.disk_draw,
                                  cur.base_candidate == "in_place")

    def iteration(self, steps, state, hp):
        s: CLfDState = state.strategy
        key, k_disk, k_eval, k_sel, k_train, k_post, k_post_roll, k_arc, k_demo = jax.random.split(state.key, 9)
        any_active = jnp.any(s.candidates.active)
        state, cands, eval_starts, q, eval_steps = self._evaluate_candidates(steps, state.replace(key=key), hp.method,
                                                                             k_disk, k_eval)
        i = C.select(k_sel, cands.score, cands.active)
        # the curriculum trace: every slot as evaluated this iteration (origin -1: inactive)
        trace = dict(candidate_xy=cands.centre[:, :2], candidate_origin=jnp.where(cands.active, cands.origin, -1),
                     candidate_success=jnp.where(cands.active, q, jnp.nan))
        state, metrics = self._train(steps, state, hp, cands, i, any_active, eval_steps, k_train)
        state, metrics, post = self._post_update(steps, state, hp, metrics, cands, i, any_active, eval_starts,
                                                 eval_steps, k_post, k_post_roll)
        state, query = self._query(state, any_active, hp.method, k_arc, k_demo)
        s = state.strategy
        nan = jnp.float32(jnp.nan)  # no candidate was selected when the list was empty
        metrics.update(
            curriculum_active=any_active, selected=jnp.where(any_active, i, -1),
            selected_score=jnp.where(any_active, cands.score[i], C.SCORE_INACTIVE),
            selected_success=jnp.where(any_active, q[i], nan), post_success=jnp.where(any_active, post["q"], nan),
            removed=post["removed"], stage=s.stage, query_stage=s.query_stage, candidates=jnp.sum(s.candidates.active),
            n_queried=s.n_queried, eval_steps=eval_steps, post_steps=post["steps"],
            curriculum_eval_steps=s.curriculum_eval_steps, candidates_dropped=s.candidates.dropped,
            base_length=s.base_length, **trace, **query,
        )
        if self.cur.base_candidate == "in_place":
            metrics["line_width"] = jnp.max(jnp.where(s.candidates.origin == C.ORIGIN_LINE, s.candidates.width, 0.0))
        return state, metrics

    def _counted(self, n: jax.Array, h: CLfDHparams) -> jax.Array:
        """Evaluation steps toward the budget and the x-axis (``curriculum.count_eval_steps``)."""
        return jnp.where(h.count_eval_steps, n, 0)

    def _evaluate_candidates(self, steps, state, h: CLfDHparams, k_disk: jax.Array, k_eval: jax.Array):
        """Step 1-2: every active slot's success rate over ``n_eval`` starts of its disk, its steps in R,
        its reachability score. Inactive slots keep the shapes fixed; their episodes are not simulated,
        so they add nothing to R or the step count, and are masked out of the scores. Returns (state,
        candidates, their evaluation starts [K, n_eval, d], success rates [K], evaluation steps)."""
        cur, cands = self.cur, state.strategy.candidates
        K = cands.active.shape[0]
        eval_starts = jax.vmap(lambda k, i: self._disk_starts(k, cands, i, cur.n_eval, h))(
            jax.random.split(k_disk, K), jnp.arange(K))
        if cur.fixed_eval_starts:  # drawn once per slot (added, moved or widened), then reused
            eval_starts = jnp.where(cands.has_starts[:, None, None], cands.starts, eval_starts)
            cands = cands.replace(starts=eval_starts, has_starts=cands.active)
        q, traj = self._success_rates(steps, state.learner, eval_starts, k_eval, cands.active & state.live)
        rollout_buffer = buffers.add_trajectories(state.rollout_buffer, traj)  # inactive slots' episodes hold no step
        eval_steps = jnp.sum(traj.length).astype(jnp.int32)
        score = jnp.where(cands.active, C.reachability_score(q, h.w, cur.score_at_w == "edge"), C.SCORE_INACTIVE)
        cands = cands.replace(success=jnp.where(cands.active, q, cands.success), score=score)
        state = state.replace(rollout_buffer=rollout_buffer, env_steps=state.env_steps + self._counted(eval_steps, h))
        return state, cands, eval_starts, q, eval_steps

    def _train(self, steps, state, hp, cands: C.Candidates, i: jax.Array, any_active: jax.Array,
               eval_steps: jax.Array, k_train: jax.Array):
        """Step 3: ``n_train`` episodes from c*'s disk (from rho_0 when no candidate is left) and
        their updates; with ``update_on_eval``, the candidate evaluation's steps update too."""
        cur = self.cur
        k_c, k_rho = jax.random.split(k_train)
        from_curriculum = self._disk_starts(k_c, cands, i, cur.n_train, hp.method)
        from_rho0 = jax.vmap(self.env.sample_start)(jax.random.split(k_rho, cur.n_train))
        state, metrics = steps.train_on(state, jnp.where(any_active, from_curriculum, from_rho0), hp)
        if cur.update_on_eval:
            state, metrics = steps.extra_updates(state, eval_steps * self.cfg.learner.utd, hp, metrics)
        return state, metrics

    def _post_update(self, steps, state, hp, metrics, cands: C.Candidates, i: jax.Array, any_active: jax.Array,
                     eval_starts: jax.Array, eval_steps: jax.Array, k_post: jax.Array, k_roll: jax.Array):
        """Step 4: c*'s post-update evaluation (none when no candidate is left), its removal once
        mastered, the base-demo stage g and its new candidate. Returns (state, metrics, the
        evaluation's success ``q``, ``steps`` and whether c* was ``removed``)."""
        cur, h, s = self.cur, hp.method, state.strategy
        post_starts = eval_starts[i] if cur.fixed_eval_starts else self._disk_starts(k_post, cands, i, cur.n_eval, h)
        q_post, post = self._success_rates(steps, state.learner, post_starts[None], k_roll,
                                           (any_active & state.live)[None])
        q_post = q_post[0]
        post_steps = jnp.sum(post.length).astype(jnp.int32)  # 0 when no candidate was left (not simulated)
        if cur.update_on_eval:
            state, metrics = steps.extra_updates(state, post_steps * self.cfg.learner.utd, hp, metrics)
        mastered = any_active & (q_post >= h.w)
        last_stage = jnp.minimum(s.base_length, h.max_stage)
        if cur.base_candidate == "in_place":
            cands, stage, remove = self._in_place(s, cands, i, mastered, last_stage, h)
        else:
            remove = mastered
            cands = cands.replace(active=cands.active & ~((jnp.arange(cands.active.shape[0]) == i) & remove))
            advance_base = any_active & (cands.origin[i] == C.ORIGIN_BASE) & (s.stage < last_stage)
            stage = jnp.where(advance_base, C.advance(s.stage, h.delta_g, last_stage), s.stage)
            cands = C.add_candidate(cands, C.base_state(s.base_states, s.base_length, stage),
                                    C.ORIGIN_BASE, advance_base)
        s = s.replace(candidates=cands, stage=stage, iteration=s.iteration + 1,
                      curriculum_eval_steps=s.curriculum_eval_steps + eval_steps + post_steps)
        state = state.replace(strategy=s, env_steps=state.env_steps + self._counted(post_steps, h))
        return state, metrics, {"q": q_post, "steps": post_steps, "removed": remove}

    def _query(self, state, any_active: jax.Array, h: CLfDHparams, k_arc: jax.Array, k_demo: jax.Array):
        """Step 5: every ``query_every`` iterations, with budget left, a start on the arc, answered by
        an in-graph demonstrator here or reported for the host (a person). Returns (state, metrics)."""
        s: CLfDState = state.strategy
        want = self.wants_query(s, any_active, h)
        start, ok = self.query_start(s, k_arc)
        # No valid start on this arc (Push: near the base demo's end the hand still touches the
        # cube, so every start at g~ = 1 is invalid): the next query tries the next, harder
        # stage instead of asking at an impossible one forever.
        no_start = want & ~ok
        s = s.replace(query_stage=jnp.where(no_start,
                                            C.advance(s.query_stage, h.delta_g, s.base_length), s.query_stage))
        state = state.replace(strategy=s)
        metrics = {"query_without_start": no_start, "query_start": start[:3]}
        if not self.demonstrator.in_graph:  # answered on the host between iterations (clfd_jax.human.live)
            return state, {**metrics, "queried": jnp.zeros((), jnp.bool_), "human_query": want & ok,
                           "human_query_start": start}
        state = self.answer_query(state, start, self.demonstrator(s.pool, start, k_demo), want & ok, h)
        return state, {**metrics, "queried": state.strategy.n_queried > s.n_queried}

    def _in_place(self, s: CLfDState, cands: C.Candidates, i: jax.Array, mastered: jax.Array,
                  last_stage: jax.Array, h: CLfDHparams):
        """The authors' base candidate (``base_candidate=in_place``), after c*'s post-update
        evaluation: a mastered query candidate leaves; a mastered base candidate is never removed
        but moves, in place, delta_g further back along the base demo, or, at T_b, becomes the start
        line within ``line_width`` of the base start; a mastered start-line candidate widens by
        ``line_width``. Returns (candidates, stage g, removed)."""
        one = jnp.arange(cands.active.shape[0]) == i
        origin = cands.origin[i]
        remove = mastered & (origin == C.ORIGIN_QUERY)
        base = mastered & (origin == C.ORIGIN_BASE)
        move = base & (s.stage < last_stage)
        to_line = base & (s.stage >= s.base_length)  # at the base demo's start (max_stage < T_b: stays)
        widen = mastered & (origin == C.ORIGIN_LINE)
        stage = jnp.where(move, C.advance(s.stage, h.delta_g, last_stage), s.stage)
        centre = C.base_state(s.base_states, s.base_length, stage)
        width = self.cur.line_width
        redraw = one & (move | to_line | widen)
        cands = cands.replace(
            active=cands.active & ~(one & remove),
            centre=jnp.where((one & move)[:, None], centre[None], cands.centre),
            origin=jnp.where(one & to_line, C.ORIGIN_LINE, cands.origin),
            width=jnp.where(one & to_line, width, jnp.where(one & widen, cands.width + width, cands.width)),
            has_starts=cands.has_starts & ~redraw,
        )
        return cands, stage, remove


def query_records(queries: list[dict], train_rows: list[dict]) -> list[dict]:
    """The answered queries (``env_steps``: when asked, ``start``) with the base-demo stage g~
    each was asked at (``query_stage``) and its demo's length (``demo_length``), read from the
    iteration rows: a query is answered at the end of its iteration, after everything else that
    iteration counted, so its demo's steps are the row's ``env_steps`` minus the query's; g~ is
    what the row before said (it changes only when a query is answered or has no valid start)."""
    stage_before, asked = 1, []
    for row in train_rows:
        if row.get("queried"):
            asked.append((stage_before, row["env_steps"]))
        stage_before = row.get("query_stage", stage_before)
    if len(asked) != len(queries):  # (rows of another run in the file: leave the records as they are)
        return queries
    return [{**q, "query_stage": stage, "demo_length": after - q["env_steps"]}
            for q, (stage, after) in zip(queries, asked)]
