"""The ``manipctl`` command line: a thin layer over the Python API.

Every command reports bad input as one line on stderr and exits with status 2: manipctl's
own errors (``ManipctlError``) and click's usage errors (an unknown option, a value of the
wrong type) alike.

Layer: the top of manipctl: nothing imports ``manipctl.cli`` but ``manipctl.__main__`` (and
the ``manipctl`` script); it may import every layer below. Its modules: one per group of
commands (``run``, ``compare``, ``study``, ``arm``, ``crosscheck``) over the shared
``options`` (click options and their checks), ``tables`` (what a command prints) and
``progress`` (progress and compile status on stderr).
"""

from __future__ import annotations

import sys
from typing import NoReturn

import click

from ..errors import ManipctlError
from . import progress
from .tables import console, error


def one_line(text: str) -> str:
    """``text`` on one line: a newline or another control character (from a file name, a
    value) is written as its escape."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def _usage_error(err: click.UsageError) -> NoReturn:
    """Click's usage error as one line (its usage, hint and ``Error:`` lines are three)."""
    if isinstance(err, click.exceptions.NoArgsIsHelpError):    # a bare group: its help
        err.show()
        sys.exit(err.exit_code)
    message = err.format_message().strip().rstrip(".").replace(". (", " (")
    where = f" (see {err.ctx.command_path} --help)" if err.ctx is not None else ""
    error(f"error: {one_line(message[:1].lower() + message[1:])}{where}")
    sys.exit(2)


class Group(click.Group):
    def main(self, *args, **kwargs):
        # A terminal that cannot show every character (an ASCII locale, PYTHONIOENCODING)
        # gets '?' for a name's accents rather than a UnicodeEncodeError after the work.
        for stream in (sys.stdout, sys.stderr):
            reconfigure = getattr(stream, "reconfigure", None)
            if reconfigure is not None:
                reconfigure(errors="replace")
        return super().main(*args, **kwargs)

    def make_context(self, *args, **kwargs):
        try:                                    # the options before the command
            return super().make_context(*args, **kwargs)
        except click.UsageError as err:
            _usage_error(err)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.UsageError as err:         # a command's options, or a subcommand's
            _usage_error(err)
        except ManipctlError as err:
            if ctx.meta.get("manipctl.debug") and err.__cause__ is not None:
                click.echo(str(err.__cause__), err=True)     # e.g. numba's full message
            error(f"error: {one_line(str(err))}")
            sys.exit(2)


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="manipctl")
@click.option("--debug", is_flag=True,
              help="On an error, also print its full cause (e.g. numba's compile message); "
                   "after a compilation, the time of each part.")
@click.pass_context
def main(ctx, debug):
    """Robust trajectory tracking for robot manipulators (finite-time nonlinear
    H-infinity control with prescribed performance, and its baselines)."""
    ctx.meta["manipctl.debug"] = debug
    progress.DEBUG = debug


def _register():
    from . import arm, compare, crosscheck, export, run, study

    for module in (run, compare, crosscheck, arm, study, export):
        for command in module.COMMANDS:
            main.add_command(command)


_register()

__all__ = ["main", "console"]
