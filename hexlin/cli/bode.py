"""``python -m hexlin.bode [MODEL]``: the 6x6 transfer matrix of a manipulator.

Writes ``bode.png`` (magnitude in dB against Hz), ``bode.csv`` and ``bode.json`` to the
output folder and prints the natural-frequency table. See ``--help``.
"""

from __future__ import annotations

import argparse
import csv
import io as _stringio
import math
import sys
from typing import TYPE_CHECKING

from .. import __version__
from ..conventions import (BOUNDARY_CONDITIONS, DIAGONAL, INPUT_GROUPS, INPUTS, OUTPUT_GROUPS,
                           OUTPUTS, frequency_grid, magnitude_db, parse_entry, refine_peaks,
                           resonance_grid)
from ..description import PRESETS
from ..errors import ModelError, shown
from ..io.files import atomic_write_all, figure_writer, json_writer, text_writer
from . import common

if TYPE_CHECKING:
    import numpy as np

# NumPy, the model files, the engines (SciPy) and the figures (Matplotlib) are imported in
# the functions that use them, after the arguments are parsed: --help, --version and
# argument errors answer without loading them.

DEFAULT_MODEL = "hexapod2"


def build_parser() -> common.Parser:
    """The command-line interface (also used to document it)."""
    parser = common.Parser(
        prog="python -m hexlin.bode",
        description="Transfer matrix H(f) from payload force/torque (body frame) to base "
                    "force and moment about G (space frame) of a hexapod or any parallel "
                    "manipulator; writes bode.png, bode.csv and bode.json and prints the "
                    "natural frequencies.")
    parser.add_argument(
        "model", nargs="?", default=None, type=common.input_file,
        help=f"a preset ({', '.join(PRESETS)}) or a .toml model file; default: the paper's "
             f"conic {DEFAULT_MODEL} analysed with both boundary conditions")
    parser.add_argument(
        "--bc", choices=[*BOUNDARY_CONDITIONS, "both", "model"], default=None,
        help="boundary condition of every link: pin-slider (planar base joints), pin-pin "
             "(spherical base joints), both (one run each, overlaid) or model (as the model "
             "says); default: both without MODEL, model with one")
    parser.add_argument(
        "--speed-rpm", type=common.number_type(), default=None, metavar="N",
        help="linearise with every rotor ([[rotors]] tables) at N rpm instead of its "
             "speed_rpm; bode.json then has rotor_speed_rpm and the gyroscopic natural "
             "frequencies at that speed")
    parser.add_argument("--massless", action="store_true",
                        help="massless struts (m_t = m_b = I_t = I_b = 0) instead of real ones")
    parser.add_argument("--fmin", type=common.number_type(), default=0.1,
                        help="lowest frequency, Hz (default 0.1)")
    parser.add_argument("--fmax", type=common.number_type(), default=1000.0,
                        help="highest frequency, Hz (default 1000)")
    parser.add_argument("--points", type=common.number_type(integer=True), default=400,
                        help="number of log-spaced frequencies from fmin to fmax, both "
                             "included (default 400); " + common.BASE_POINTS_HELP)
    parser.add_argument(
        "--inputs", default="payload_wrench", metavar="GROUP[,GROUP]",
        help="input signal groups or single signals (default payload_wrench); groups: "
             f"{', '.join(INPUT_GROUPS)}; base_motion is a displacement")
    parser.add_argument(
        "--outputs", default="base_wrench", metavar="GROUP[,GROUP]",
        help="output signal groups or single signals (default base_wrench); groups: "
             f"{', '.join(OUTPUT_GROUPS)}")
    parser.add_argument(
        "--entries", default="diag",
        help="H entries to plot: 'diag' (default), 'all', 1-based row-column pairs "
             "such as '11,33,15' (row = output, column = input; for the default plant base "
             "Fx Fy Fz Mx My Mz and payload Fx Fy Fz Tx Ty Tz), or OUTPUT/INPUT signal "
             "names such as 'payload_z/base_z'")
    parser.add_argument(
        "--moments", choices=["physical", "axial"], default="physical",
        help="base moment about G: 'physical' (default) includes the planar joints' "
             "reaction couples; 'axial' is the paper's printed mu_r,G (moments of the axial "
             "forces only)")
    parser.add_argument(
        "--validate", type=common.number_type(integer=True), default=0, metavar="N",
        help="also integrate the nonlinear equations (ramped sine, Sec. 5.1) at N "
             "log-spaced frequencies from fmin to fmax for every plotted entry; the points "
             "are drawn as markers, added to bode.json under 'validation' and written to "
             "bode_validation.csv (Ctrl-C keeps the points already computed)")
    common.add_base(parser, "; then --inputs takes payload_wrench, structure_force and "
                    "--outputs base_wrench, structure_acceleration, structure_motion, "
                    "payload_motion, payload_acceleration; example:NAME for a shipped example "
                    "file (--list-examples)")
    parser.add_argument(
        "--phase", action=argparse.BooleanOptionalAction, default=None,
        help="draw (--phase) or leave out (--no-phase) the phase panels below the "
             "magnitudes in bode.png; default: drawn for up to 3 entries")
    parser.add_argument("--geometry", action="store_true",
                        help="also draw the model in 3D (geometry.png): payload CM, pins, base "
                             "joints, struts; struts pointing away from the base in red")
    common.add_no_plot(parser, "write bode.json and bode.csv only, no bode.png (most of a "
                       "run's time is drawing it); a bode.png of an earlier run in --out is "
                       "left as it is")
    common.add_out(parser, "hexlin-output", "output folder (default ./hexlin-output); "
                   "bode.json, bode.csv and bode.png are written there")
    return parser


