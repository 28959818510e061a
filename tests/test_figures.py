"""The figures at print quality: one colour per controller, every format written atomically
and reproducibly, bad --format/--dpi as one-line errors, labels with units that are never
clipped (7 joints included), gamma listed once, a stopped run drawn and said where it
stopped, readable key names on heat maps, and a caption for every figure."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from manipctl import controllers, figures, io, simulate, style  # noqa: E402
from manipctl.errors import ConfigError  # noqa: E402
from manipctl.scenario import load  # noqa: E402
from manipctl.studies import plots as study_plots  # noqa: E402


@pytest.fixture(scope="module")
def short_runs():
    """The letter's law and ppc-br2014 over 1 s, the latter with gains its design rule
    rejects (an inner loop too slow for the funnel: the gains shipped before issue 11),
    with which it diverges at t = 0.768 s."""
    sc = load("paper", ["sim.horizon=1.0"])
    slow = load("paper", ["sim.horizon=1.0", *(f"controllers.ppc-br2014.{k}={v}" for k, v in (
        ("k1", 2.0), ("k2", 300.0), ("rho2_0", 10.0), ("rho2_inf", 1.0), ("l2", 1.0)))])
    return [simulate(sc, "ftnhc-ppc"), simulate(slow, "ppc-br2014")]


@pytest.fixture(scope="module")
def panda_run():
    return simulate(load("panda", ["sim.horizon=0.2"]))


def legend_labels(fig) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    return [t.get_text() for lg in legends for t in lg.get_texts()]


def test_every_registered_controller_has_its_own_colour():
    names = controllers.names()
    assert set(names) <= set(style.CONTROLLER_COLOURS)       # a new law needs a colour
    assert len({style.colour(n) for n in names}) == len(names)
    assert style.REFERENCE not in {style.colour(n) for n in names}
    # any other name gets a stable colour (a hash of the name, not Python's salted hash)
    assert style.colour("my-law") == style.colour("my-law") and style.colour("my-law") in \
        style._SPARE


def test_one_colour_per_controller_across_figures(short_runs):
    want = {style.colour(r.controller) for r in short_runs}
    for fig in (figures.tracking(short_runs, [0]), figures.torques(short_runs, [1]),
                figures.z_norm(short_runs)):
        drawn = {matplotlib.colors.to_hex(line.get_color()) for ax in fig.axes
                 for line in ax.get_lines()
                 if line.get_label().split(" ")[0] in {r.controller for r in short_runs}}
        assert drawn == {matplotlib.colors.to_hex(c) for c in want}
        plt.close(fig)


@pytest.mark.parametrize("value, want", [("png", ("png",)), ("PNG, pdf ,svg", ("png", "pdf",
                                                                                "svg")),
                                         (("svg", ".pdf", "svg"), ("svg", "pdf"))])
def test_formats_are_parsed(value, want):
    assert style.formats(value) == want


@pytest.mark.parametrize("value, match", [("jpg", r"--format: 'jpg': expected a comma list"),
                                          ("png,eps", "'eps'"), ("", "nothing given")])
def test_a_bad_format_is_a_one_line_error(value, match):
    with pytest.raises(ConfigError, match=match):
        style.formats(value)


@pytest.mark.parametrize("value", [0, -72, "nan", "inf", "high"])
def test_a_bad_dpi_is_a_one_line_error(value):
    with pytest.raises(ConfigError, match=r"^--dpi: "):
        style.dpi(value)


def test_write_figure_writes_each_format_reproducibly(tmp_path):
    def draw():
        fig, ax = plt.subplots(figsize=(4.0, 2.0))
        ax.plot([0, 1], [0, 1])
        return fig

    paths = io.write_figure(tmp_path / "f", draw(), formats=("png", "pdf", "svg"), dpi=200)
    assert [p.name for p in paths] == ["f.png", "f.pdf", "f.svg"]
    magic = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}
    for p in paths:
        assert p.read_bytes().startswith(magic[p.suffix[1:]])
    from PIL import Image

    with Image.open(paths[0]) as png:
        assert png.size == (800, 400)                      # 4 x 2 in at 200 dpi
    again = io.write_figure(tmp_path / "g", draw(), formats=("pdf", "svg"))
    assert again[0].read_bytes() == paths[1].read_bytes()   # no creation date inside
    assert again[1].read_bytes() == paths[2].read_bytes()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]   # no leftovers


def test_letter_figures_in_every_format(tmp_path, short_runs):
    files = figures.letter_figures(short_runs, tmp_path, formats="png,svg", dpi=80)
    # Figs. 1-10, then the letter's law's state block eta and signal xi (fig11, fig12)
    assert len(files) == 12 and all(f.suffix == ".png" for f in files)
    assert [f.stem for f in files[10:]] == ["fig11_state_eta", "fig12_signal_xi"]
    assert all(f.with_suffix(".svg").is_file() for f in files)
    with pytest.raises(ConfigError, match="--format"):
        figures.letter_figures(short_runs, tmp_path / "never", formats="tiff")
    assert not (tmp_path / "never").exists()


def test_a_stopped_run_is_drawn_up_to_its_stop_and_says_where(short_runs):
    ok, stopped = short_runs
    assert figures.stopped_at(ok) is None
    t_stop = figures.stopped_at(stopped)
    assert t_stop == pytest.approx(stopped.t[-1]) and 0.7 < t_stop < 0.8
    fig = figures.torques(short_runs, [0])
    label = f"ppc-br2014 (stopped at {t_stop:.3g} s)"
    assert label in legend_labels(fig)
    ax = fig.axes[0]
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert line.get_xdata()[-1] == pytest.approx(t_stop)
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == 1 and crosses[0].get_xdata()[0] == pytest.approx(t_stop)
    # its last torques (~1500 N m) leave the axis, which follows the finished run, and the
    # panel says so
    lo, hi = ax.get_ylim()
    assert hi < 2 * np.abs(ok.tau[:, 0]).max() < np.abs(stopped.tau[:, 0]).max()
    assert any("ppc-br2014 leaves the axis" in t.get_text() for t in ax.texts)
    plt.close(fig)


def test_gamma_is_listed_once(short_runs):
    fig = figures.attenuation([short_runs[0]] * 4, labels=["a", "b", "c", "d"])
    labels = legend_labels(fig)
    assert sum("gamma" in lab for lab in labels) == 1 and "$\\gamma$ = 0.8" in labels
    plt.close(fig)
    # the gamma study: one gamma line per run, in its colour, and still one legend entry
    other = simulate(load("paper", ["sim.horizon=1.0", "controllers.ftnhc-ppc.gamma=0.4"]))
    fig = figures.attenuation([short_runs[0], other], labels=["gamma=0.8", "gamma=0.4"],
                              colours=style.sequence(2))
    labels = legend_labels(fig)
    assert sum("gamma" in lab.lower() for lab in labels) == 3     # two runs, one gamma entry
    levels = sorted(ln.get_ydata()[0] for ln in fig.axes[0].get_lines()
                    if ln.get_linestyle() == "--" and len(ln.get_xdata()) == 2)
    assert levels == [0.4, 0.8]
    plt.close(fig)


def test_common_performance_vector_for_every_law(short_runs):
    """A comparison's Figs. 9-10 (``common=True``) draw the common z = [w1 x1; w2 x2] of
    every run, the letter's law included, and no gamma; by default the letter's law draws
    its own z = [w1 x1; w2 xi], a different series."""
    from manipctl import metrics

    ref = short_runs[0]
    common, own = ref.l2.series["z_norm"], metrics.series(ref)["z_norm"]
    assert not np.allclose(common, own)

    def top(fig):
        line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == ref.controller)
        return float(np.max(line.get_ydata()))

    for flag, want in ((True, common), (False, own)):
        fig = figures.z_norm(short_runs, common=flag)
        assert top(fig) == pytest.approx(float(np.max(want)), rel=1e-12)
        assert ("x_2" in fig._suptitle.get_text()) == flag
        plt.close(fig)
    fig = figures.attenuation(short_runs, common=True)
    assert not any("gamma" in lab for lab in legend_labels(fig))
    plt.close(fig)


def _inside(fig, artist) -> bool:
    box = artist.get_window_extent(fig.canvas.get_renderer())
    frame = fig.bbox
    return (box.x0 >= frame.x0 - 1 and box.x1 <= frame.x1 + 1 and box.y0 >= frame.y0 - 1
            and box.y1 <= frame.y1 + 1)


def test_seven_joints_clip_no_label_and_keep_every_time_axis(panda_run):
    for draw in (figures.tracking, figures.torques, lambda r, j: figures.errors(r, j, zoom=True)):
        fig = draw([panda_run], list(range(7)))
        fig.canvas.draw()
        panels = [ax for ax in fig.axes if ax.axison]
        assert len(panels) == 7
        for ax in panels:
            label = ax.yaxis.label
            assert label.get_text().endswith(("(rad)", "(N m)")), label.get_text()
            assert _inside(fig, label)
            lo, hi = ax.get_ylim()
            for loc, tick in zip(ax.get_yticks(), ax.get_yticklabels(), strict=True):
                if lo <= loc <= hi:                        # the ticks drawn
                    assert _inside(fig, tick), tick
        # the last panel of each column (joints 7 and 6) shows its time ticks and label
        for ax in (panels[6], panels[5]):
            assert ax.xaxis.label.get_text() == "t (s)" and _inside(fig, ax.xaxis.label)
            shown = [t for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
            assert len(shown) >= 3
        # the legend sits in the eighth slot, off the data
        assert [ax.get_legend() is not None for ax in fig.axes if not ax.axison] == [True]
        plt.close(fig)


def test_text_is_readable_at_print_size(short_runs):
    """No text under 7 pt at the figure's own size (6.4-7 in wide: a page's text width)."""
    with style.style():
        figs = figures.letter_figures(short_runs)
    for fig in figs:
        assert fig.get_figwidth() <= 7.0
        for text in fig.findobj(matplotlib.text.Text):
            if text.get_text():
                assert text.get_fontsize() >= 7, (text.get_text(), text.get_fontsize())
        plt.close(fig)


def test_every_figure_has_a_caption(tmp_path, short_runs, panda_run):
    names = [f.stem for f in figures.letter_figures(short_runs, tmp_path / "a", dpi=40)]
    names += [f.stem for f in figures.letter_figures([panda_run], tmp_path / "b", dpi=40)]
    for name in names:
        text = figures.caption(name)
        assert text.endswith(".") and "{" not in text
    assert "joint 2" in figures.caption("fig04_error_q2.png")
    assert "every joint" in figures.caption("fig07_torques")
    with pytest.raises(KeyError):
        figures.caption("fig99_nothing")


@pytest.mark.parametrize("key, label", [
    ("ppf.rho_T", r"$\rho_T$: ppf.rho_T (rad)"),
    ("control.rate_hz", "controller rate: control.rate_hz (Hz)"),
    ("controllers.ftnhc-ppc.gamma", r"$\gamma$: controllers.ftnhc-ppc.gamma"),
    ("plant.actual.m2", "plant.actual.m2 (kg)"),
    ("custom.thing", "custom.thing"),
])
def test_sweep_axes_name_the_key_with_its_symbol_and_unit(key, label):
    assert study_plots.key_label(key) == label


# ---------------------------------------------------------------- ten laws, print, grey
def test_every_registered_controller_has_its_own_pattern():
    """Colour and a line pattern (dashes, marker): no two laws share a pattern, so that
    they stay apart in grey scale; a user's law gets a stable one."""
    names = controllers.names()
    assert set(names) <= set(style.CONTROLLER_PATTERNS)
    patterns = [style.pattern(n) for n in names]
    assert len(set(patterns)) == len(names)
    assert len({m for _, m in patterns}) == len(names)          # markers alone tell apart
    assert style.pattern("my-law") == style.pattern("my-law")
    assert style.pattern("my-law") in style._SPARE_PATTERNS
    # the scatter markers (Pareto, rates) are as distinct as the lines'
    assert len({style.marker_style(n)["marker"] for n in names}) == len(names)


