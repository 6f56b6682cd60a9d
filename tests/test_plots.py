"""The learning-curve figures draw what the tables say."""

import matplotlib.pyplot as plt
import numpy as np

from clfd_jax.analysis import plots


def test_mean_curve_stops_where_the_first_seed_ends():
    # two seeds on one grid; the second ended after three points (NaN past its end, as
    # report.per_seed_curves resamples it). Past that the mean over "2 seeds" would be the first's alone.
    grid = np.arange(5.0)
    per_seed = np.array([[0.0, 0.2, 0.4, 1.0, 1.0],
                         [0.0, 0.0, 0.2, np.nan, np.nan]])
    fig, ax = plt.subplots()
    plots._draw_curves(ax, {"clfd": (grid, per_seed)})
    line = ax.get_lines()[0]
    y = np.asarray(line.get_ydata(), float)
    np.testing.assert_allclose(y[:3], [0.0, 0.1, 0.3])
    assert np.isnan(y[3:]).all()
    assert line.get_label() == "clfd (2 seeds)"
    plt.close(fig)


def test_training_axis_takes_away_the_curriculum_evaluation_steps_counted_by_each_evaluation():
    evals = [{"env_steps": 0}, {"env_steps": 3000}, {"env_steps": 7000}]
    iterations = [{"env_steps": 3000, "curriculum_eval_steps": 1200},
                  {"env_steps": 7000, "curriculum_eval_steps": 4000}]
    np.testing.assert_allclose(plots._training_axis(evals, iterations), [0, 1800, 3000])


def test_curriculum_trace_draws_a_run_and_its_cli_refuses_a_folder_without_metrics(tmp_path):
    import pytest

    import envs
    from clfd_jax.running import trace

    spec = envs.spec("PushWithObstacleV0")
    nan = float("nan")

    def it(k, q):
        return {"kind": "train", "env_steps": 1000 * k, "curriculum_eval_steps": 600 * k, "stage": min(1 + 10 * k, 41),
                "query_stage": 1, "base_length": 41, "candidates": 2, "queried": k == 2, "removed": k == 1,
                "candidate_xy": [[0.08, 0.0], [-0.1, 0.1]], "candidate_origin": [0, -1], "candidate_success": [q, nan]}

    rows = [{"kind": "eval", "env_steps": 0, "success_rate": 0.0}, it(1, 0.4),
            {"kind": "eval", "env_steps": 1000, "success_rate": 0.1},
            it(2, 0.8), {"kind": "eval", "env_steps": 2000, "success_rate": 0.3}]
    path = tmp_path / "trace.png"
    plots.curriculum_trace(spec, rows, path, 0.7)
    assert path.stat().st_size > 10_000
    with pytest.raises(SystemExit):
        trace.main([str(tmp_path)])