def parse_entries(text: str, outputs=None, inputs=None):
    """Parse ``--entries``: 'diag', 'all', 1-based pairs like '11,33' or signal names.

    Parameters
    ----------
    text : str
        The option's value; pairs of names are written ``OUTPUT/INPUT``.
    outputs, inputs : sequence of str, optional
        The plotted response's signal names (default: today's 6x6 H).

    Returns
    -------
    list of tuple
        1-based (row, column) pairs, without duplicates.
    """
    default = outputs is None
    outputs = list(outputs or [f"base_{c}" for c in OUTPUTS])
    inputs = list(inputs or [f"payload_{c}" for c in INPUTS])
    text = text.strip()
    if text.lower() == "diag":
        return (list(DIAGONAL) if default else
                [(i, i) for i in range(1, min(len(outputs), len(inputs)) + 1)])
    if text.lower() == "all":
        return [(i, j) for i in range(1, len(outputs) + 1) for j in range(1, len(inputs) + 1)]
    entries = []
    for item in text.split(","):
        item = item.strip()
        if "/" in item:
            out, _, inp = (x.strip() for x in item.partition("/"))
            for name, names, what in ((out, outputs, "output"), (inp, inputs, "input")):
                if name not in names:
                    shown = ", ".join(names) if len(names) <= 12 else \
                        ", ".join(names[:12]) + ", ..."
                    raise ModelError(f"--entries: {name[:40]!r} is not an {what} of this "
                                     f"plot (valid: {shown})")
            entry = (outputs.index(out) + 1, inputs.index(inp) + 1)
        else:
            try:
                entry = parse_entry(item) if default else _digit_pair(item, outputs, inputs)
            except ModelError:
                raise ModelError(f"--entries: {item[:40]!r} is not a row-column pair like "
                                 "11 or 15 (digits 1-6 for the default plant) nor "
                                 "OUTPUT/INPUT names; or use 'diag' or 'all'") from None
        if entry not in entries:
            entries.append(entry)
    return entries


def _digit_pair(item: str, outputs, inputs):
    text = item.upper().removeprefix("H")
    if len(text) == 2 and text.isdigit():
        i, j = int(text[0]), int(text[1])
        if 1 <= i <= len(outputs) and 1 <= j <= len(inputs):
            return i, j
    raise ModelError(item)


