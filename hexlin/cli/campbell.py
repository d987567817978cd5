"""``python -m hexlin.campbell MODEL --speed-rpm FROM TO``: a Campbell diagram.

Writes ``campbell.json`` and ``campbell.png`` to the output folder, both or neither, and
prints the crossings of the harmonic lines with the modes. See ``--help``.
"""

from __future__ import annotations

import math

import numpy as np

from ..description import PRESETS, load_model
from ..errors import ModelError, shown
from ..io.files import atomic_write_all, figure_writer, json_writer, output_folder
from . import common

#: Default number of speeds of the sweep.
DEFAULT_POINTS = 201


def build_parser() -> common.Parser:
    """The command-line interface (also used to document it).

    Returns
    -------
    hexlin.cli.common.Parser
    """
    parser = common.Parser(
        prog="python -m hexlin.campbell",
        description="Campbell diagram of a model with rotors ([[rotors]] tables): the "
                    "undamped natural frequencies over rotor speed (every rotor at the same "
                    "speed), each labelled forward, backward or none (no whirl), and the "
                    "speeds at which each harmonic line h x speed crosses each mode; writes "
                    "campbell.json and campbell.png.")
    parser.add_argument("model", metavar="MODEL", type=common.input_file,
                        help=f"a preset ({', '.join(PRESETS)}) or a .toml model file with "
                             "[[rotors]]")
    parser.add_argument("--speed-rpm", nargs=2, required=True, type=common.number_type(),
                        metavar=("FROM", "TO"), help="speed sweep (rpm), FROM < TO")
    parser.add_argument("--points", type=common.number_type(integer=True),
                        default=DEFAULT_POINTS,
                        help=f"evenly spaced speeds of the sweep (default {DEFAULT_POINTS})")
    parser.add_argument("--harmonics", nargs="+", type=common.number_type(), default=[1.0],
                        metavar="H", help="orders of the harmonic lines f = H x speed / 60 "
                                          "(default 1)")
    parser.add_argument("--no-plot", action="store_true",
                        help="write campbell.json only, no campbell.png")
    parser.add_argument("--out", default="hexlin-output", type=output_folder,
                        help="output folder (default ./hexlin-output)")
    return parser


def run(argv=None) -> int:
    """Parse ``argv``, compute the diagram, write the outputs; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Default ``sys.argv[1:]``.

    Returns
    -------
    int
    """
    args = build_parser().parse_args(argv)
    lo, hi = args.speed_rpm
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ModelError(f"--speed-rpm: must be FROM TO with FROM < TO (rpm), got {shown(lo)} "
                         f"{shown(hi)}")
    if not 2 <= args.points <= 100000:
        raise ModelError(f"--points: must be an integer from 2 to 100000, got "
                         f"{shown(args.points)}")
    for h in args.harmonics:
        if not (math.isfinite(h) and h > 0):
            raise ModelError(f"--harmonics: must be positive numbers, got {shown(h)}")
    out = args.out
    if out.exists() and not out.is_dir():
        raise ModelError(f"--out: {shown(str(out))} exists and is not a folder")
    manipulator = load_model(args.model)
    if not manipulator.rotors:
        raise ModelError(f"MODEL: {shown(manipulator.name)} has no rotors; add [[rotors]] "
                         "tables (name, polar_inertia, axis)")
    from ..campbell import campbell

    diagram = campbell(manipulator, np.linspace(lo, hi, args.points), args.harmonics)
    writers = [] if args.no_plot else [(out / "campbell.png", figure_writer(diagram.plot))]
    writers.append((out / "campbell.json", json_writer(diagram.to_dict())))
    with common.deferred_interrupts():
        atomic_write_all(writers)
    print(diagram.summary())
    print(f"Wrote {', '.join(str(p.name) for p, _ in writers)} to {out}")
    return 0


def main(argv=None) -> int:
    """Entry point: errors become one line on stderr and exit status 2.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    return common.main("hexlin.campbell", run, argv)
