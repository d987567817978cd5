"""``python -m hexlin.correlate MODEL --measured FILE [FILE ...] --parameters NAME [NAME ...]
[--band FMIN FMAX] [--modes [STD]] [--out DIR]``: correlate a model with measured FRFs and
update it.

Writes ``correlation.json`` (the parameters with their standard deviations, the paired
modes, the FRF error, the unidentifiable parameters), ``updated.toml`` (a model file that
``python -m hexlin.bode`` reads), ``correlation.png`` (FRF overlays before and after, one
figure per further test as ``correlation_<k>.png``) and ``mac.png``, all or nothing. Bad
input prints one line ``hexlin.correlate: error: <field>: <what>`` and exits with 2.
"""

from __future__ import annotations

import json

from ..errors import ModelError, shown
from ..io.files import figure_writer, json_writer, text_writer
from . import common


def parser() -> common.Parser:
    """The command-line parser.

    Returns
    -------
    hexlin.cli.common.Parser
    """
    p = common.Parser(prog="python -m hexlin.correlate",
                      description=__doc__.split("\n\n")[1])
    p.add_argument("model", type=common.input_file,
                   help="the starting model: a preset or a .toml model file")
    p.add_argument("--measured", nargs="+", required=True, type=common.input_file,
                   metavar="FILE", help="measured FRFs: .npz (frequency_hz, H [n_out, n_in, "
                   "n_f], inputs, outputs, optional coherence) or UFF 58 (.uff/.unv, id1 "
                   "'<output> / <input>'); several tests at once")
    p.add_argument("--parameters", nargs="*", default=[], metavar="NAME",
                   help="parameters to update: strut.k, payload.mass, joint.shear, ... and "
                   "per link link3.k, link3.c, link3.m_t (1-based); none: correlation only")
    p.add_argument("--band", nargs=2, type=common.number_type(), metavar=("FMIN", "FMAX"),
                   default=None, help="compare only in this band, Hz (default the tests')")
    p.add_argument("--modes", nargs="?", const="default", default=None, metavar="STD",
                   help="also fit the paired modes' natural frequencies (relative error, "
                   "MAC >= 0.9 pairs); STD is the identified frequencies' relative "
                   "standard deviation (default 1e-3)")
    common.add_out(p, "hexlin-correlate", "output folder (default hexlin-correlate)")
    common.add_no_plot(p, "write the JSON and TOML only")
    return p


def _correlate(args) -> int:
    """Correlate, update and write the outputs; return the exit status."""
    band = None if args.band is None else common.check_band(args.band)
    out = args.out
    common.check_folder(out)
    from ..correlate import correlate
    from ..description.toml import model_toml

    modes = args.modes == "default"
    if args.modes not in (None, "default"):
        from ..description.validate import parse_number

        modes = parse_number(args.modes, "--modes")
        if not 0 < modes < 1:
            raise ModelError(f"--modes: the frequencies' relative std must lie in (0, 1), "
                             f"got {shown(args.modes)}")
    options = {"modes": modes} if args.parameters else {}
    if modes and not args.parameters:
        raise ModelError("--modes: fits the paired modes while updating; name --parameters")
    result = correlate(args.model, args.measured, args.parameters, band_hz=band, **options)
    updated = result.update.manipulator if result.update else None
    if updated is None:
        from ..correlate.updating import as_base
        updated = as_base(args.model).manipulator
    data = result.to_dict()
    comment = (f"updated by hexlin.correlate from {args.model} and "
               f"{', '.join(str(p) for p in args.measured)}\n"
               f"parameters: {json.dumps(data['parameters'])}")
    writers = [(out / "correlation.json", json_writer(data)),
               (out / "updated.toml", text_writer(model_toml(updated, comment)))]
    if not args.no_plot:
        for k in range(len(result.tests)):
            name = "correlation.png" if k == 0 else f"correlation_{k + 1}.png"
            writers.append((out / name, figure_writer(lambda k=k: result.plot(k))))
        writers.append((out / "mac.png", figure_writer(result.plot_mac)))
    common.write_outputs(writers, deferred=False)
    for name, p in data["parameters"].items():
        std = "undetermined" if p["std"] is None else f"+- {p['std']:.4g}"
        print(f"{name}: {p['initial']:.6g} -> {p['updated']:.6g} {std}")
    print(f"FRF error (median |dB|): {data['frf_error_db']['before']:.3f} before, "
          f"{data['frf_error_db']['after']:.3f} after")
    for m in data["modes"]:
        print(f"mode {m['model_hz']:.4f} Hz (model) / {m['measured_hz']:.4f} Hz (test "
              f"{m['test']}): MAC {m['mac']:.3f}")
    for m in data["mode_residuals"]:
        print(f"mode residual: {m['updated_hz']:.4f} Hz (updated) / {m['measured_hz']:.4f} "
              f"Hz (test {m['test']}), std {100 * m['frequency_std']:.2g} %")
    print(common.wrote(writers, out))
    return 0


run, main = common.entry_points("hexlin.correlate", parser, _correlate)
