"""``python -m hexlin.plateau``: the high-frequency plateau of any model; closed forms for a bipod.

For any model, the report gives the exact limit of the 6x6 transfer matrix as
f -> infinity (:meth:`hexlin.engines.model.LinearModel.high_frequency_limit`, no
frequency grid), in dB per entry, with the worst force-row and moment-row entries.

For a bipod it is also a report on the planar bipod of Sec. 2.3 (two perpendicular
pin-pin struts sharing one pin at a point-mass payload): the parameters, ``m_dyn``,
``I_s``, ``lambda`` and the plateau ``20 log10 |lambda|`` in dB, the transfer
functions, the frequency above which the shear path dominates the massless roll-off
and, on request, a lambda = 0 design.

The model is a preset (default ``bipod``, the Table 2 bipod), a TOML file read by
:func:`hexlin.description.toml.load_model` (exactly two pin-pin links with the same strut,
coincident pins and perpendicular directions) or either of these with parameters
overridden on the command line: ``--k 4e3 --m_t 0.5`` (one option per parameter,
named as in the paper: ``L k c eta_t m_t I_t eta_b m_b I_b m_p``; SI units).

Examples
--------
::

    python -m hexlin.plateau
    python -m hexlin.plateau --format json --solve-zero I_t
    python -m hexlin.plateau my_bipod.toml --m_p 40 --format latex --png fig3.png

Bad input prints one line on stderr (the :class:`hexlin.ModelError` message) and
exits with status 2; nothing is written then.
"""

from __future__ import annotations

import math
import sys

from ..conventions import BOUNDARY_CONDITIONS
from ..errors import ModelError, shown
from ..io.files import atomic_write_all, figure_writer, output_file, text_writer
from ..symbolic import bipod_names
from ..validation import parse_number
from . import common
from .plateau_report import FORMATS, format_report

# NumPy and the model files, SymPy (the closed forms) and SciPy (the engines) are imported
# in the functions that use them, after the arguments are parsed: --help, --version and
# argument errors answer without loading them.


def _parser() -> common.Parser:
    parser = common.Parser(
        prog="python -m hexlin.plateau", allow_abbrev=False,
        description="The high-frequency plateau of any model: the exact limit of the 6x6 "
        "transfer matrix as f -> infinity. For a planar pin-pin bipod (Sec. 2.3 of the "
        "paper) also the closed forms: m_dyn, I_s, lambda, the plateau in dB, the transfer "
        "functions, the frequency above which the shear path dominates and an optional "
        "lambda = 0 design.",
        epilog="Bipod parameters are set one option each, named as in the paper, in SI "
        "units, for example --k 4e3 --m_t 0.5 --I_t 1.52e-2; they override the model's "
        "values. Shear dominance frequency: " + bipod_names.SHEAR_DOMINANCE_DEFINITION
        + ". Errors: one line on stderr, exit status 2.")
    parser.add_argument("model", nargs="?", default="bipod", type=common.input_file,
                        help="a preset name (default: bipod, the Table 2 bipod) or a TOML "
                        "file; the closed forms need exactly two pin-pin links, the same "
                        "strut, coincident pins and perpendicular directions")
    group = parser.add_argument_group("bipod parameters (override the model's values)")
    for key in bipod_names.PARAMETERS:
        group.add_argument(f"--{key}", metavar="VALUE", default=None,
                           help=f"{bipod_names.PARAMETER_DESCRIPTIONS[key]} "
                                f"({bipod_names.UNITS[key]})")
    parser.add_argument("--alpha", metavar="RAD", default=None,
                        help="bipod: input angle from strut 1 towards strut 2 for the "
                        "base-joint TF vectors (rad, default 0)")
    parser.add_argument("--bc", choices=[*BOUNDARY_CONDITIONS, "model"], default="model",
                        help="boundary condition of every link for the high-frequency limit "
                        "(default: as the model says)")
    parser.add_argument("--moments", choices=["physical", "axial"], default="physical",
                        help="base moment about G in the high-frequency limit: 'physical' "
                        "(default) or 'axial' (the paper's printed mu_r,G)")
    parser.add_argument("--format", choices=FORMATS, default="text",
                        help="report format (default: text)")
    parser.add_argument("--solve-zero", metavar="PARAM", default=None,
                        help="bipod: also solve for PARAM so that lambda = 0, the others "
                        "fixed; one of " + ", ".join(bipod_names.DESIGN_PARAMETERS))
    parser.add_argument("--png", metavar="PATH", default=None, type=output_file,
                        help="bipod: write Fig. 3 (axial, shear, total and idealised TFs, dB "
                        "vs Hz, 0.1-1000 Hz) as a PNG, atomically")
    parser.add_argument("-o", "--output", metavar="PATH", default=None, type=output_file,
                        help="write the report to PATH (atomically) instead of stdout")
    return parser


