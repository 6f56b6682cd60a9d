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
