"""The ``glasstwin`` command line: parsing and printing only, over the library.

One module per group of commands: :mod:`.layout` (validate, schema, build-layout, sag), :mod:`.bound`, :mod:`.run`
(run, eval), :mod:`.review` (review, timetable), :mod:`.train` (train, export-brain), :mod:`.sweep`.
Every command that reports figures has ``--json``. Errors are handled here, once: a
:class:`~glasstwin.errors.GlasstwinError` from any command is printed as one line per problem and
exits with code 2 (never a traceback), whether the app runs from :func:`main` or a test's runner.
"""

from __future__ import annotations

import os

import typer
from typer.core import TyperGroup

from glasstwin.cli import bound, layout, review, run, sweep, train
from glasstwin.cli.common import print_error
from glasstwin.errors import GlasstwinError


class _Commands(TyperGroup):
    """The command group: a GlasstwinError from any command is its one-line message and exit code 2."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except GlasstwinError as exc:
            print_error(exc)
            raise typer.Exit(2) from None


app = typer.Typer(
    name="glasstwin",
    help="A physical digital twin of display-glass transfer robots: recipes, layouts, scripted and "
    "learned dispatching, throughput against the analytic bound.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=_Commands,
)
# In the order --help lists them.
app.command()(layout.validate)
app.command()(layout.schema)
app.command("build-layout")(layout.build_layout)
app.command()(bound.bound)
app.command()(layout.sag)
app.command("run")(run.run)
app.command("eval")(run.eval_)
app.command()(train.train)
app.command("export-brain")(train.export_brain_cmd)
app.command("review")(review.review)
app.command()(review.timetable)
app.command("sweep")(sweep.sweep)
app.command("study")(sweep.study)


def main() -> None:
    """The ``glasstwin`` entry point (and ``python -m glasstwin``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    app()
