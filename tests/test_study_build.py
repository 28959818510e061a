"""What a study's run costs before its loop, made once and shared where it is the same for
every run (the grid, a grid point's table and distributions, the gains' type hints), each
caller still getting its own copy to write."""

import numpy as np

from manipctl.simulation import time_grid
from manipctl.studies import builders


def test_a_grid_made_once_is_each_callers_own_copy():
    a = time_grid(1.0, 1e-3, [0.25, 0.5])
    b = time_grid(1.0, 1e-3, [0.25, 0.5])
    assert np.array_equal(a, b) and a is not b and a.flags.writeable
    a[:] = -1.0                                    # a caller that writes into its grid
    assert np.array_equal(time_grid(1.0, 1e-3, [0.25, 0.5]), b)
    assert b[0] == 0.0 and b[-1] == 1.0 and np.isin([0.25, 0.5], b).all()
    assert time_grid(1.0, 1e-3, [0.3]).size != b.size or not np.array_equal(
        time_grid(1.0, 1e-3, [0.3]), b)


def test_a_points_table_is_a_fresh_copy_and_its_draws_replay():
    spec = builders.montecarlo("paper", ["sim.horizon=0.5"], runs=3, seed=5)
    table = spec.point_table(0)
    table["sim"]["horizon"] = 99.0                 # a caller that writes into its table
    assert spec.point_table(0)["sim"]["horizon"] == 0.5
    first, again = spec.build(2), spec.build(2)
    assert first[1] == again[1] and first[2] == again[2]
    assert first[0].sim.horizon == 0.5
    assert spec.build(1)[1] != first[1]            # another draw, other values