def _ten(run, n=11):
    """``n`` copies of a run, labelled as ten laws and a user's one would be."""
    names = controllers.names()[:n - 1] + ["a-user-law-of-some-length"]
    return [run] * n, names


def test_lines_carry_their_law_pattern_in_every_figure(short_runs):
    ok = short_runs[0]
    for fig in (figures.tracking([ok], [0]), figures.errors([ok], [1]),
                figures.attenuation([ok])):
        line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "ftnhc-ppc")
        assert line.get_linestyle() == "-" and line.get_marker() in (None, "None")
        plt.close(fig)
    fig = figures.torques(short_runs, [0])
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("ppc-br"))
    assert line.get_marker() == style.pattern("ppc-br2014")[1]
    every = line.get_markevery()
    assert isinstance(every, tuple) and every[1] >= 1     # a few markers, not one a point
    plt.close(fig)


@pytest.mark.parametrize("draw", [
    lambda runs, labels: figures.errors(runs, [0], labels),
    lambda runs, labels: figures.attenuation(runs, labels, common=True),
    lambda runs, labels: figures.z_norm(runs, labels),
])
def test_eleven_laws_legend_is_outside_and_at_most_15_percent(short_runs, draw):
    runs, labels = _ten(short_runs[0])
    with style.style():
        fig = draw(runs, labels)
        fig.canvas.draw()
    (legend,) = fig.legends
    box, frame = legend.get_window_extent(), fig.bbox
    assert box.height <= 0.15 * frame.height + 1              # the 15 %
    assert box.width <= frame.width
    assert box.y1 <= min(ax.get_window_extent().y0 for ax in fig.axes)    # below the axes
    assert len(legend.get_texts()) >= 11
    plt.close(fig)


