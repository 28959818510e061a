"""``manipctl study sampling|montecarlo|sweep`` and ``manipctl replay``.

Layer: ``manipctl.cli`` (a command module); imports ``studies``, ``batch`` and ``output``
below. Used by ``cli/__init__.py`` only.
"""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager

import click

from ..errors import ConfigError
from .options import (
    law_option,
    load_laws,
    out_option,
    overwrite_option,
    print_format,
    print_format_option,
    scenario_argument,
    set_option,
)
from .progress import compile_status, progress
from .tables import Column, fmt, say, show

study_out_option = out_option("Study folder (default studies/<scenario>-<kind>-<timestamp>/).")
controller_option = click.option("--controller", "-c", "controllers", multiple=True,
                                 metavar="NAME[,NAME...]",
                                 help="Controller(s) to run (repeatable, or a comma list).")


def execution_options(f):
    f = law_option(f)
    f = click.option("--jobs", "-j", type=int, default=None,
                     help="Local worker processes (default: every core; 1 = serial).")(f)
    f = click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
                     help="Run on this Dask distributed scheduler instead.")(f)
    f = click.option("--resume", is_flag=True,
                     help="Continue the interrupted study in --out (same arguments), or "
                          "start it there.")(f)
    f = overwrite_option(f)
    f = click.option("--chunk", type=int, default=None, help="Runs per task (default: auto).")(f)
    f = click.option("--record-every", type=int, default=20, show_default=True,
                     help="Record (and compute metrics) every N steps.")(f)
    f = click.option("--no-figures", is_flag=True, help="Skip the figures.")(f)
    f = print_format_option(f)
    return f


batch_option = click.option(
    "--batch", type=int, default=None, metavar="N",
    help="Advance N runs together in the lock-step batch engine (vectorized, 8 runs per "
         "instruction; compiled once per law and width, N rounded up to a multiple of 8; "
         "about 5x the per-run kernel per core on the paper scenario, see docs/gpu.md); "
         "--batch 1: one run at a time. Default: batches of 32 where the study is large "
         "enough to repay compiling the batch engine (said in one line).")


def with_batch(spec, batch, jobs, resumed: bool = False):
    """(``spec`` set to run in lock-step batches of ``batch`` runs (1: one by one; None: the
    batch engine where it wins, ``batch_choice``; a resumed study keeps its own), the line
    that says what was chosen and why, or None), after checking that the batches of every
    worker fit in memory (one line naming --batch and what fits, before anything is
    written). The command prints the line once the study has run, so that bad input stays
    one line."""
    import dataclasses

    from ..simulation import batch as _batch
    from ..studies import executor

    workers = jobs or executor.default_jobs()
    line = None
    if resumed and batch is None:
        return spec, line
    if batch is not None:
        lanes = _batch.check_lanes(batch)
        if lanes == 1:
            return dataclasses.replace(spec, batch=0), line
    scenario, _, _ = spec.build(0)
    if batch is None:
        # every grid point's engine (a sampling study's continuous and sampled points run
        # on two), its runs batched together across the points
        points = [spec.build(p * spec.per_point)[0] for p in range(len(spec.points))]
        lanes, line = _batch.batch_choice(points, spec.controllers, max(spec.draws, 1),
                                          workers)
        if lanes is None:
            return dataclasses.replace(spec, batch=0), line
    # only lanes that exist: a 200-run study with --batch 100000 is a batch of 200
    lanes = min(lanes, max(spec.n_runs, 1))
    per_lane = _batch.lane_bytes(scenario, spec.controllers[0], spec.record_every)
    _batch.check_fits(_batch.width_for(lanes), per_lane, workers, given=batch)
    return dataclasses.replace(spec, batch=lanes), line


device_option = click.option(
    "--device", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True,
    help="cuda: every run a CUDA thread on the GPU (the gpu extra; see docs/gpu.md).")


