"""``manipctl compare`` (the comparison study, its robustness studies, the gamma study and
the report) and ``manipctl tune``.

Layer: ``manipctl.cli`` (a command module); the one importer of ``manipctl.paper``
(``compare``, ``ranking``, ``report``, ``tuning``) besides the other command modules' core
imports (``controllers``, ``output``, ``scenario``, ``io``). Used by ``cli/__init__.py`` only.
"""

from __future__ import annotations

import time
from pathlib import Path

import click
from rich import box
from rich.console import Console
from rich.table import Table

from .. import controllers, io, style
from ..errors import ConfigError
from ..metrics import worst_joint
from ..output import default_directory, prepare_output, write_timeseries
from ..paper.compare import GAMMAS, check_conditions
from ..paper.ranking import layer_of, ranked, status_text
from ..scenario import load
from .options import (
    controller_names,
    controller_option,
    figure_options,
    figure_settings,
    input_paths,
    law_option,
    load_laws,
    out_option,
    overwrite_option,
    scenario_argument,
    set_option,
)
from .progress import compile_status, progress
from .tables import console, fmt, say

#: what the commands say about their progress goes to stderr (tune's stdout is TOML)
err_console = Console(stderr=True, highlight=False)


def _selection(values, laws) -> list[str]:
    """-c names if given, else every built-in controller and the laws of --law."""
    names = controller_names(values)
    if names:
        return names
    return [c.name for c in controllers.BUILTIN] + [c.name for c in laws]


def _floats(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"{option}: expected comma-separated numbers (got {text!r})") from None
    if not values or any(not v > 0 for v in values):
        raise ConfigError(f"{option}: every value must be > 0 (got {text!r})")
    return values


def _at_least(value, low: int, option: str) -> None:
    if value is not None and value < low:
        raise ConfigError(f"{option}: must be >= {low} (got {value})")


def pareto_table(study) -> Table:
    """One row per controller, layer by layer of the Pareto front; worst joint. Narrow
    enough for 80 columns: the report has every column."""
    def worst(m, key):
        return worst_joint(m.get(key), missing="none")

    rob = study.robustness
    layers = layer_of(study.entries)
    table = Table(title=f"{study.scenario.name}, {study.model} plant (L: Pareto layer)",
                  box=box.SIMPLE_HEAD, padding=(0, 0), show_edge=False)
    # a unit under each header (two lines: the table stays within 80 columns)
    for col, unit in (("L", ""), ("controller", ""), ("status", "(at s)"),
                      ("|x1|>T_s", "(rad)"), ("peak", "(N m)"), ("omega", "(rad/s)"),
                      ("1 kHz", "(at s)"), ("MC", "(kept)")):
        table.add_column(f"{col}\n{unit}" if unit else col,
                         justify="left" if col in ("controller", "status", "1 kHz")
                         else "right")
    for e in ranked(study.entries):
        m = e.document()
        sampled = (rob.sampled if rob else {}).get(e.label)
        mc = (rob.montecarlo if rob else {}).get(e.label)
        table.add_row(fmt(layers[e.label]), e.label, _short(m),
                      fmt(worst(m, "max_abs_error_after_Ts"), 3),
                      fmt(worst(m, "max_abs_torque"), 3), fmt(m.get("omega_max"), 3),
                      _short(sampled) if sampled else "-",
                      f"{mc['kept']}/{mc['simulated']}" if mc and mc["simulated"] else "-")
    return table


def _short(m: dict) -> str:
    """The status in a few characters: ok, left 0.3573, stopped 3.315, diverged 0.7683."""
    return status_text(m, short=True).removesuffix(" s")


class _Count:
    """One count over several studies run one after another (the robustness studies, the
    laws' tuning grids): ``study(what, done, total)`` is their progress callback and the
    count shown is the sum over those seen so far; ``run(label)`` names the comparison's own
    run going on meanwhile (in another thread). The note says both."""

    def __init__(self, shown):
        self.shown, self.counts = shown, {}
        self.what = self.label = ""

    def study(self, what: str, done: int, total: int) -> None:
        self.counts[what] = (done, total)
        self.what = what if done < total else ""
        self.shown.update(sum(d for d, _ in self.counts.values()),
                          sum(t for _, t in self.counts.values()))
        self._note()

    def run(self, label: str) -> None:
        self.label = label
        self._note()

    def _note(self) -> None:
        self.shown.note("; ".join(x for x in (self.what, self.label and f"running {self.label}")
                                  if x))