def analyse(manipulator, frequency_hz, joint_moments=True, inputs=None, outputs=None,
            base=None) -> dict:
    """One run: linear model, H on the grid and natural frequencies, as a JSON-ready dict.

    Parameters
    ----------
    manipulator : Manipulator
    frequency_hz : ndarray
        Frequency grid (Hz).
    joint_moments : bool
        Physical total base moment (True) or the paper's printed definition (False).
    inputs, outputs : str or list of str, optional
        Signal groups or names (default payload_wrench to base_wrench).
    base : hexlin.structure.Structure or hexlin.structure.CoupledSystem, optional
        The structure the base stands on (None: rigid ground), or this manipulator
        already coupled to it. On a structure the result also has ``peaks``: each
        entry's largest ``|H|``, located between the grid points
        (:func:`hexlin.conventions.refine_peaks`).

    Returns
    -------
    dict
        The ``bode.json`` keys, plus private ``_response`` and ``_modes`` objects.
    """
    from ..engines import linearize
    from ..engines.coupled import CoupledSystem

    if isinstance(base, CoupledSystem):
        system, model = base, base.model
    else:
        model = linearize(manipulator, joint_moments=joint_moments)
        if base is None:
            system = model
        else:
            from ..structure import couple

            system = couple(model, base)
    response = system.transfer_matrix(frequency_hz, inputs=inputs, outputs=outputs)
    manipulator = model.manipulator
    run = {
        "bc": _run_bc(manipulator),
        "struts": "massless" if all(link.strut.is_massless for link in manipulator.links)
        else "real",
        **response.to_dict(),
    }
    if system is model:
        return {**run, "natural_frequencies_hz": sorted(model.natural_frequencies().tolist()),
                "model": manipulator.to_dict(), "_response": response,
                "_modes": model.modes()}
    frf = system.structure.kind == "frf"  # no poles from FRFs
    modes = None if frf else system.modes()
    return {**run,
            "natural_frequencies_hz": [] if frf else system.natural_frequencies().tolist(),
            "damping_ratios": [] if frf else system.damping_ratios().tolist(),
            "rigid_base_natural_frequencies_hz": sorted(model.natural_frequencies().tolist()),
            "peaks": _peaks(system, response, inputs, outputs),
            "structure": system.structure.to_dict(),
            "model": manipulator.to_dict(),
            "_response": response,
            "mode_energy": None if modes is None else modes.to_dict(),
            "_modes": modes}


def _run_bc(manipulator) -> str:
    bcs = manipulator.bcs
    return ("compliant" if manipulator.has_compliant_joints
            else (bcs[0] if len(bcs) == 1 else "mixed"))


def coupled_grid(systems, fmin: float, fmax: float, points: int) -> np.ndarray:
    """The frequency grid of ``--base``: the log grid and, for every coupled mode of
    every system in the band, the points of :func:`hexlin.conventions.resonance_grid`.

    Parameters
    ----------
    systems : sequence of hexlin.structure.CoupledSystem
        One a boundary condition (they share one grid: one ``frequency_hz`` column).
    fmin, fmax : float
        The band (Hz).
    points : int
        Points of the log grid.

    Returns
    -------
    ndarray
        Sorted frequencies (Hz); the log grid alone for FRF structures (no poles).
    """
    import numpy as np

    fn, zeta = [], []
    for system in systems:
        if system.structure.kind != "frf":
            fn.append(system.natural_frequencies())
            zeta.append(system.damping_ratios())
    return resonance_grid(fmin, fmax, points, np.concatenate(fn or [[]]),
                          np.concatenate(zeta or [[]]))


def _peaks(system, response, inputs, outputs) -> list:
    """Per entry its largest |H| in the band, located between the grid points."""
    import numpy as np

    n_out, n_in = len(response.outputs), len(response.inputs)

    def magnitude(f):
        H = system.transfer_matrix(f, inputs=inputs, outputs=outputs, method="solve").H
        return np.abs(H).reshape(len(f), -1)

    where, peak = refine_peaks(magnitude, response.frequency_hz,
                               np.abs(response.H).reshape(len(response.frequency_hz), -1))
    db = magnitude_db(peak)
    return [{"output": response.outputs[i], "input": response.inputs[j],
             "frequency_hz": float(where[i * n_in + j]), "db": float(db[i * n_in + j])}
            for i in range(n_out) for j in range(n_in)]


def _csv_text(runs) -> str:
    buffer = _stringio.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    prefix = len(runs) > 1
    header = ["frequency_hz"]
    columns = []
    default = runs[0]["outputs"] == [f"base_{c}" for c in OUTPUTS] and \
        runs[0]["inputs"] == [f"payload_{c}" for c in INPUTS]
    for run in runs:
        for i, out in enumerate(run["outputs"]):
            for j, inp in enumerate(run["inputs"]):
                name = f"H{i + 1}{j + 1}" if default else f"{out}/{inp}"
                tag = f"{run['bc'].replace('-', '_')}_{name}" if prefix else name
                header += [f"{tag}_db", f"{tag}_phase_deg"]
                columns += [run["H_db"][i][j], run["H_phase_deg"][i][j]]
    writer.writerow(header)
    for k, f in enumerate(runs[0]["frequency_hz"]):
        writer.writerow([repr(f)] + [repr(c[k]) for c in columns])
    return buffer.getvalue()


def _public(run: dict) -> dict:
    return {k: v for k, v in run.items() if not k.startswith("_")}


