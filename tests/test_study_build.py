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


def _built_whole(spec, run):
    """Run ``run``'s scenario as the study built it before draws re-parsed only their
    sections: the point's table, the run's gains only, every draw written, all parsed."""
    from manipctl.scenario import from_table, keypath
    from manipctl.studies import seeds

    point, draw, controller = spec.locate(run)
    table = spec.point_table(point)
    table["controllers"] = {k: v for k, v in table["controllers"].items() if k == controller}
    rng = seeds.generator(spec.seed, draw)
    for dist in spec.point_distributions(point):
        keypath.set(table, dist.key, dist.draw(rng, keypath.get(table, dist.key)))
    table.setdefault("control", {})["seed"] = spec.run_seed(draw)
    return from_table(table)


def test_a_draw_builds_the_scenario_the_whole_table_builds():
    spec = builders.montecarlo("paper", ["sim.horizon=0.5"], runs=6, seed=11,
                               controllers=["ftnhc-ppc", "ctc"])
    for run in range(spec.n_runs):
        drawn = spec.build(run)[0]
        whole = _built_whole(spec, run)
        assert drawn == whole and drawn.to_table() == whole.to_table()
        assert drawn.plant is not spec.build(run)[0].plant   # each draw its own plant


def test_a_draw_that_breaks_a_cross_section_rule_is_refused():
    """The point's sections are parsed once without the rules that span sections; each
    draw is validated whole (here an initial error outside the funnel)."""
    import dataclasses

    import pytest

    from manipctl.errors import ConfigError

    spec = builders.montecarlo("paper", ["sim.horizon=0.5"], runs=1, seed=0)
    table = {**spec.scenario, "montecarlo": {"vary": {
        **spec.scenario["montecarlo"]["vary"],
        "initial.q": {"dist": "normal", "mean": [3.0, 3.0], "std": 0.01}}}}
    outside = dataclasses.replace(spec, scenario=table)      # not validated: a bad draw
    with pytest.raises(ConfigError, match="funnel"):
        outside.build(0)
    assert spec.build(0)[0].initial.q != outside.point_table(0)["initial"]["q"]