def _number_option(option: str, text: str) -> float:
    return parse_number(text, f"--{option}", special=True)  # nan, inf: the field says



def _number_option(option: str, text: str) -> float:
    return parse_number(text, f"--{option}", special=True)  # nan, inf: the field says


def _plateau(args) -> int:
    """Build the report, write it (and the PNG); return the exit status."""
    from ..description import load_model
    from ..studies.plateau import bipod_parameters, model_report
    from ..symbolic import bipod

    manipulator = load_model(args.model)
    (manipulator,) = manipulator.bc_variants(args.bc, "--bc")
    joint_moments = args.moments == "physical"
    bipod_options = [f"--{key}" for key in bipod.PARAMETERS if getattr(args, key) is not None]
    bipod_options += [option for option, value in (("--alpha", args.alpha),
                                                   ("--solve-zero", args.solve_zero),
                                                   ("--png", args.png)) if value is not None]
    try:
        values = bipod_parameters(manipulator)
    except ModelError as why:
        if bipod_options:
            raise ModelError(f"{bipod_options[0]}: only for a bipod model, and "
                             f"{shown(manipulator.name)} is not one ({why})") from None
        values = None
    if values is None:
        text = format_report(model_report(manipulator, joint_moments), args.format)
        figure = None
    else:
        text, figure = _bipod(args, manipulator, values, joint_moments)
    writers = []
    if figure is not None:
        writers.append((args.png, figure_writer(lambda: figure, dpi=120)))
    if args.output is not None:
        writers.append((args.output, text_writer(text)))
    try:
        atomic_write_all(writers)  # the figure and the report, or neither
    finally:
        if figure is not None:
            import matplotlib.pyplot as plt

            plt.close(figure)
    if args.output is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    return 0


def _bipod(args, manipulator, values: dict, joint_moments: bool):
    """The bipod's report text and its Fig. 3 (None without ``--png``)."""
    from ..studies.plateau import (bipod_report, check_finite, model_report, plot_fig3,
                                   with_bipod_parameters)
    from ..symbolic import bipod

    for key in bipod.PARAMETERS:
        if getattr(args, key) is not None:
            values[key] = _number_option(key, getattr(args, key))
    values = bipod.check_parameters(values)
    alpha = _number_option("alpha", args.alpha) if args.alpha is not None else 0.0
    if not math.isfinite(alpha):
        raise ModelError(f"--alpha: must be a finite angle (rad), got {shown(args.alpha)}")
    if args.solve_zero is not None and args.solve_zero not in bipod.PARAMETERS:
        raise ModelError(f"--solve-zero: unknown parameter {shown(args.solve_zero)}; valid: "
                         + ", ".join(bipod.DESIGN_PARAMETERS))
    try:
        report = bipod_report(values, alpha=alpha, solve_zero=args.solve_zero,
                              name=manipulator.name)
    except OverflowError:
        report = None
    check_finite(report, values)
    limit = model_report(with_bipod_parameters(manipulator, values), joint_moments)
    report["high_frequency_limit_db"] = limit["high_frequency_limit_db"]
    figure = None
    if args.png is not None:
        design = None
        if args.solve_zero is not None:
            design = dict(values, **{args.solve_zero: report["lambda_zero"]["value"]})
        figure = plot_fig3(values, None, title=f"{manipulator.name[:60]}: lambda = "
                                               f"{report['lambda']:.4g}", design=design)
    return format_report(report, args.format), figure


run, main = common.entry_points("hexlin.plateau", _parser, _plateau)