@click.command("compare")
@scenario_argument
@controller_option
@law_option
@out_option()
@set_option
@click.option("--gammas", default=",".join(f"{g:g}" for g in GAMMAS), show_default=True,
              help="Gammas of the ftnhc-ppc study (Figs. 9-10).")
@click.option("--no-gamma", is_flag=True, help="Skip the gamma study.")
@click.option("--models", default=None, metavar="M1,M2",
              help="Plant models to run, e.g. printed,lagrange (default: the scenario's).")
@click.option("--draws", type=int, default=None, metavar="N",
              help="Monte Carlo draws of the scenario's [montecarlo] for the funnel-kept "
                   "column (default 100; 0 skips them).")
@click.option("--no-robustness", is_flag=True,
              help="Skip the robustness studies (sampling, Monte Carlo, a-priori settings, "
                   "40 s horizon): the claims that need them say 'not checked'.")
@click.option("--jobs", type=int, default=None,
              help="Worker processes of the robustness studies (default: every core).")
@click.option("--no-figures", is_flag=True, help="Skip figures (and images in the report).")
@click.option("--timeseries", is_flag=True,
              help="Also write timeseries.npz: every controller's run under its label "
                   "(read it with manipctl.load_run(folder, label) or arm --controller).")
@click.option("--check-convergence", is_flag=True,
              help="Also rerun every controller at dt/2 and report how much results move.")
@click.option("--highlight", default=None, metavar="NAME[,NAME...]",
              help="Draw these controllers in colour over the others in light grey "
                   "(Figs. 1-10 and the law's own figures).")
@click.option("--tuning", "tuning_file", type=click.Path(dir_okay=False), default=None,
              help="Add the tuning section (each law's front, hypervolume, best-so-far "
                   "curve) from a `manipctl tune --out` file.")
@figure_options
@overwrite_option
def compare_command(scenario, names, laws, out, overrides, gammas, no_gamma, models, draws,
                    no_robustness, jobs, no_figures, timeseries, check_convergence, highlight,
                    tuning_file, formats, dpi, overwrite):
    """Run the controllers on the identical SCENARIO (default: every built-in one and the
    laws of --law), their robustness studies and the gamma study, and write metrics.json,
    the overlaid figures and report.md / report.html."""
    from ..paper import fronts, report
    from ..paper.compare import run_study, write_study

    start = time.perf_counter()
    tuned = fronts.read(tuning_file) if tuning_file else None
    _at_least(draws, 0, "--draws")
    _at_least(jobs, 1, "--jobs")
    formats, dpi = figure_settings(formats, dpi, embed=True)
    loaded = load_laws(laws)
    names = _selection(names, loaded)
    marked = style.highlight(highlight)
    if unknown := [m for m in marked if m not in names]:
        raise ConfigError(f"--highlight: {', '.join(unknown)} not among the controllers "
                          f"compared ({', '.join(names)})")
    gamma_list = [] if no_gamma else _floats(gammas, "--gammas")
    base = load(scenario, overrides)
    model_list = [m.strip() for m in models.split(",")] if models else [base.plant.model]
    twice = sorted({m for m in model_list if model_list.count(m) > 1})
    if twice:                           # one folder per model: a second would overwrite it
        raise ConfigError(f"--models: {', '.join(twice)} given twice")
    scenarios = [base if m == base.plant.model else
                 load(scenario, [*overrides, f'plant.model="{m}"']) for m in model_list]
    for sc in scenarios:
        check_conditions(sc, names)
    directory = prepare_output(out, default_directory(base.name + "-compare"),
                               overwrite=overwrite,
                               inputs=input_paths(scenario, base, loaded))
    studies = []
    for sc in scenarios:
        with progress(None, f"[{sc.plant.model}] compare") as shown:
            count = _Count(shown)
            studies.append(run_study(sc, names, gamma_list, check_convergence=check_convergence,
                                     progress=count.run, draws=draws,
                                     robust=not no_robustness, jobs=jobs,
                                     study_progress=count.study,
                                     on_compile=compile_status))
    single = len(studies) == 1
    with io.staged_directory(directory, overwrite=overwrite) as stage:
        paths, prefixes = {}, {}
        for s in studies:
            sub = stage if single else stage / s.model
            paths[s.model] = write_study(sub, s, figures=not no_figures, formats=formats,
                                         dpi=dpi, highlight=marked)
            if timeseries:
                ran = [e for e in s.entries if e.result is not None]
                write_timeseries(sub, [e.result for e in ran], [e.label for e in ran])
            prefixes[s.model] = "" if single else f"{s.model}/"
        if not single:
            io.write_json(stage / "metrics.json",
                          {"models": {s.model: s.document() for s in studies}})
        report.write(stage, studies, paths, prefixes, tuned, figures=not no_figures)
    for s in studies:
        console.print(pareto_table(s))
        if s.robustness and s.robustness.montecarlo_engine:
            say(f"MC column ({s.model}): {s.robustness.montecarlo_engine}")
    console.print(f"wrote {directory} (report.md, report.html) in "
                  f"{time.perf_counter() - start:.1f} s")


