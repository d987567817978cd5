"""What every ``python -m hexlin.X`` shares: one parser class and one main.

Errors are one line on stderr, ``hexlin.X: error: <field>: <what>``, and exit status 2;
an interrupt is one line and status 130; a closed stdout (``| head``) is not an error.
Every parser has ``--version`` (``hexlin X.Y.Z``) and ``--list-examples`` (the example
files shipped with hexlin), both answered before the required arguments are checked;
a file argument read through :func:`input_file` takes ``example:NAME`` for one of those
files. Help text is plain: the RST markup of the docstrings it comes from is removed.

Each command line states only what is its own -- its parser and the work on the parsed
arguments -- and takes its ``run`` and ``main`` from :func:`entry_points`; the options
several share (``--out``, ``--no-plot``, ``--base``, a band) and the final writes come
from here.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import threading
import warnings

from .. import __version__
from ..errors import ModelError, shown
from ..io.files import atomic_write_all, output_folder
from ..progress import derivation_notice

#: Exit status of a bad input or an output that cannot be written.
EXIT_ERROR = 2
#: Exit status after Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130
#: Exit status after SIGTERM (128 + SIGTERM).
EXIT_TERMINATED = 143


#: Prefix of a file argument naming an example file shipped with hexlin.
EXAMPLE_PREFIX = "example:"

_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`~?([^`<]*?)(?:\s*<[^>]*>)?`")  # :func:`~a.b`
_LITERAL = re.compile(r"``(.+?)``")


def plain_help(text: str) -> str:
    """Help text without the RST markup of the docstrings it is built from.

    Parameters
    ----------
    text : str
        Text with RST roles (``:func:`` and the like) and double-backquoted literals.

    Returns
    -------
    str
        The text with the roles' targets and the literals as plain words.
    """
    return _LITERAL.sub(r"\1", _ROLE.sub(r"\1", text))


def input_file(text: str) -> str:
    """An argparse ``type`` for a file argument that also takes ``example:NAME``.

    Parameters
    ----------
    text : str
        The argument.

    Returns
    -------
    str
        ``text`` itself, or for ``example:NAME`` the path of that shipped file.

    Raises
    ------
    argparse.ArgumentTypeError
        For an unknown NAME, listing the valid ones (argparse names the option).
    """
    if not text.startswith(EXAMPLE_PREFIX):
        return text
    from ..budget import example_names, example_path

    name = text[len(EXAMPLE_PREFIX):]
    try:
        return str(example_path(name))
    except ModelError:  # argparse puts "argument <option>: " in front
        raise argparse.ArgumentTypeError(
            f"unknown example {shown(name, 40)}; valid: "
            + ", ".join(EXAMPLE_PREFIX + n for n in example_names())) from None


def number_type(integer: bool = False):
    """An argparse ``type`` for a numeric option, read as ASCII decimal notation.

    Through :func:`hexlin.validation.parse_number`: ``float()`` and ``int()``
    would also take ``1_0``, ``nan``, ``inf`` or non-ASCII digits.

    Parameters
    ----------
    integer : bool
        Return an ``int`` (the value must be a whole number, ``400`` or ``4e2``).

    Returns
    -------
    callable
        ``convert(text) -> float or int``, raising ``argparse.ArgumentTypeError``
        (argparse puts "argument <option>:" in front).
    """
    from ..validation import parse_number

    def convert(text: str):
        try:
            x = parse_number(text, "value")
        except ModelError as error:
            raise argparse.ArgumentTypeError(str(error).removeprefix("value: ")) from None
        if integer:
            if not x.is_integer():
                raise argparse.ArgumentTypeError(f"must be an integer, got {shown(text)}")
            return int(x)
        return x

    convert.__name__ = "integer" if integer else "number"  # argparse's "invalid X value"
    return convert


class _Version(argparse.Action):
    """``--version``: print ``hexlin X.Y.Z`` and stop (status 0) before anything else."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print hexlin's version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"hexlin {__version__}")
        parser.exit(0)


class _ListExamples(argparse.Action):
    """``--list-examples``: print the shipped example files' names, one a line, and stop."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the names of the example files shipped with hexlin "
                              f"(use them as {EXAMPLE_PREFIX}NAME in file arguments) "
                              "and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from ..budget import example_names

        for name in example_names():
            print(EXAMPLE_PREFIX + name)
        parser.exit(0)


class ParserExit(SystemExit):
    """``--help``, ``--version`` or ``--list-examples`` answered; :func:`main` returns
    its status."""


class Parser(argparse.ArgumentParser):
    """argparse with hexlin's habits: errors are ModelErrors (one line, exit status 2 in
    :func:`main`), ``--version`` and ``--list-examples`` on every command line, plain help.

    Parameters
    ----------
    *args, **kwargs
        As for :class:`argparse.ArgumentParser`.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.add_argument("--version", action=_Version)
        self.add_argument("--list-examples", action=_ListExamples)

    def format_help(self) -> str:
        """The help text, RST markup removed.

        Returns
        -------
        str
        """
        return plain_help(super().format_help())

    def exit(self, status=0, message=None):
        """Stop parsing (after ``--help``, ``--version``, ``--list-examples``).

        Parameters
        ----------
        status : int
        message : str, optional
            Printed on stderr first.

        Raises
        ------
        ParserExit
        """
        if message:
            print(message, end="", file=sys.stderr)
        raise ParserExit(status)

    def error(self, message):
        """Raise the parse error as a ModelError (one line, exit status 2 in :func:`main`).

        Parameters
        ----------
        message : str
            argparse's message.
        """
        raise ModelError(message)


