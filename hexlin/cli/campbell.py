"""``python -m hexlin.campbell MODEL --speed-rpm FROM TO``: a Campbell diagram.

Writes ``campbell.json`` and ``campbell.png`` to the output folder, both or neither, and
prints the crossings of the harmonic lines with the modes. See ``--help``.
"""

from __future__ import annotations

import math

import numpy as np

from ..description import PRESETS, load_model
from ..errors import ModelError, shown
from ..io.files import figure_writer, json_writer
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
    common.add_no_plot(parser, "write campbell.json only, no campbell.png")
    common.add_out(parser, "hexlin-output", "output folder (default ./hexlin-output)")
    return parser


def _campbell(args) -> int:
    """Compute the diagram, write the outputs; return the exit status."""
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
    common.check_folder(out)
    manipulator = load_model(args.model)
    if not manipulator.rotors:
        raise ModelError(f"MODEL: {shown(manipulator.name)} has no rotors; add [[rotors]] "
                         "tables (name, polar_inertia, axis)")
    from ..campbell import campbell

    diagram = campbell(manipulator, np.linspace(lo, hi, args.points), args.harmonics)
    writers = [] if args.no_plot else [(out / "campbell.png", figure_writer(diagram.plot))]
    writers.append((out / "campbell.json", json_writer(diagram.to_dict())))
    common.write_outputs(writers)
    print(diagram.summary())
    print(common.wrote(writers, out))
    return 0


run, main = common.entry_points("hexlin.campbell", build_parser, _campbell)