def _comment(text: str) -> str:
    return "\n".join(f"# {line}" for line in text.splitlines())


@click.command("tune")
@scenario_argument
@controller_option
@law_option
@set_option
@click.option("--budget", type=int, default=None,
              help="Evaluations per law, the same for every law (default 300).")
@click.option("--seed", type=int, default=0, show_default=True,
              help="The seed of every law's sampler (with the law's name).")
@click.option("--objective", default=None,
              help="What each trial minimizes: metric names, comma-separated (one: TPE on a "
                   "third of the budget; several: NSGA-II's front on a third; then CMA-ES on "
                   "the first under the cap), "
                   "or FILE.py:function of the metrics dict. Default: "
                   "max_abs_error_after_Ts,max_abs_torque (each law's trade-off front).")
@click.option("--write", "write_path", type=click.Path(dir_okay=False), default=None,
              help="Update the [controllers.<name>] sections of this scenario file in place "
                   "(comments, links and mode kept; the letter's law keeps its printed gains).")
@click.option("--out", "out", type=click.Path(dir_okay=False), default=None,
              help="Write every trial, the fronts and the choice as JSON (atomically).")
@click.option("--fronts", "fronts_path", type=click.Path(dir_okay=False), default=None,
              help="Write the fronts, hypervolumes, best-so-far curves and tuned points only "
                   "(no trials; what compare --tuning reads) as JSON (atomically).")
@click.option("--jobs", type=int, default=None,
              help="Laws tuned side by side (default: every core; the result does not "
                   "depend on it).")
@click.option("--batch/--no-batch", default=None,
              help="Run each batch of trials as lanes of the lock-step batch engine (one "
                   "engine per law, compiled once), or one run at a time. Default: the "
                   "batch engine where it repays its compilation (said in one line; a "
                   "resumed --store keeps its own).")
@click.option("--store", "store_dir", type=click.Path(file_okay=False), default=None,
              help="Keep every trial in the study store DIR/results.sqlite as it is told "
                   "(manipctl.load_study reads it); the same command with the same DIR "
                   "resumes, running only the trials not stored.")