def _stdout_closed() -> None:
    """stdout went away (a pipe reader exited): stop quietly, as other tools do."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that clean-up runs as for Ctrl-C."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def deferred_interrupts():
    """Finish the block before reacting to Ctrl-C or SIGTERM (for the final writes).

    A signal that arrives inside is remembered and raised as KeyboardInterrupt (or
    :class:`Terminated`) when the block has finished, so computed results are written
    whole before the program stops.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []

    def remember(signum, frame):
        received.append(signum)

    previous = {sig: signal.signal(sig, remember) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if received:
        raise Terminated() if signal.SIGTERM in received else KeyboardInterrupt()


#: Environment variable: ``0`` makes a command line draw all its figures itself
#: (:func:`figure_process`).
FIGURE_PROCESS_ENV = "HEXLIN_FIGURE_PROCESS"


@contextlib.contextmanager
def figure_process(wanted: bool, modules=()):
    """A second process that draws figures while this one computes, or None.

    It is started at once, as a fresh interpreter (spawned, not forked from a process
    that may run threads), and imports Matplotlib and ``modules`` while the command
    computes its results; then it draws the figures handed to it
    (:func:`hexlin.io.files.figure_writer` with ``pool``) while this process draws the
    others, so that the longest figures no longer add to the run's time (the budget
    command line: 4.3 s in one process, 3.9 s with this one, median of five, on two
    CPUs that give 1.1-1.4x on two CPU-bound processes). It ignores Ctrl-C: this
    process stops, lets it finish the figure it draws, and removes the files
    (:func:`hexlin.io.files.atomic_write_all`).

    Parameters
    ----------
    wanted : bool
        The command draws figures. None is yielded without it, on a machine of one
        CPU, or when the environment variable :data:`FIGURE_PROCESS_ENV` is ``0``.
    modules : sequence of str
        Modules the figures are drawn by (``"hexlin.budget.plot"``).

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor or None
    """
    if not wanted or (os.cpu_count() or 1) < 2 or os.environ.get(FIGURE_PROCESS_ENV) == "0":
        yield None
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    try:
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_figure_worker, initargs=(tuple(modules),))
        pool.submit(int)  # start it now
    except OSError:  # no process can be started here (semaphores, limits): draw here
        yield None
        return
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _figure_worker(modules) -> None:
    """The start of :func:`figure_process`'s process: Ctrl-C ignored, Matplotlib (Agg)
    and the figures' modules imported."""
    import importlib

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import matplotlib
    matplotlib.use("Agg")
    importlib.import_module("matplotlib.pyplot")
    for name in modules:
        importlib.import_module(name)


