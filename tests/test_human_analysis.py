"""Study analysis on synthetic session folders whose numbers are known: every statistic is
recomputed here with scipy directly from those numbers."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from scipy import stats

from clfd_jax.study import analysis
from clfd_jax.study.session import TLX

N = 10  # guided demos per participant


def _session(root, pid, group, query_s, failures, tlx, pre, post, transfer, session_s):
    (root / "phase2" / "run").mkdir(parents=True)
    (root / "session.json").write_text(json.dumps({"participant": pid, "group": group, "demos_per_phase": N,
                                                   "overrides": [], "done": ["phase1", "phase2", "phase3", "phase4"]}))
    rows = [{"query": i + 1, "success": True, "human_s": float(query_s[i]), "failed_attempts": int(failures[i])}
            for i in range(N)]
    (root / "phase2" / "run" / "human_queries.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (root / "phase2" / "timing.json").write_text(json.dumps({"session_s": session_s}))
    (root / "phase2" / "questionnaire.json").write_text(json.dumps({**{f"tlx_{k}": int(v) for k, v in tlx.items()},
                                                                    "strategy": "..."}))
    (root / "results.json").write_text(json.dumps({f"phase{k}": {"final_success": v} for k, v in
                                                   ((1, pre), (3, post), (4, transfer))}))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """13 + 13 participants with known per-participant totals."""
    rng = np.random.default_rng(7)
    base = tmp_path_factory.mktemp("study")
    truth = {g: {k: [] for k, _ in analysis.METRICS} for g in ("clfd", "early")}
    folders = []
    for g, (t_mu, fail_rate, post_p) in {"clfd": (2.4, 0.5, 0.8), "early": (6.0, 1.2, 0.2)}.items():
        for i in range(13):
            query_s = rng.normal(t_mu * 6, 2.0, N).clip(1)  # seconds per query: minutes total ~ t_mu
            failures = rng.poisson(fail_rate, N)
            tlx = {k: int(rng.integers(0, 21)) for k, *_ in TLX}
            pre = float(rng.choice([0.0, 0.0, 0.05, 0.1]))
            post = float(rng.choice([0.0, 0.45, 0.9, 1.0], p=[1 - post_p, post_p / 3, post_p / 3, post_p / 3]))
            transfer = float(rng.uniform(0, 1) * (g == "clfd"))
            session_s = float(query_s.sum() + rng.uniform(30, 90))
            folder = base / f"{g}_{i:02d}"
            _session(folder, f"{g}{i:02d}", g, query_s, failures, tlx, pre, post, transfer, session_s)
            folders.append(folder)
            t = truth[g]
            t["human_time_min"].append(query_s.sum() / 60)
            t["session_time_min"].append(session_s / 60)
            t["failed_attempts"].append(failures.sum())
            for k, v in tlx.items():
                t[f"tlx_{k}"].append(v)
            t["pre_success"].append(pre)
            t["post_success"].append(post)
            t["success_increment"].append(post - pre)
            t["transfer_success"].append(transfer)
    out = base / "analysis"
    rows = analysis.analyse(folders, out)
    return truth, {r["metric"]: r for r in rows}, out, folders


def test_statistics_match_scipy_on_the_known_numbers(study):
    truth, rows, _, _ = study
    tests_seen = set()
    for key, _ in analysis.METRICS:
        a, b = np.asarray(truth["clfd"][key], float), np.asarray(truth["early"][key], float)
        r = rows[key]
        np.testing.assert_allclose([r["clfd_median"], r["early_median"]], [np.median(a), np.median(b)])
        np.testing.assert_allclose([r["clfd_q25"], r["clfd_q75"]], np.percentile(a, [25, 75]))
        np.testing.assert_allclose([r["early_q25"], r["early_q75"]], np.percentile(b, [25, 75]))
        pa = stats.shapiro(a).pvalue if np.ptp(a) > 0 else 0.0
        pb = stats.shapiro(b).pvalue if np.ptp(b) > 0 else 0.0
        np.testing.assert_allclose([r["shapiro_p_clfd"], r["shapiro_p_early"]], [pa, pb])
        if pa > 0.05 and pb > 0.05:
            want = stats.ttest_ind(a, b, equal_var=True)
            assert r["test"] == "t-test" and r["df"] == len(a) + len(b) - 2
        else:
            want = stats.mannwhitneyu(a, b, alternative="two-sided")
            assert r["test"] == "Mann-Whitney U"
        np.testing.assert_allclose([r["statistic"], r["p"]], [want.statistic, want.pvalue], rtol=1e-10)
        tests_seen.add(r["test"])
    assert tests_seen == {"t-test", "Mann-Whitney U"}  # both branches are exercised
    # the planted effects are found: clfd takes less human time, transfer only under clfd
    time = rows["human_time_min"]
    assert time["p"] < 1e-3 and time["clfd_median"] < time["early_median"]
    assert rows["transfer_success"]["test"] == "Mann-Whitney U" and rows["transfer_success"]["p"] < 1e-3


def test_outputs_table_csv_and_figures(study):
    truth, rows, out, _ = study
    with open(out / "participants.csv") as f:
        people = list(csv.DictReader(f))
    assert len(people) == 26
    clfd00 = next(p for p in people if p["participant"] == "clfd00")
    np.testing.assert_allclose(float(clfd00["human_time_min"]), truth["clfd"]["human_time_min"][0])
    with open(out / "comparison.csv") as f:
        assert [r["metric"] for r in csv.DictReader(f)] == [k for k, _ in analysis.METRICS]
    md = (out / "comparison.md").read_text()
    assert "N = 26" in md and md.count("\n| ") == len(analysis.METRICS) + 1
    for name in ("fig_teaching.png", "fig_workload.png", "fig_adaptivity_transfer.png"):
        assert (out / name).stat().st_size > 5000


def test_bad_session_folders_say_what_is_missing(study, tmp_path):
    _, _, _, folders = study
    with pytest.raises(analysis.SessionError, match="no session.json"):
        analysis.participant(tmp_path)
    bad = tmp_path / "p"
    _session(bad, "x", "clfd", np.ones(N), np.zeros(N), {k: 1 for k, *_ in TLX}, 0, 0, 0, 10)
    (bad / "results.json").unlink()
    with pytest.raises(analysis.SessionError, match="study.session train"):
        analysis.participant(bad)
    rows = (bad / "phase2" / "run" / "human_queries.jsonl").read_text().splitlines()
    (bad / "phase2" / "run" / "human_queries.jsonl").write_text("\n".join(rows[:4]))
    with pytest.raises(analysis.SessionError, match="4 successful guided demos"):
        analysis.participant(bad)
    with pytest.raises(analysis.SessionError, match="twice"):
        analysis.analyse([folders[0], folders[0]], tmp_path / "out")
    assert analysis.main([str(tmp_path), "--out", str(tmp_path / "o")]) == 1
