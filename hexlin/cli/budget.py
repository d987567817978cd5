"""``python -m hexlin.budget MODEL --sources SOURCES.toml --out DIR``: microvibration budget.

Writes ``budget.json``, CSV tables and figures to the output folder, all or nothing,
and prints the band-RMS / margin summary. See ``--help`` and the guide page
docs/guide/budget.md.
"""

from __future__ import annotations

from ..budget.defaults import BC_CHOICES, DEFAULT_BAND_HZ, DEFAULT_POINTS
from ..description import PRESETS
from ..io.files import figure_writer, json_writer, npz_writer, text_writer
from . import common


def build_parser() -> common.Parser:
    """The command-line interface (also used to document it).

    Returns
    -------
    hexlin.cli.common.Parser
    """
    parser = common.Parser(
        prog="python -m hexlin.budget",
        description="Microvibration budget: base force and moment (about G) transmitted "
                    "by disturbance sources on the payload (reaction wheels, tonal and "
                    "broadband sources), band RMS, insertion loss against the hard-mounted "
                    "source and margins against a requirement; writes budget.json, CSV "
                    "tables and PNG figures.")
    parser.add_argument("models", nargs="+", metavar="MODEL", type=common.input_file,
                        help=f"a preset ({', '.join(PRESETS)}) or a .toml model file; several "
                             "are analysed side by side")
    parser.add_argument("--sources", required=True, type=common.input_file, metavar="FILE",
                        help="sources TOML file ([[sources]] tables, see "
                             "docs/guide/budget.md 'Sources file'); "
                             "example:NAME for a shipped example file, e.g. "
                             "example:wheel_sources.toml (--list-examples lists them)")
    parser.add_argument("--requirement", type=common.input_file, default=None, metavar="FILE",
                        help="requirement TOML file (masks per base output, or per structure "
                         "output with --base; band-RMS limits)")
    parser.add_argument("--bc", choices=BC_CHOICES, default="model",
                        help="boundary condition of every link: pin-slider, pin-pin, both "
                             "(one result each) or model (as the model says; default)")
    parser.add_argument("--band", nargs=2, type=common.number_type(), metavar=("FMIN", "FMAX"),
                        default=list(DEFAULT_BAND_HZ),
                        help="band of the RMS values and of the analysis grid, Hz "
                             "(default 1 1000)")
    parser.add_argument("--points", type=common.number_type(integer=True),
                        default=DEFAULT_POINTS,
                        help=f"log-spaced grid points over the band (default {DEFAULT_POINTS}); "
                             + common.BASE_POINTS_HELP)
    common.add_base(parser, ": base Fx ... Mz are then the coupled base wrench, the "
                    "structure's accelerations (structure_<name>_acceleration) are outputs "
                    "too, and the rigid-base budget is reported beside it")
    common.add_out(parser, "hexlin-output", "output folder (default ./hexlin-output)")
    parser.add_argument("--full", action="store_true",
                        help="write every array (spectra on the grid, the waterfalls' "
                             "[speed][line] amplitudes, the masks on the grid) inline in "
                             "budget.json; by default budget.json is compact: those arrays "
                             "are in budget.npz beside it (hexlin.budget.read_budget_json "
                             "reads both back as one document)")
    parser.add_argument("--uncertainty", default=None, type=common.input_file, metavar="FILE",
                        help="correlation.json of python -m hexlin.correlate: sample its "
                             "updated parameters (one MODEL) and report percentiles")
    parser.add_argument("--samples", type=common.number_type(integer=True), default=100,
                        help="samples with --uncertainty (default 100)")
    common.add_no_plot(parser, "write the tables and budget.json only, no PNG figures (most "
                       "of a run's time is drawing them); figures of an earlier run in --out "
                       "are left as they are")
    return parser


def _budget(args) -> int:
    """Compute the budget, write the outputs; return the exit status."""
    lo, hi = common.check_band(args.band)
    common.check_folder(args.out)
    # the waterfalls are drawn by a second process, started now to import Matplotlib
    # while the budget is computed
    with common.figure_process(not args.no_plot, ("hexlin.budget.plot",)) as pool:
        return _write_budget(args, lo, hi, pool)


def _write_budget(args, lo: float, hi: float, pool) -> int:
    """The budget of ``args`` in ``[lo, hi]`` Hz, written; the figures' process (or
    None)."""
    out = args.out
    from ..budget.core import budget

    result = budget(args.models, args.sources, requirement=args.requirement,
                    band_hz=(lo, hi), bc=args.bc, points=args.points, base=args.base,
                    progress=True)
    writers = [(out / name, text_writer(text)) for name, text in result.csv_tables().items()]
    if not args.no_plot:
        writers += _figure_writers(result, out, pool)
    document = result.to_dict()
    if not args.full:
        from ..budget.results import ARRAYS_FILE, split_arrays

        document, arrays = split_arrays(document)
        writers.append((out / ARRAYS_FILE, npz_writer(arrays)))
    writers.append((out / "budget.json", json_writer(document)))
    if args.uncertainty is not None:
        from ..budget.uncertainty import uncertainty_writers
        writers += uncertainty_writers(args, result, out)
    common.write_outputs(writers, deferred=False)  # Ctrl-C stops the figures' drawing
    print(result.summary())
    print(common.wrote(writers, out))
    return 0


def _figure_writers(result, out, pool=None) -> list:
    """``(path, writer)`` of the PNG figures of ``result``, each drawn once, when written;
    the waterfalls (the longest to draw) by ``pool`` when there is one."""
    import functools

    from ..budget import plot
    from ..budget.sources import BroadbandSource

    hard = ("pale: rigid base, dotted: hard-mounted" if result.base is not None
            else "black dashed: hard-mounted")
    on = "" if result.base is None else f" on {result.base['name']}"
    writers = []
    if any(isinstance(s, BroadbandSource) for s in result.sources):
        writers.append((out / "budget_spectra.png", figure_writer(
            lambda: result.plot("spectra", title=f"broadband ASD{on} ({hard})"))))
        writers.append((out / "budget_cumulative.png", figure_writer(
            lambda: result.plot("cumulative", title=f"cumulative broadband RMS{on}"
                                + (" (pale: rigid base)" if on else "")))))
    if any(not isinstance(s, BroadbandSource) for s in result.sources):
        writers.append((out / "budget_lines.png", figure_writer(
            lambda: result.plot("lines", title=f"line envelope over speed{on} ({hard})"))))
    waterfalls = [(out / f"budget_waterfall_{k + 1}.png", figure_writer(
        functools.partial(plot.plot_waterfalls, r, requirement=result.requirement), pool=pool))
        for k, r in enumerate(result.results) if r.waterfalls]
    return waterfalls + writers  # handed to the pool first: drawn while this draws the rest


run, main = common.entry_points("hexlin.budget", build_parser, _budget)