def with_device(spec, device, batch, jobs, scheduler, chunk):
    """(``spec``, jobs, chunk) for ``--device``: unchanged for the CPU; for cuda the runs as
    CUDA threads in one process (launches of up to ``simulation.cuda.DEFAULT_LAUNCH`` runs),
    after checking, before anything is written, that the gpu extra, a CUDA driver and a GPU
    are there and that every law can run on it (each a one-line error)."""
    import dataclasses

    if device != "cuda":
        return spec, jobs, chunk
    from ..simulation import cuda, inputs_for

    for option, given in (("--batch", batch), ("--scheduler", scheduler)):
        if given is not None:
            raise ConfigError(f"{option}: not with --device cuda (every run is a thread of "
                              f"the GPU, in this process)")
    if jobs not in (None, 1):
        raise ConfigError(f"--jobs {jobs}: --device cuda runs in one process (the GPU's "
                          f"threads are its workers)")
    cuda.check_available()
    scenario, _, _ = spec.build(0)
    for law in spec.controllers:
        line = cuda.refusal(scenario, inputs_for(scenario, law, record=False))
        if line:
            raise ConfigError(line)
    size = chunk or min(max(spec.n_runs, 1), cuda.DEFAULT_LAUNCH)
    return dataclasses.replace(spec, device="cuda", batch=0), 1, size


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is."""


@contextmanager
def _sigterm_stops():
    """SIGTERM (``kill``, a batch scheduler's stop) ends a study as Ctrl-C does: the workers
    are stopped and every finished run stays stored. (SIGKILL cannot be handled: the workers
    die with the process anyway, see manipctl.studies.worker.)"""
    def stop(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _starting(jobs, client) -> str:
    """What a study does before its first run comes back (the note of its progress)."""
    from ..studies import executor

    if client is not None:
        return "waiting for the cluster's workers"
    jobs = jobs or executor.default_jobs()
    if jobs == 1:
        return "running the first run"
    return f"starting {jobs} workers (loading the compiled code)"


def _resumed(out, resume, kind, **arguments):
    """(the command's record, the stored spec where --resume continues a study that this
    command started, else None): a resumed study runs the law files and trajectory tables
    stored with it, not the files as they are now (``study.stored_spec``)."""
    from ..studies import study

    command = study.command_of(kind, **arguments)
    return command, (study.stored_spec(out, command) if resume else None)


def _execute(spec, out, resume, overwrite, jobs, scheduler, chunk, no_figures, command=None):
    from ..studies import executor, study

    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1 (got {jobs})")
    if chunk is not None and chunk < 1:
        raise ConfigError(f"--chunk: must be >= 1 (got {chunk})")
    if resume and not out:
        raise ConfigError("--resume: name the study folder with --out")
    out = out or study.default_directory(spec)        # named when interrupted
    client = executor.connect(scheduler) if scheduler else None
    try:
        with _sigterm_stops(), progress(spec.n_runs, spec.kind) as shown:
            def update(done, total):
                # the first call comes once the engines are compiled, before any worker
                # starts: the note says what the wait for the next one is
                if shown.done is None:
                    shown.note(_starting(jobs, client) if done < total else "")
                elif done > shown.done and shown.text:
                    shown.note("")
                shown.update(done, total)

            directory, outcome = study.run(
                spec, out, resume=resume, overwrite=overwrite, jobs=jobs, client=client,
                chunk=chunk, figures=not no_figures, progress=update,
                on_compile=compile_status, command=command)
    except KeyboardInterrupt as stop:
        say(f"interrupted: the finished runs are stored; continue with the same command "
            f"and --resume --out {out}")
        sys.exit(128 + (signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT))
    finally:
        if client is not None:
            client.close()
    counts = outcome["counts"]
    say(f"{counts['total']} runs: {counts['computed']} computed, "
        f"{counts['already']} already stored")
    return directory, outcome["summary"]


def _time_to_failure(s) -> str:
    if s["time_to_failure_min"] is None:
        return "-"
    if s["runs"] == 1:
        return fmt(s["time_to_failure_min"])
    return (f"min {fmt(s['time_to_failure_min'])}, median "
            f"{fmt(s['time_to_failure_median'])}")


def _pair(key, several: bool):
    if several:
        return lambda s: f"{fmt(s[f'{key}_p50'])} / {fmt(s[f'{key}_p95'])}"
    return lambda s: fmt(s[f"{key}_p50"])          # one run: its value, no percentile


def grid_header(key: str) -> str:
    """A grid key's column header: its last part and unit (``ppf.rho_T`` -> "rho_T
    (rad)"); the table's title names the whole key."""
    from ..studies.plots import UNITS

    last = key.rsplit(".", 1)[-1]
    unit = UNITS.get(last, "").replace("$^2$", "^2")
    last = {"rate_hz": "rate"}.get(last, last)
    return f"{last} ({unit})" if unit else last


def summary_columns(spec, summary=None) -> list[Column]:
    """The columns of a study's summary table (its records: ``study.summarize``'s rows):
    the grid keys (their last part and unit) and the controller name a row (no controller
    column for one controller: the title names it); a unit in every header; "p50 / p95"
    cells only where a row has several runs (else the run's own value; the title says
    which, ``summary_title``)."""
    several = summary is None or any(s["runs"] > 1 for s in summary)
    return [
        *(Column(grid_header(k), k, key=True) for k, _ in spec.grid),
        *([Column("controller", "controller", key=True)]
          if len(spec.controllers) > 1 or not spec.grid else []),
        *([Column("runs", lambda s: str(s["runs"]) if not s["not_simulated"] else
                  f"{s['simulated']} of {s['runs']}")]
          if several or any(s["not_simulated"] for s in summary or ()) else []),
        Column("funnel kept (%)", lambda s: "-" if s["funnel_kept_rate"] is None else
               f"{100 * s['funnel_kept_rate']:.1f}"),
        Column("time to failure (s)", _time_to_failure),
        Column("max |x1| after T_s (rad)", _pair("max_abs_error_after_Ts", several)),
        Column("peak |tau| (N m)", _pair("max_abs_torque", several)),
        Column("RMS tau (N m)", "rms_torque_p50"),
    ]


def summary_title(spec, title: str, summary=()) -> str:
    """The table's title: ``title``, the controller where the table has no column for it,
    the whole key of each grid column, and, where rows have several runs, what their
    cells are (the median over the runs, and "p50 / p95")."""
    parts = [title] if title else []
    if len(spec.controllers) == 1 and spec.grid:
        parts.append(spec.controllers[0])
    keys = [f"{grid_header(k).split(' (')[0]} = {k}" for k, _ in spec.grid if "." in k]
    text = ": ".join(parts) + (f" ({', '.join(keys)})" if keys else "")
    if any(s["runs"] > 1 for s in summary):
        text += "; p50 / p95 of the runs (RMS tau: p50)"
    elif summary and not any(s["not_simulated"] for s in summary):
        text += "; one run a row"
    return text


def without_result(spec, summary) -> list[str]:
    """One line per table row whose runs did not all give a result: how many, why, and the
    first error (the table's rates and percentiles are over the simulated runs only)."""
    from ..studies.study import NO_RESULT

    keys = [k for k, _ in spec.grid]
    lines = []
    for s in summary:
        if not s["not_simulated"]:
            continue
        where = ", ".join([s["controller"], *(f"{k}={s[k]}" for k in keys)])
        why = ", ".join(f"{s[status]} {status}" for status in NO_RESULT if s[status])
        lines.append(f"{where}: {s['not_simulated']} of {s['runs']} runs have no result "
                     f"({why}; first: {s['first_error']}); the table counts the "
                     f"{s['simulated']} simulated")
    return lines


def _report(spec, directory, summary, title, print_as):
    if summary is not None:
        show(summary, summary_columns(spec, summary), print_as=print_as,
             title=summary_title(spec, title, summary))
        for line in without_result(spec, summary):
            say(line, style="bold red")
    say(f"wrote {directory}")


@click.group("study")
def study_group():
    """Robustness studies: sampled-data control, Monte Carlo, parameter sweeps."""


@study_group.command("sampling")
@scenario_argument
@click.option("--rates", default="500,1000,2000,5000,10000", show_default=True,
              help="Controller rates in Hz ('continuous' for the letter's setting).")
@controller_option
@click.option("--runs", type=int, default=None, help="Monte Carlo draws per rate.")
@click.option("--seed", type=int, default=0, show_default=True)
@set_option
@study_out_option
@batch_option
@execution_options
def sampling_command(scenario, rates, controllers, runs, seed, overrides, out, batch, jobs,
                     scheduler, resume, overwrite, chunk, record_every, no_figures, laws,
                     print_as):
    """Sampled-data control: is the funnel kept at each controller rate, and when is it
    first left? (Default controllers: all registered.)"""
    from ..studies import builders

    print_as = print_format(print_as)
    command, spec = _resumed(out, resume, "sampling", scenario=scenario, overrides=overrides,
                             rates=rates, controllers=controllers, runs=runs, seed=seed,
                             record_every=record_every, batch=batch, laws=laws)
    resumed = spec is not None
    if spec is None:
        load_laws(laws)
        spec = builders.sampling(scenario, overrides, rates=rates, controllers=controllers,
                                 runs=runs, seed=seed, record_every=record_every)
    spec, chosen = with_batch(spec, batch, jobs, resumed)
    directory, summary = _execute(spec, out, resume, overwrite, jobs, scheduler, chunk,
                                  no_figures, command)
    if chosen:
        click.echo(f"manipctl: {chosen}", err=True)
    _report(spec, directory, summary, "sampled-data control", print_as)


@study_group.command("montecarlo")
@scenario_argument
@click.option("--runs", "-n", type=int, required=True, help="Number of draws.")
@click.option("--seed", type=int, default=0, show_default=True)
@controller_option
@set_option
@study_out_option
@batch_option
@device_option
@execution_options
def montecarlo_command(scenario, runs, seed, controllers, overrides, out, batch, device, jobs,
                       scheduler, resume, overwrite, chunk, record_every, no_figures, laws,
                       print_as):
    """Monte Carlo over the distributions the scenario declares in [montecarlo]."""
    from ..studies import builders

    print_as = print_format(print_as)
    command, spec = _resumed(out, resume, "montecarlo", scenario=scenario,
                             overrides=overrides, runs=runs, seed=seed,
                             controllers=controllers, record_every=record_every,
                             batch=batch, laws=laws)
    resumed = spec is not None
    if spec is None:
        load_laws(laws)
        spec = builders.montecarlo(scenario, overrides, runs=runs, seed=seed,
                                   controllers=controllers, record_every=record_every)
    spec, jobs, chunk = with_device(spec, device, batch, jobs, scheduler, chunk)
    spec, chosen = (spec, None) if device == "cuda" else with_batch(spec, batch, jobs, resumed)
    directory, summary = _execute(spec, out, resume, overwrite, jobs, scheduler, chunk,
                                  no_figures, command)
    if chosen:
        click.echo(f"manipctl: {chosen}", err=True)
    _report(spec, directory, summary, f"Monte Carlo, {runs} draws, seed {seed}", print_as)


@study_group.command("sweep")
@scenario_argument
@click.option("--grid", "grid", multiple=True, metavar="KEY=V1,V2,...",
              help="A scenario key and its values (repeatable: the cartesian product).")
@click.option("--runs", type=int, default=None,
              help="Monte Carlo draws per grid point (default: the undrawn scenario).")
@click.option("--seed", type=int, default=0, show_default=True)
@controller_option
@set_option
@study_out_option
@batch_option
@execution_options
def sweep_command(scenario, grid, runs, seed, controllers, overrides, out, batch, jobs,
                  scheduler, resume, overwrite, chunk, record_every, no_figures, laws,
                  print_as):
    """Sweep scenario keys over a grid (same outputs per grid point, heat map for two)."""
    from ..studies import builders

    print_as = print_format(print_as)
    command, spec = _resumed(out, resume, "sweep", scenario=scenario, overrides=overrides,
                             grid=grid, runs=runs, seed=seed, controllers=controllers,
                             record_every=record_every, batch=batch, laws=laws)
    resumed = spec is not None
    if spec is None:
        load_laws(laws)
        spec = builders.sweep(scenario, overrides, grid_items=grid, runs=runs, seed=seed,
                              controllers=controllers, record_every=record_every)
    spec, chosen = with_batch(spec, batch, jobs, resumed)
    directory, summary = _execute(spec, out, resume, overwrite, jobs, scheduler, chunk,
                                  no_figures, command)
    if chosen:
        click.echo(f"manipctl: {chosen}", err=True)
    _report(spec, directory, summary, "sweep", print_as)


def _stored_cell(outcome) -> str:
    if outcome["stored"] is None:
        return "not in the store yet: nothing to compare"
    if outcome["identical"]:
        return "identical to the stored run (bit for bit)"
    return f"differ from the stored run: {', '.join(outcome['differences'])}"


@click.command("replay")
@click.argument("study_dir", type=click.Path())
@click.argument("run", type=int)
@click.option("--out", default=None, type=click.Path(file_okay=False),
              help="Also write the replayed run's folder (metrics, time series, figures).")
@overwrite_option
@print_format_option
def replay_command(study_dir, run, out, overwrite, print_as):
    """Rerun run RUN of a study alone and compare its metrics with the stored ones (exit
    status 1 if they differ)."""
    from ..output import prepare_output, write_run
    from ..studies import replay

    print_as = print_format(print_as)
    target = prepare_output(out, None, overwrite=overwrite, inputs=[study_dir]) if out else None
    outcome = replay.replay(study_dir, run)
    r = outcome["row"]
    record = {**{k: r[k] for k in ("run", "point", "draw", "controller", "seed", "status")},
              "params": r["params"], "stored": outcome["stored"] is not None,
              "identical": outcome["identical"], "differences": outcome["differences"],
              "metrics": _stored_cell(outcome)}
    columns = [Column("run", lambda rec: f"run {rec['run']}", key=True),
               *(Column(k, k) for k in ("point", "draw", "controller", "seed", "status")),
               *(Column(k, lambda rec, k=k: fmt(rec["params"][k], 8)) for k in r["params"]),
               Column("metrics", "metrics", align="left")]
    show([record], columns, print_as=print_as, long=True, title=f"replay of {study_dir}")
    if target is not None:
        if outcome["result"] is None:
            raise ConfigError(f"--out: run {run} has no result to write ({r['error']})")
        write_run(target, outcome["scenario"], [outcome["result"]], overwrite=overwrite)
        say(f"wrote {target}")
    if outcome["stored"] is not None and not outcome["identical"]:
        sys.exit(1)


COMMANDS = (study_group, replay_command)