def _bode(args) -> int:
    """Analyse, write the outputs; return the exit status."""
    if args.no_plot and args.geometry:
        raise ModelError("--geometry: draws geometry.png, and --no-plot draws no figure; "
                         "leave out one of them")
    grid = frequency_grid(args.fmin, args.fmax, args.points)  # the contract on rigid ground
    if args.validate < 0:
        raise ModelError(f"--validate: must be an integer >= 0, got {shown(args.validate)}")
    manipulator = _load(args)
    variants = manipulator.bc_variants(args.bc or ("both" if args.model is None else "model"),
                                       "--bc")
    joint_moments = args.moments == "physical"
    if args.base is not None:
        runs, structure, truncation = _on_structure(args, variants)
    else:
        runs = [analyse(m, grid, joint_moments, inputs=args.inputs, outputs=args.outputs)
                for m in variants]
        structure = truncation = None
    default = args.inputs == "payload_wrench" and args.outputs == "base_wrench"
    entries = (parse_entries(args.entries) if default else
               parse_entries(args.entries, runs[0]["outputs"], runs[0]["inputs"]))
    if args.validate and not default:
        raise ModelError("--validate: the time-domain check covers the default plant only "
                         "(payload_wrench to base_wrench); leave out --inputs/--outputs")
    markers, validation, interrupted = _time_domain(args, variants, runs, entries,
                                                    joint_moments)
    document = _document(args, runs, default, truncation, validation)
    on = f" on {structure.name}" if structure is not None else ""
    labels = [f"{manipulator.name}{on}, {r['bc']}, {runs[0]['struts']} struts" for r in runs]

    def figure():
        from ..plot import curve_styles, plot_transfer_matrix

        return plot_transfer_matrix([r["_response"] for r in runs], entries=entries,
                                    labels=labels, markers=markers, phase=args.phase,
                                    styles=curve_styles([manipulator.name] * len(runs),
                                                        [r["bc"] for r in runs]),
                                    title=f"{manipulator.name}{on}: |H| ({args.moments} "
                                    "moments about G)" if default else f"{manipulator.name}"
                                    f"{on}: {args.outputs} per {args.inputs}")

    out = args.out
    common.check_folder(out)
    writers = [] if args.no_plot else [(out / "bode.png", figure_writer(figure))]
    writers.append((out / "bode.csv", text_writer(_csv_text(runs))))
    if args.geometry:
        writers.append((out / "geometry.png", figure_writer(variants[0].plot)))
    if args.validate:
        writers.append((out / "bode_validation.csv", text_writer(_validation_csv(validation))))
    writers.append((out / "bode.json", json_writer(document)))
    with common.deferred_interrupts():  # the computed points are written whole
        atomic_write_all(writers)
        stale = out / "bode_validation.csv"
        if not args.validate and stale.exists():  # from an earlier --validate run
            stale.unlink()
    _print_summary(args, manipulator.name + on, runs, labels)
    if interrupted:
        print("hexlin.bode: interrupted: the time-domain points computed so far were written",
              file=sys.stderr)
        return 130
    return 0


def _load(args):
    """The model of the command line: massless struts, rotors at ``--speed-rpm``."""
    from ..description import load_model

    manipulator = load_model(args.model or DEFAULT_MODEL)
    if args.massless:
        manipulator = manipulator.massless()
    if args.speed_rpm is not None:
        if not math.isfinite(args.speed_rpm):
            raise ModelError(f"--speed-rpm: must be a finite speed (rpm), got "
                             f"{shown(args.speed_rpm)}")
        if not manipulator.rotors:
            raise ModelError(f"--speed-rpm: the model {shown(manipulator.name)} has no rotors "
                             "([[rotors]] tables)")
        manipulator = manipulator.at_speed(args.speed_rpm)
    return manipulator


def _on_structure(args, variants):
    """``--base``: the runs of every variant coupled to the structure, on the grid of
    :func:`coupled_grid`; returns (runs, structure, truncation)."""
    from ..structure import load_structure

    if args.moments != "physical":
        raise ModelError("--moments: a structure is loaded by the physical base moment; "
                         "leave out --moments axial with --base")
    if args.validate:
        raise ModelError("--validate: the time-domain check covers the rigid base only; "
                         "leave it out with --base")
    from ..engines import linearize
    from ..structure import check_modes, couple

    structure = load_structure(args.base)
    truncation = check_modes(structure, (args.fmin, args.fmax))
    systems = [couple(linearize(m), structure) for m in variants]
    grid = coupled_grid(systems, args.fmin, args.fmax, args.points)
    runs = [analyse(m, grid, True, inputs=args.inputs, outputs=args.outputs, base=system)
            for m, system in zip(variants, systems)]
    return runs, structure, truncation