def tune_command(scenario, names, laws, overrides, budget, seed, objective, write_path, out,
                 fronts_path, jobs, batch, store_dir):
    """Tune the laws' gains on SCENARIO by optimization (Optuna): every law, the letter's
    included, searched over its own declared space with the same budget, under the
    funnel, the torque cap, no chattering and the law's own conditions (see
    manipctl.paper.tuning). Print the tuned gains as scenario sections (TOML on stdout,
    progress on stderr). Default: every controller, the laws of --law included."""
    from ..paper import fronts, trials, tuning

    budget = tuning.BUDGET if budget is None else budget
    tuning.check_budget(budget, seed)
    _at_least(jobs, 1, "--jobs")
    goal = tuning.parse_objective(objective)
    load_laws(laws)
    sc = load(scenario, overrides)
    chosen = controller_names(names) or controllers.names()
    check_conditions(sc, chosen)
    if write_path:
        io.check_editable(Path(write_path))       # before any tuning
    for option, path in (("--out", out), ("--fronts", fronts_path)):
        if path and Path(path).parent and not Path(path).parent.is_dir():
            raise ConfigError(f"{option} {path}: no such directory {Path(path).parent}")
    lanes, line = _tune_batch(sc, chosen, budget, batch, store_dir, seed, goal)
    spec = trials.spec_of(sc, chosen, budget, seed, goal.text, lanes)
    store = trials.TrialStore(store_dir, spec) if store_dir else None
    try:
        stored = store.stored() if store else {}
        err_console.print(f"objective: {goal.text}; budget {budget} evaluations per law, "
                          f"seed {seed}; {line}"
                          + (f"; resuming {store_dir} ({sum(map(len, stored.values()))} "
                             f"trials stored)" if store and store.resumed else ""))
        start = time.perf_counter()
        with progress(None, "tune") as shown:
            tuned = tuning.tune(sc, chosen, budget=budget, seed=seed, objective=goal,
                                jobs=jobs, progress=_Count(shown).study,
                                on_compile=compile_status, lanes=lanes, stored=stored,
                                record=store.record if store else None)
        # a resumed store: the search's own time, not the resume's
        seconds = store.finish() if store else time.perf_counter() - start
    finally:
        if store:
            store.close()
    _print_tuned(sc, tuned, goal, budget, seed, seconds, line, write_path)
    doc = fronts.document(sc, tuned, goal, budget, seed, seconds, lanes)
    if out:
        io.write_json(Path(out), doc)
    if fronts_path:
        io.write_json(Path(fronts_path), fronts.compact(doc))


def _tune_batch(sc, names, budget, batch, store_dir, seed, goal) -> tuple:
    """(the batch engine's width or None, the line that says so): --batch/--no-batch, a
    resumed store's own choice, else ``tuning.batching``."""
    from ..paper import trials, tuning

    if store_dir and batch is None and (Path(store_dir) / "results.sqlite").is_file():
        lanes = trials.stored_lanes(store_dir)
        return lanes, _batch_line(lanes, "the store's own")
    if batch is not None:
        return (tuning.LANES if batch else None), _batch_line(
            tuning.LANES if batch else None, "--batch" if batch else "--no-batch")
    return tuning.batching(sc, names, budget)


def _batch_line(lanes, why: str) -> str:
    from ..paper import tuning

    return (f"lock-step batches of {tuning.BATCH} trials ({why})" if lanes
            else f"one run at a time ({why})")


def _print_tuned(sc, tuned, goal, budget, seed, seconds, line, write_path) -> None:
    """The tuned gains as scenario sections on stdout (--write: into the file)."""
    from ..paper import tuning

    cap = tuned[0].cap if tuned else []
    head = [f"manipctl tune: scenario {sc.name} ({sc.plant.model} plant), "
            f"{budget} evaluations per law, seed {seed}, {seconds:.0f} s; {line}",
            f"objective: {goal.text}",
            "constraints: the law's conditions, the funnel kept, no chattering, peak "
            f"|tau_i| <= the cap {fmt(cap)} N m (ftnhc-ppc's, printed gains)"]
    sections, lines = {}, [_comment("\n".join(head)), ""]
    for t in tuned:
        if not t.trials:
            lines += [f"# {t.controller}: keeps its gains ({t.origin})", ""]
            continue
        section = tuning.toml_section(t.controller, t.gains, t.origin)
        if t.controller == tuning.REFERENCE:
            # the letter's law keeps its printed gains in the scenario; its tuned gains are
            # reported beside them
            lines += [_comment(section.rstrip("\n")), ""]
            continue
        sections[t.controller] = section
        lines.append(section)
    click.echo("\n".join(lines).rstrip("\n"))
    if write_path:
        path = Path(write_path)
        io.edit_text(path, tuning.update_sections(path.read_text(), sections))
        err_console.print(f"updated {path}")


COMMANDS = (compare_command, tune_command)