def test_highlight_draws_the_named_in_colour_the_others_grey(short_runs):
    runs, labels = _ten(short_runs[0])
    fig = figures.errors(runs, [0], labels, highlight=["ftnhc-ppc", "ctc"])
    lines = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) > 2
             and ln.get_color() != style.FUNNEL]
    grey = [ln for ln in lines if ln.get_color() == style.DIMMED]
    coloured = {ln.get_label(): ln for ln in lines if ln.get_color() != style.DIMMED}
    assert len(grey) == 9 and set(coloured) == {"ftnhc-ppc", "ctc"}
    assert all(ln.get_color() == style.colour("ftnhc-ppc") for ln in coloured.values())
    assert min(ln.get_zorder() for ln in coloured.values()) > max(ln.get_zorder()
                                                                   for ln in grey)
    assert "other laws (9, grey)" in legend_labels(fig)
    assert not {"atntsm", "ftnhc"} & set(legend_labels(fig))      # one entry for the grey
    plt.close(fig)
    with pytest.raises(ConfigError, match="--highlight"):
        style.highlight(" , ")


def test_fig10_clips_no_curve(short_runs):
    """The ratio's early transient rises far above 2.5 gamma (the old axis' top): the axis
    goes to a log scale that holds every point of every curve."""
    for common in (False, True):
        fig = figures.attenuation(short_runs, common=common)
        ax = fig.axes[0]
        lo, hi = ax.get_ylim()
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata(), float)
            y = y[np.isfinite(y) & (y > 0)]
            if y.size > 2:
                assert lo <= y.min() and y.max() <= hi, line.get_label()
        plt.close(fig)
    # a ratio that stays under 2.5 gamma keeps the linear axis from 0
    fig, ax = plt.subplots()
    figures.ratio_axis(ax, [np.array([np.nan, 0.5, 0.3])], 2.0)
    assert ax.get_yscale() == "linear" and ax.get_ylim() == (0, 2.0)
    figures.ratio_axis(ax, [np.array([14.0, 0.5, 0.3])], 2.0)
    assert ax.get_yscale() == "log" and ax.get_ylim()[1] >= 14.0
    plt.close(fig)