def _time_domain(args, variants, runs, entries, joint_moments):
    """``--validate``: the plot's markers, the records of bode.json and whether every
    point was computed (Ctrl-C keeps those done)."""
    interrupted = False
    markers, validation = [], []
    if not args.validate:
        return markers, validation, interrupted
    import numpy as np

    from ..plot import curve_styles

    points = (frequency_grid(args.fmin, args.fmax, args.validate) if args.validate > 1
              else np.array([math.sqrt(args.fmin * args.fmax)]))
    for k, (m, r) in enumerate(zip(variants, runs)):
        records, complete = _validate(m, points, entries, joint_moments)
        interrupted = interrupted or not complete
        for record in records:
            record["bc"] = r["bc"]
        validation += records
        for i, j in entries:
            mine = [x for x in records if x["entry"] == f"H{i}{j}"]
            markers.append({"entry": (i, j), "frequency_hz": [x["frequency_hz"] for x in mine],
                            "db": [x["time_db"] for x in mine],
                            "label": f"time domain, {r['bc']}", "response": k,
                            "marker": curve_styles([""], [r["bc"]])[0]["marker"]})
    return markers, validation, interrupted


def _document(args, runs, default: bool, truncation, validation) -> dict:
    """The contents of bode.json."""
    document = _public(runs[0])
    document.update({
        "rows": ([f"base {o}" for o in OUTPUTS] if default else runs[0]["outputs"]),
        "columns": ([f"payload {i}" for i in INPUTS] if default else runs[0]["inputs"]),
        "moments": args.moments, "hexlin_version": __version__})
    if args.speed_rpm is not None:
        document["rotor_speed_rpm"] = args.speed_rpm
    if args.base is not None:
        document["base"] = "structure"
        document["truncation"] = truncation
    if len(runs) > 1:
        keys = ("H_db", "H_phase_deg", "natural_frequencies_hz", "model") + (
            ("mode_energy", "peaks") if args.base is not None else ())
        document["alternatives"] = {r["bc"]: {k: r[k] for k in keys} for r in runs[1:]}
    if args.validate:
        document["validation"] = validation
    return document


def _print_summary(args, name: str, runs, labels) -> None:
    """The natural-frequency tables and where the outputs are."""
    out = args.out
    print(f"Analysed {name}: {', '.join(r['bc'] for r in runs)} "
          f"({runs[0]['struts']} struts, {args.moments} moments)")
    for r, label in zip(runs, labels):
        print(f"Natural frequencies: {label}")
        if args.speed_rpm is not None:  # the modes' table is the non-spinning one
            print(f"at {args.speed_rpm:g} rpm (gyroscopic, Hz): " + ", ".join(
                f"{f:.4f}" for f in r["natural_frequencies_hz"]))
        elif "rigid_base_natural_frequencies_hz" not in r:
            print(r["_modes"].table())
        else:  # on a structure: the coupled modes, then the same isolator on rigid ground
            print(r["_modes"].table() if r["_modes"] is not None
                  else "(an frf structure: no coupled poles)")
            print("(rigid base: " + ", ".join(
                f"{f:.4f}" for f in r["rigid_base_natural_frequencies_hz"]) + " Hz)")
    print(f"Wrote {out / 'bode.json'}, {out / 'bode.csv'}"
          + ("" if args.no_plot else f" and {out / 'bode.png'}"))


def _validate(manipulator, frequency_hz, entries, joint_moments):
    """Time-domain points of ``entries``; returns (records, complete)."""
    from ..conventions import entry_signals
    from ..timedomain import validate

    result = validate(manipulator, frequency_hz, sorted({j for _, j in entries}),
                      outputs=sorted({i for i, _ in entries}), joint_moments=joint_moments)
    return result.records([entry_signals((i, j)) for i, j in entries]), result.complete


def _validation_csv(records) -> str:
    buffer = _stringio.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["bc", "entry", "frequency_hz", "time_db", "linear_db"])
    for r in records:
        writer.writerow([r["bc"], r["entry"], repr(r["frequency_hz"]), repr(r["time_db"]),
                         repr(r["linear_db"])])
    return buffer.getvalue()


run, main = common.entry_points("hexlin.bode", build_parser, _bode)
