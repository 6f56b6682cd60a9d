"""The paper's claims checked against synthetic records (no training): each verdict, the tie case,
both env-step axes, the claims the seeds or the budget cannot decide, the exact test, and the
claims and cost tables in ``reproduction.md``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps
from test_reproduce import _finished_sweep

from clfd_jax import claims, reproduce

BUDGET = 100_000
STEPS = list(range(0, BUDGET + 1, 1000))


def _rec(task, method, finals, converged_at=None, budget=BUDGET):
    """A seed sweep's record: seed i at 0 success until ``converged_at[i]`` env steps (None: never
    settles, its curve alternating 0 and its final success), then at ``finals[i]``; evaluations
    every 1,000 env steps up to ``budget``."""
    converged_at = converged_at or [20_000] * len(finals)
    steps = list(range(0, budget + 1, 1000))
    points = []
    for i, (f, c) in enumerate(zip(finals, converged_at)):
        curve = [f * (t // 1000 % 2) if c is None else (0.0 if t < c else f) for t in steps]
        points.append({"run.seed": i, "final_success": f, "best_success": f, "env_steps_curve": steps,
                       "success_curve": curve, "last_iteration": {}})
    grid = reproduce.task_grid(task, method, list(range(len(finals))), budget, [])
    return reproduce.seed_record(points, grid, {})


def _verdict(rows, claim, task):
    (row,) = [r for r in rows if r["claim"] == claim and r["task"] == task]
    return row


def test_a_level_claim_within_its_band_is_reproduced_and_one_outside_is_not():
    records = {("reach_v0", "awac"): _rec("reach_v0", "awac", [0.35, 0.45, 0.50]),  # ~40 %: mean 0.43
               ("reach_v0", "ddpgfd_bc"): _rec("reach_v0", "ddpgfd_bc", [0.0, 0.3, 0.3])}  # fails: mean 0.2 > 0.1
    rows = claims.verdicts(records)
    awac = _verdict(rows, "AWAC only achieves ~40 %", "reach_v0")
    assert awac["verdict"] == claims.REPRODUCED and awac["ours"] == "awac 0.43 ± 0.06 (n=3)"
    assert "[0.25, 0.55]" in awac["rule"]
    assert _verdict(rows, "DDPGfD-BC fails", "reach_v0")["verdict"] == claims.NOT_REPRODUCED


def test_a_claim_without_its_records_is_not_yet_run():
    rows = claims.verdicts({("push_v0", "clfd"): _rec("push_v0", "clfd", [1.0] * 3)})
    better = _verdict(rows, "clfd outperforms all baselines", "push_v0")
    assert better["verdict"] == claims.NOT_RUN and better["ours"] == "no record of awac; early; ddpgfd_bc"
    assert _verdict(rows, "clfd converges to 100 %", "push_v0")["verdict"] == claims.REPRODUCED
    assert _verdict(rows, "AWAC ~70 %", "push_v1")["verdict"] == claims.NOT_RUN


REACH_V1_CLAIMS = ("all the baselines fail", "only clfd converges to 100 %", "clfd outperforms all baselines")


def test_a_claim_the_present_records_contradict_is_not_reproduced_without_the_missing_ones():
    """ReachV1 without EARLY's sweep: AWAC at 0.22 and DDPGfD-BC converged at 1.00 already contradict
    "all the baselines fail", "only clfd converges" and "clfd outperforms all baselines"."""
    task = "reach_v1"
    records = {(task, "clfd"): _rec(task, "clfd", [1.0] * 5),
               (task, "awac"): _rec(task, "awac", [0.0, 0.2, 0.3, 0.3, 0.3], [None] * 5),
               (task, "ddpgfd_bc"): _rec(task, "ddpgfd_bc", [1.0] * 5)}
    rows = claims.verdicts(records)
    fail, only, better = (_verdict(rows, c, task) for c in REACH_V1_CLAIMS)
    assert fail["verdict"] == claims.NOT_REPRODUCED
    assert fail["reason"] == ("awac mean 0.22 outside [0.00, 0.10] at 100,000 env steps; ddpgfd_bc mean 1.00 "
                              "outside [0.00, 0.10] at 100,000 env steps; decided without early")
    assert fail["statistic"] == "awac mean 0.22, ddpgfd_bc mean 1.00" and "early" not in fail["ours"]
    assert only["verdict"] == claims.NOT_REPRODUCED
    assert only["reason"].startswith("ddpgfd_bc converges too") and only["reason"].endswith("; decided without early")
    assert better["verdict"] == claims.NOT_REPRODUCED and "not above ddpgfd_bc" in better["reason"]
    assert better["reason"].endswith("; decided without early") and "vs early" not in better["statistic"]
    assert all(r["methods"] == "clfd; awac; early; ddpgfd_bc" for r in (only, better))
    # clfd not converged at the task's full budget decides "only clfd converges" without any baseline's sweep
    records = {(task, "clfd"): _rec(task, "clfd", [0.5] * 5, [None] * 5)}
    only = _verdict(claims.verdicts(records), "only clfd converges to 100 %", task)
    assert only["verdict"] == claims.NOT_REPRODUCED
    assert only["reason"] == ("clfd not converged at ≥ 0.95 by 100,000 env steps; decided without awac, early, "
                              "ddpgfd_bc")


def test_a_claim_the_present_records_agree_with_stays_not_yet_run_until_its_last_record():
    """ReachV1 with every baseline but EARLY failing: nothing is decided without EARLY's sweep, not
    even an undecidable part (a baseline's sweep short of the budget); with it, the full-record verdicts."""
    task = "reach_v1"
    records = {(task, "clfd"): _rec(task, "clfd", [1.0] * 5),
               (task, "awac"): _rec(task, "awac", [0.0, 0.05, 0.0, 0.1, 0.0], [None] * 5),
               (task, "ddpgfd_bc"): _rec(task, "ddpgfd_bc", [0.0] * 5, [None] * 5, budget=20_000)}
    for claim in REACH_V1_CLAIMS:
        row = _verdict(claims.verdicts(records), claim, task)
        assert row["verdict"] == claims.NOT_RUN and row["reason"] == row["ours"] == "no record of early", row
    records[(task, "early")] = _rec(task, "early", [0.0] * 5, [None] * 5)
    rows = claims.verdicts(records)
    assert _verdict(rows, "all the baselines fail", task)["verdict"] == claims.REPRODUCED
    only = _verdict(rows, "only clfd converges to 100 %", task)
    assert only["verdict"] == claims.UNDECIDABLE
    assert only["reason"] == ("ddpgfd_bc not converged in a budget of 20,000 < 100,000 needed (the paper states no "
                              "step: the task's reproduction budget)")
    better = _verdict(rows, "clfd outperforms all baselines", task)
    assert better["verdict"] == claims.REPRODUCED and better["reason"] == ""
    assert better["statistic"] == ("vs awac: U = 25, p = 0.00397; vs early: U = 25, p = 0.00397; "
                                   "vs ddpgfd_bc: U = 25, p = 0.00397")

def test_clfd_outperforming_every_baseline_is_tested_per_baseline():
    task = "reach_v1"
    records = {(task, "clfd"): _rec(task, "clfd", [1.0, 0.95, 1.0, 0.9, 1.0])}
    records |= {(task, m): _rec(task, m, [0.0, 0.05, 0.0, 0.1, 0.0]) for m in claims.BASELINES}
    rows = claims.verdicts(records)
    for claim in ("only clfd converges to 100 %", "clfd outperforms all baselines", "all the baselines fail"):
        assert _verdict(rows, claim, task)["verdict"] == claims.REPRODUCED
    # one baseline as good as clfd: that comparison fails, and with it the claim
    records[(task, "early")] = _rec(task, "early", [1.0, 0.95, 1.0, 0.9, 1.0])
    row = _verdict(claims.verdicts(records), "clfd outperforms all baselines", task)
    assert row["verdict"] == claims.NOT_REPRODUCED and "vs early: U = 12.5, p = 0.659" in row["statistic"]
    assert "vs awac: U = 25, p = 0.00397" in row["statistic"]  # 1 / C(10, 5): every clfd seed above
    assert row["reason"].startswith("not above early: p = 0.659")


def test_identical_samples_tie_and_are_not_a_difference():
    """Every seed of every method at 1.0: every split gives the same U, p = 1, not reproduced
    (4 seeds a side could reach p = 1/70: the seeds do decide)."""
    task = "reach_v0"
    records = {(task, m): _rec(task, m, [1.0] * 4) for m in ("clfd", *claims.BASELINES)}
    row = _verdict(claims.verdicts(records), "clfd outperforms all baselines", task)
    assert row["verdict"] == claims.NOT_REPRODUCED
    tie = "U = 8, p = 1 (both converge: convergence medians 20,000 vs 20,000, U = 8, p = 1)"
    assert row["statistic"] == "; ".join(f"vs {m}: {tie}" for m in claims.BASELINES)


def test_outperforming_a_baseline_that_also_solves_the_task_means_converging_sooner():
    """ReachV0: EARLY converges to 100 % too; the paper's advantage there is speed."""
    task = "reach_v0"
    records = {(task, "clfd"): _rec(task, "clfd", [1.0] * 6, [20_000] * 6),
               (task, "early"): _rec(task, "early", [1.0] * 6, [70_000] * 6)}
    records |= {(task, m): _rec(task, m, [0.0] * 6) for m in ("awac", "ddpgfd_bc")}
    assert _verdict(claims.verdicts(records), "clfd outperforms all baselines", task)["verdict"] == claims.REPRODUCED
    records[(task, "early")] = _rec(task, "early", [1.0] * 6, [20_000] * 6)  # as fast: no advantage
    row = _verdict(claims.verdicts(records), "clfd outperforms all baselines", task)
    assert row["verdict"] == claims.NOT_REPRODUCED


# The paper's Section V-A numbers, 10 seeds each: (final success per seed, convergence step per seed;
# None: a curve that never settles; 40k where the paper gives no step).
def _seeds(level, spread=0.04, n=10):
    return [min(1.0, max(0.0, level + spread * ((i % 3) - 1))) for i in range(n)]


PAPER = {
    ("reach_v0", "clfd"): ([1.0] * 10, [22_000] * 10), ("reach_v0", "early"): ([1.0] * 10, [70_000] * 10),
    ("reach_v0", "awac"): (_seeds(0.40), None), ("reach_v0", "ddpgfd_bc"): ([0.0] * 10, None),
    ("reach_v1", "clfd"): ([1.0] * 10, [40_000] * 10), ("reach_v1", "early"): ([0.0] * 10, None),
    ("reach_v1", "awac"): ([0.0] * 10, None), ("reach_v1", "ddpgfd_bc"): ([0.0] * 10, None),
    ("push_v0", "clfd"): ([1.0] * 10, [40_000] * 10), ("push_v0", "early"): (_seeds(0.40), None),
    ("push_v0", "awac"): (_seeds(0.30), None), ("push_v0", "ddpgfd_bc"): (_seeds(0.05), None),
    ("push_v1", "clfd"): (_seeds(0.95), [40_000] * 10), ("push_v1", "awac"): (_seeds(0.70), None),
    ("push_v1", "early"): (_seeds(0.40), None), ("push_v1", "ddpgfd_bc"): ([0.0] * 10, None),
}


def _paper_records(swap=None, seeds=10):
    """Records of the paper's numbers (their first ``seeds`` seeds); ``swap``: a baseline that takes
    clfd's numbers on every task and gives clfd its own (the ordering reversed)."""
    records = {}
    for (task, method), (finals, conv) in PAPER.items():
        source = {swap: "clfd", "clfd": swap}.get(method, method) if swap else method
        finals, conv = PAPER[(task, source)]
        rec = _rec(task, method, finals[:seeds], conv and conv[:seeds])
        for r in rec["seeds"].values():  # clfd's training axis: its curves as they are
            r["curriculum_eval_steps_curve"] = [0] * len(r["env_steps_curve"])
        records[(task, method)] = rec
    return reproduce.with_training_axis(records)


def test_the_paper_s_own_numbers_reproduce_every_claim():
    rows = claims.verdicts(_paper_records())
    assert [r["claim"] for r in rows if r["verdict"] != claims.REPRODUCED] == []
    assert all(r["quote"] for r in rows)


def test_the_ordering_reversed_fails_the_ordering_claims():
    rows = claims.verdicts(_paper_records(swap="early"))
    failed = {(r["task"], r["claim"]) for r in rows if r["verdict"] == claims.NOT_REPRODUCED}
    for task in ("reach_v0", "reach_v1", "push_v0", "push_v1"):
        assert (task, "clfd outperforms all baselines") in failed
    assert ("reach_v0",
            "clfd converges ~68.6 % faster than EARLY (~22k vs ~70k env steps); clfd on all env steps") in failed
    assert ("reach_v1", "only clfd converges to 100 %") in failed
    # 10 seeds at 100k decide all but clfd's Push convergence (baselines' numbers, unconverged below Push's 1M)
    assert {(r["task"], r["claim"]) for r in rows if r["verdict"] == claims.UNDECIDABLE} == PUSH_CONVERGES


PUSH_CONVERGES = {("push_v0", "clfd converges to 100 %"), ("push_v1", "clfd converges to over 90 %")}


ORDERING = ("clfd outperforms all baselines", "clfd converges ~68.6 % faster than EARLY (~22k vs ~70k env steps); "
            "clfd on all env steps", "clfd converges ~68.6 % faster than EARLY (~22k vs ~70k env steps); clfd on "
            "training steps only")


@pytest.mark.parametrize("swap", [None, "early"])
def test_at_3_seeds_against_3_an_ordering_claim_is_undecidable(swap):
    """No split of 3 seeds against 3 gives p < 0.05 (the most extreme is 1 of 20): the ordering
    claims are undecidable, whichever way the data point, never "not reproduced" for want of
    significance; the level claims are still decided."""
    rows = claims.verdicts(_paper_records(swap=swap, seeds=3))
    ordering = [r for r in rows if r["claim"] in ORDERING]
    assert len(ordering) == 6
    for r in ordering:
        assert r["verdict"] == claims.UNDECIDABLE, r
        assert "3 vs 3 seeds: the smallest attainable one-sided p is 0.05, not < 0.05" in r["reason"]
    others = {(r["task"], r["claim"]) for r in rows if r["claim"] not in ORDERING
              and r["verdict"] == claims.UNDECIDABLE}
    assert others == (PUSH_CONVERGES if swap else set())
    if swap:  # the level claims of the reversed numbers fail where they did at 10 seeds
        assert _verdict(rows, "only clfd converges to 100 %", "reach_v1")["verdict"] == claims.NOT_REPRODUCED


def test_the_exact_test_handles_ties_where_the_normal_approximation_does_not():
    """The committed CPU ReachV0 sweeps under paper: clfd's final success (1.00, 0.95, 0.50) against
    EARLY's (0.00, 0.35, 0.00). scipy's asymptotic U test gives 0.038 with the tie; no split of 3
    against 3 gives less than 1/20."""
    clfd, early = [1.0, 0.949999988079071, 0.5], [0.0, 0.3499999940395355, 0.0]
    assert sps.mannwhitneyu(clfd, early, alternative="greater").pvalue == pytest.approx(0.038, abs=5e-4)
    assert claims.exact_u_test(clfd, early, "greater") == (9.0, pytest.approx(0.05))
    assert claims.smallest_p(3, 3) == pytest.approx(0.05) and claims.smallest_p(4, 4) == pytest.approx(1 / 70)
    # tied samples: the same p as scipy's permutation test of the U statistic over every split
    x, y = np.array([1.0, 1.0, 0.95, 0.5, 1.0]), np.array([1.0, 0.95, 0.95, 0.0, 0.5, 1.0])

    def u(a, b, axis):
        d = a[..., :, None] - b[..., None, :]
        return (d > 0).sum((-1, -2)) + 0.5 * (d == 0).sum((-1, -2))
    for alternative in ("greater", "less"):
        ref = sps.permutation_test((x, y), u, permutation_type="independent", alternative=alternative,
                                   n_resamples=np.inf, vectorized=True)
        assert claims.exact_u_test(x, y, alternative) == (ref.statistic, pytest.approx(ref.pvalue))


def test_a_convergence_the_budget_cannot_reach_is_undecidable():
    """EARLY converges at ~70k in the paper, so a claim on its convergence needs 80k (with the
    10k window): unconverged at 20k is undecidable, unconverged at 100k is not reproduced, and
    converged at 20k decides at any budget."""
    task, claim = "reach_v0", "clfd and EARLY converge to 100 %"
    short = {(task, "clfd"): _rec(task, "clfd", [1.0] * 3, [5_000] * 3, budget=20_000),
             (task, "early"): _rec(task, "early", [0.1, 0.3, 0.0], [None] * 3, budget=20_000)}
    row = _verdict(claims.verdicts(short), claim, task)
    assert row["verdict"] == claims.UNDECIDABLE
    assert row["reason"] == ("early not converged at ≥ 0.95 in a budget of 20,000 < 80,000 needed (EARLY's ~70k "
                             "convergence in the paper plus the 10k window)")
    full = {(task, "clfd"): _rec(task, "clfd", [1.0] * 3, [5_000] * 3),
            (task, "early"): _rec(task, "early", [0.1, 0.3, 0.0], [None] * 3)}
    assert _verdict(claims.verdicts(full), claim, task)["verdict"] == claims.NOT_REPRODUCED
    short[(task, "early")] = _rec(task, "early", [1.0] * 3, [5_000] * 3, budget=20_000)
    assert _verdict(claims.verdicts(short), claim, task)["verdict"] == claims.REPRODUCED


@pytest.mark.parametrize("budget, verdict", [(60_000, claims.UNDECIDABLE), (100_000, claims.NOT_REPRODUCED)])
def test_a_speed_comparison_with_unconverged_early_seeds_before_80k_is_undecidable(budget, verdict):
    """clfd: 3 seeds converge at 20k, 7 never; EARLY: none converges. Counting the unconverged at the
    budget, clfd is not significantly sooner; with EARLY's seeds after every clfd seed (possible only
    below the 80k EARLY needs) it would be."""
    task = "reach_v0"
    records = {(task, "clfd"): _rec(task, "clfd", [1.0] * 10, [20_000] * 3 + [None] * 7, budget=budget),
               (task, "early"): _rec(task, "early", [0.5] * 10, [None] * 10, budget=budget)}
    row = _verdict(claims.verdicts(records), ORDERING[1], task)
    assert row["verdict"] == verdict and "p = 0.105" in row["statistic"]
    if verdict == claims.UNDECIDABLE:
        assert row["reason"].startswith(f"10 of 10 early seeds not converged in a budget of {budget:,} < 80,000")


def test_only_clfd_converging_needs_every_baseline_run_to_the_task_budget():
    """ReachV1: the paper states no step, so a baseline that has not converged decides only at the
    task's reproduction budget (100k); one that converged decides at any budget."""
    task, claim = "reach_v1", "only clfd converges to 100 %"

    def records(budget, early_at=None):
        recs = {(task, "clfd"): _rec(task, "clfd", [1.0] * 5, [10_000] * 5, budget=budget)}
        recs |= {(task, m): _rec(task, m, [0.5] * 5, [None] * 5, budget=budget) for m in claims.BASELINES}
        if early_at:
            recs[(task, "early")] = _rec(task, "early", [1.0] * 5, [early_at] * 5, budget=budget)
        return recs
    row = _verdict(claims.verdicts(records(20_000)), claim, task)
    assert row["verdict"] == claims.UNDECIDABLE
    assert "awac not converged in a budget of 20,000 < 100,000" in row["reason"]
    assert _verdict(claims.verdicts(records(100_000)), claim, task)["verdict"] == claims.REPRODUCED
    row = _verdict(claims.verdicts(records(20_000, early_at=5_000)), claim, task)
    assert row["verdict"] == claims.NOT_REPRODUCED and row["reason"].startswith("early converges too")


def test_the_verdicts_of_the_committed_sweeps(tmp_path):
    """``--report-only`` on the committed sweeps: the H100 ReachV0 comparison (10 seeds, 60k) decides
    the speed claim against clfd (U = 75, p = 0.973); the CPU ones (3 seeds, 20k) cannot decide an
    ordering claim."""
    h100 = "docs/data/reproduce-shared-h100/sweeps"
    reproduce.main(["--report-only", "--protocol", "shared", "--tasks", "reach_v0,reach_v1", "--budget",
                    "reach_v0=60000",
                    "--budget", "reach_v1=100000", "--no-progress", "--out", h100, "--docs", str(tmp_path / "h100")])
    text = (tmp_path / "h100" / "reproduction.md").read_text()
    assert "1 reproduced, 6 not reproduced, 0 undecidable here, 12 not yet run, of 19" in text
    # ReachV1 has AWAC's sweep only: its convergence (0.89) already contradicts both of the "baselines fail" claims
    fail = next(line for line in text.splitlines() if line.startswith("| all the baselines fail | reach_v1 |"))
    assert "| awac mean 0.89 outside [0.00, 0.10] at 100,000 env steps; decided without early, ddpgfd_bc |" in fail
    assert "| ReachWithObstacleV0 | early | shared | 10 | 0.99 ± 0.02 | 10/10 |" in text
    speed = next(line for line in text.splitlines() if line.startswith(f"| {ORDERING[1]} |"))
    assert "medians 39,138 vs 22,724, U = 75, p = 0.973" in speed and f"| {claims.NOT_REPRODUCED} |" in speed
    cpu = "docs/data/reproduce-paper-cpu-3seeds-current/sweeps"
    reproduce.main(["--report-only", "--tasks", "reach_v0,reach_v1", "--seeds", "3", "--budget", "reach_v0=20000",
                    "--budget", "reach_v1=20000", "--no-progress", "--out", cpu, "--docs", str(tmp_path / "cpu")])
    rows = [line.split(" | ") for line in (tmp_path / "cpu" / "reproduction.md").read_text().splitlines()
            if line.startswith("| clfd outperforms all baselines | reach_v")]
    assert len(rows) == 2 and all(r[6] == claims.UNDECIDABLE for r in rows)
    assert "vs early: U = 9, p = 0.05" in rows[0][4]


def test_convergence_speed_on_both_axes_with_unconverged_seeds_at_the_budget():
    task = "reach_v0"
    clfd = _rec(task, "clfd", [1.0] * 4, [30_000, 30_000, 40_000, None])
    for r in clfd["seeds"].values():  # 20k of clfd's steps were curriculum evaluation, all before 20k
        r["curriculum_eval_steps_curve"] = [min(t, 20_000) for t in r["env_steps_curve"]]
    early = _rec(task, "early", [1.0] * 4, [20_000, 30_000, 30_000, 40_000])
    rows = claims.verdicts(reproduce.with_training_axis({(task, "clfd"): clfd, (task, "early"): early}))
    all_steps, training = [r for r in rows if r["claim"].startswith("clfd converges ~68.6 % faster")]
    # on all env steps clfd is slower (its unconverged seed counts as 100k)
    assert all_steps["verdict"] == claims.NOT_REPRODUCED and all_steps["methods"] == "clfd; early"
    assert all_steps["statistic"].startswith("medians 35,000 vs 30,000, U = 11.5, p = 0.929 (clfd 16.7% slower)")
    assert "clfd 50,000 ± 29,155 (n=4, 3 converged)" in all_steps["ours"]
    # on training steps clfd converges 20k earlier: 10k, 10k, 20k and never, against 20k-40k
    assert training["methods"] == f"{reproduce.TRAINING_AXIS}; early"
    assert training["statistic"].startswith("medians 15,000 vs 30,000, U = 4.5, p = 0.2 (clfd 50.0% faster)")
    assert training["verdict"] == claims.NOT_REPRODUCED  # 4 seeds a side with one at the budget: p > 0.05
    # a comparison whose budget counted training steps only has no clfd record on all env steps
    rows = claims.verdicts({(task, "clfd"): clfd, (task, "early"): early}, axis="training")
    all_steps, training = [r for r in rows if r["claim"].startswith("clfd converges ~68.6 % faster")]
    assert all_steps["verdict"] == claims.NOT_RUN and "--budget-axis all" in all_steps["ours"]
    assert training["methods"] == "clfd; early" and training["verdict"] == claims.NOT_REPRODUCED


def test_a_clearly_faster_clfd_is_reproduced():
    task = "reach_v0"
    records = {(task, "clfd"): _rec(task, "clfd", [1.0] * 10, [20_000] * 10),
               (task, "early"): _rec(task, "early", [1.0] * 10, [70_000] * 8 + [None] * 2)}
    row = _verdict(claims.verdicts(records), "clfd converges ~68.6 % faster than EARLY (~22k vs ~70k env steps); "
                                             "clfd on all env steps", task)
    assert row["verdict"] == claims.REPRODUCED and "(clfd 71.4% faster)" in row["statistic"]


def test_the_cost_table_rates_each_sweep_against_the_original_stack():
    rec = {**_rec("reach_v0", "awac", [1.0, 1.0]), "wall_s": 100.0, "plan": {"compile_s": 30.0, "device": "H100"}}
    table = claims.cost_table({("reach_v0", "awac"): rec})
    # 2 seeds x 100k env steps in 100 s: 2,000 env steps / s, 142.9 times the original stack's 14
    assert "| reach_v0_awac | H100 | 30 | 100 | 200,000 | 2,000 | 142.9x |" in table
    assert "| all | | 30 | 100 | 200,000 | 2,000 | 142.9x |" in table


def test_report_only_writes_the_claims_and_cost_tables(tmp_path):
    out, docs = tmp_path / "r", tmp_path / "d"
    _finished_sweep(out, "reach_v0_clfd", [1.0, 1.0])
    _finished_sweep(out, "reach_v0_early", [1.0, 1.0])
    reproduce.main(["--report-only", "--tasks", "reach_v0", "--seeds", "2", "--no-progress", "--out", str(out),
                    "--docs", str(docs)])
    text = (docs / "reproduction.md").read_text()
    assert ("| clfd and EARLY converge to 100 % | reach_v0 | clfd; early | mean curve over seeds converges (within 5 % "
            "over 10k env steps, to the end) at ≥ 0.95 |") in text
    assert "1 reproduced, 0 not reproduced, 1 undecidable here, 17 not yet run, of 19" in text
    assert text.index("| task | method |") < text.index("| claim | task |") < text.index("| sweep | device |")
    assert "| DDPGfD-BC fails | reach_v0 | ddpgfd_bc |" in text and claims.NOT_RUN in text
    assert "| reach_v0_clfd | cpu | 2 | 1 | 120,000 | 120,000 | 8,571.4x |" in text
    assert "Wall-clock per sweep" not in text  # the cost table replaces it