def test_every_state_block_and_signal_gets_a_figure(short_runs):
    ok, other = short_runs
    assert figures.law_series_names(short_runs) == [("state", "eta"), ("signal", "xi")]
    fig = figures.law_series(short_runs, "state", "eta")
    assert "adaptive gain" in fig._suptitle.get_text()
    panels = [ax for ax in fig.axes if ax.axison]
    assert len(panels) == 2
    (line,) = [ln for ln in panels[1].get_lines() if ln.get_label() == "ftnhc-ppc"]
    assert np.asarray(line.get_ydata())[-1] == pytest.approx(ok.state_blocks["eta"][-1, 1])
    assert not [ln for ln in panels[0].get_lines() if ln.get_label().startswith("ppc")]
    plt.close(fig)
    assert "xi" in figures.caption("fig12_signal_xi") and "eta" in \
        figures.caption("fig11_state_eta.png")


def test_heat_maps_over_decades_use_a_log_scale():
    grid = np.array([[1e-5, 3e-4], [2e-3, np.nan]])
    assert isinstance(study_plots.heat_norm(grid, "max_abs_error_after_Ts_p50"),
                      matplotlib.colors.LogNorm)
    linear = study_plots.heat_norm(np.array([[1.0, 2.0]]), "max_abs_error_after_Ts_p50")
    assert not isinstance(linear, matplotlib.colors.LogNorm)
    share = study_plots.heat_norm(np.array([[1.0, 100.0]]), "funnel_kept_rate")
    assert (share.vmin, share.vmax) == (0.0, 100.0)