def main(prog: str, run, argv=None) -> int:
    """Run a command-line ``run(argv) -> status`` with hexlin's error conventions.

    Errors are one line on stderr; warnings (:class:`hexlin.errors.ModelWarning` and
    others) are one line each, ``prog: warning: ...``; SIGTERM is handled like Ctrl-C
    (clean-up runs, exit status 143).

    Parameters
    ----------
    prog : str
        Name in messages, e.g. ``"hexlin.bode"``.
    run : callable
        ``run(argv)`` returning the exit status; raises ModelError for bad input.
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, :data:`EXIT_ERROR`, :data:`EXIT_INTERRUPTED`, :data:`EXIT_TERMINATED` (or what
        ``run`` returned).
    """
    def warn(message, category, filename, lineno, file=None, line=None):
        print(f"{prog}: warning: {message}", file=sys.stderr)

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main else None
    try:
        with warnings.catch_warnings(), derivation_notice(prog):
            warnings.simplefilter("default")
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy overflow chatter
            warnings.showwarning = warn
            return run(argv)
    except ParserExit as stop:
        return stop.code
    except ModelError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return EXIT_ERROR
    except BrokenPipeError:
        _stdout_closed()
        return 0
    except OSError as error:
        where = f" {shown(error.filename)}" if getattr(error, "filename", None) else ""
        print(f"{prog}: error: cannot write the outputs{where}: {error.strerror or error}",
              file=sys.stderr)
        return EXIT_ERROR
    except Terminated:
        print(f"{prog}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


_RUN_DOC = """{summary}

Parameters
----------
argv : list of str, optional
    Command-line arguments without the program name (default ``sys.argv[1:]``).

Returns
-------
int
    The exit status (0 on success).

Raises
------
ModelError
    For any invalid input (:func:`main` turns it into one line and status 2).
"""

_MAIN_DOC = """Entry point of ``python -m {prog}``: errors become one line on stderr and
exit status 2 (:func:`hexlin.cli.common.main`).

Parameters
----------
argv : list of str, optional
    Command-line arguments (default ``sys.argv[1:]``).

Returns
-------
int
    The exit status.
"""


def entry_points(prog: str, parser, body):
    """The ``run(argv)`` and ``main(argv)`` of one command line.

    ``run`` parses ``argv`` with ``parser()`` and hands the arguments to ``body``;
    ``main`` is ``run`` under :func:`main`'s conventions (one error line, exit statuses).
    Both belong to ``body``'s module (its documentation lists them there).

    Parameters
    ----------
    prog : str
        Name in messages, e.g. ``"hexlin.bode"``.
    parser : callable
        ``parser() -> Parser``: the command line.
    body : callable
        ``body(args) -> int``: the work on the parsed arguments, returning the exit
        status; raises ModelError for bad input. The first line of its docstring is
        ``run``'s summary.

    Returns
    -------
    run, main : callable
        ``run(argv=None) -> int`` and ``main(argv=None) -> int``.
    """
    def run(argv=None) -> int:
        return body(parser().parse_args(argv))

    def entry(argv=None) -> int:
        return main(prog, run, argv)

    summary = (body.__doc__ or "").strip().splitlines()[0]
    for function, name, doc in ((run, "run", _RUN_DOC.format(summary=summary)),
                                (entry, "main", _MAIN_DOC.format(prog=prog))):
        function.__name__ = function.__qualname__ = name
        function.__module__ = body.__module__
        function.__doc__ = doc
    return run, entry


def add_out(parser, default: str, help: str) -> None:
    """``--out FOLDER``, the output folder (:func:`hexlin.io.files.output_folder`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    default : str
        The folder without the option.
    help : str
        Its help text.
    """
    parser.add_argument("--out", default=default, type=output_folder, help=help)


def add_no_plot(parser, help: str) -> None:
    """``--no-plot``: write no figure.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    help : str
        Its help text (what is written instead).
    """
    parser.add_argument("--no-plot", action="store_true", help=help)


#: What ``--base`` takes, the start of its help text.
BASE_HELP = ("a structure file (.toml, docs/guide/structure.md 'The isolator on a "
             "structure') the base stands on instead of rigid ground")

#: How ``--points`` grows with ``--base``, the end of its help text.
BASE_POINTS_HELP = ("with --base, points within +-3 damping ratios of each coupled mode in "
                    "the band are added")


def add_base(parser, help: str) -> None:
    """``--base FILE``: the structure the isolator stands on (``example:NAME`` accepted).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    help : str
        What the option changes, after :data:`BASE_HELP` and a semicolon or colon.
    """
    parser.add_argument("--base", default=None, metavar="FILE", type=input_file,
                        help=f"{BASE_HELP}{help}")


def check_band(band, option: str = "--band"):
    """A band ``FMIN FMAX`` (Hz) with ``0 < FMIN < FMAX``.

    Parameters
    ----------
    band : sequence of float
        The option's two values.
    option : str
        Name in the message.

    Returns
    -------
    tuple of float
        ``(FMIN, FMAX)``.

    Raises
    ------
    ModelError
        ``--band: must be FMIN FMAX with 0 < FMIN < FMAX (Hz), got 5.0 1.0``.
    """
    lo, hi = band
    if not (math.isfinite(lo) and lo > 0 and math.isfinite(hi) and hi > lo):
        raise ModelError(f"{option}: must be FMIN FMAX with 0 < FMIN < FMAX (Hz), got "
                         f"{shown(lo)} {shown(hi)}")
    return lo, hi


def check_folder(out, option: str = "--out") -> None:
    """Refuse an output folder that exists as something else (a file).

    Parameters
    ----------
    out : pathlib.Path
        The folder.
    option : str
        Name in the message.

    Raises
    ------
    ModelError
        ``--out: 'x.toml' exists and is not a folder``.
    """
    if out.exists() and not out.is_dir():
        raise ModelError(f"{option}: {shown(str(out))} exists and is not a folder")


def write_outputs(writers, deferred: bool = True) -> None:
    """Write every output or none (:func:`hexlin.io.files.atomic_write_all`).

    Parameters
    ----------
    writers : list of (path, callable)
        The outputs and their writers.
    deferred : bool
        Finish the writes before reacting to Ctrl-C or SIGTERM
        (:func:`deferred_interrupts`), so that computed results are written whole.
    """
    with deferred_interrupts() if deferred else contextlib.nullcontext():
        atomic_write_all(writers)


def wrote(writers, out) -> str:
    """The last line of a run: ``Wrote a.json, b.png to DIR``.

    Parameters
    ----------
    writers : list of (path, callable)
        What was written.
    out : pathlib.Path
        The output folder.

    Returns
    -------
    str
    """
    return f"Wrote {', '.join(str(p.name) for p, _ in writers)} to {out}"
