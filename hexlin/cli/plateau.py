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

import dataclasses
import json
import math
import sys

import numpy as np

from ..conventions import BOUNDARY_CONDITIONS, INPUTS, OUTPUTS, ZERO_DB, magnitude_db
from ..description import load_model
from ..description.model import STRUT_FIELDS, Manipulator
from ..description.validate import parse_number
from ..errors import ModelError, shown
from ..io.files import atomic_write, atomic_write_all, figure_writer, output_file, text_writer
from ..plot import plain_text
from ..symbolic import bipod_names
from . import common

# SymPy (the closed forms) and SciPy (the engines) are imported in the functions that use
# them, after the arguments are parsed: --help, --version and argument errors answer
# without loading them.

FORMATS = ("text", "markdown", "latex", "json")

#: Frequency grid of the Fig. 3 plot (Hz).
FIG3_RANGE_HZ = (0.1, 1000.0)

SHEAR_DOMINANCE_DEFINITION = (
    "largest frequency at which |TF_shear| = |TF_ideal|, TF_ideal being the massless-strut "
    "1-DOF bipod with the same k and c; above it the shear reaction alone exceeds the whole "
    "force an ideal bipod would transmit")

_DESCRIPTIONS = {
    "L": "strut length, pin to base joint",
    "k": "axial stiffness",
    "c": "axial viscous damping",
    "eta_t": "top-piece CM, fraction of L from the base joint",
    "m_t": "top-piece mass",
    "I_t": "top-piece transverse inertia about its CM",
    "eta_b": "bottom-piece CM, fraction of L from the base joint",
    "m_b": "bottom-piece mass",
    "I_b": "bottom-piece transverse inertia about its CM",
    "m_p": "payload mass",
}


# ------------------------------------------------------------------------ the model

def bipod_parameters(manipulator: Manipulator) -> dict:
    """The closed-form parameters of a bipod model, after checking it is one.

    Parameters
    ----------
    manipulator : Manipulator
        Exactly two ``pin-pin`` links with the same strut, coincident pins and
        perpendicular directions. The payload enters as a point mass (its mass);
        Sec. 2.3 only covers in-plane translation.

    Returns
    -------
    dict
        ``{name: value}`` for every :data:`hexlin.symbolic.bipod.PARAMETERS` entry.

    Raises
    ------
    ModelError
        Naming the first requirement the model breaks.
    """
    from ..symbolic import bipod

    links = manipulator.links
    if len(links) != 2:
        raise ModelError(f"links: a bipod has exactly two links, got {len(links)}")
    first, second = links
    if first.strut != second.strut:
        field = next(name for name, value in first.strut.to_dict().items()
                     if second.strut.to_dict()[name] != value)
        raise ModelError(f"links[1].{field}: a bipod needs the same strut in both links, got "
                         f"{shown(getattr(second.strut, field))} against "
                         f"{shown(getattr(first.strut, field))} in links[0]")
    tolerance = 1e-9 * first.strut.L
    if not np.allclose(first.pin, second.pin, rtol=0.0, atol=tolerance):
        raise ModelError(f"links[1].pin: a bipod's pins must coincide, got "
                         f"{second.pin.tolist()} against {first.pin.tolist()} in links[0]")
    for i, link in enumerate(links):
        if link.bc != "pin-pin":
            raise ModelError(f"links[{i}].bc: the closed forms of Sec. 2.3 are for pin-pin "
                             f"links, got {shown(link.bc)}")
        if link.joint is not None or link.top_joint is not None:
            raise ModelError(f"links[{i}].joint: the closed forms of Sec. 2.3 are for ideal "
                             "pin-pin joints; remove the compliant joint tables")
    cosine = float(first.direction @ second.direction)
    if abs(cosine) > 1e-9:
        angle = math.degrees(math.acos(max(-1.0, min(1.0, cosine))))
        raise ModelError(f"links: the closed forms of Sec. 2.3 need perpendicular struts, got "
                         f"{angle:.6g} deg between the link directions")
    return bipod.parameters_from_strut(first.strut, manipulator.payload.mass)


# ----------------------------------------------------------------------- the report

def _db(x: float) -> float:
    return float(magnitude_db(x))


def _numeric_tf(expr, values: dict, coefficients: dict):
    import sympy as sp
    from ..symbolic import bipod

    p = bipod.symbols()
    numbers = {p.lam: coefficients["lambda"], p.m_dyn: coefficients["m_dyn"],
               p.k: values["k"], p.c: values["c"]}
    return expr.subs({key: sp.Float(val, 7) for key, val in numbers.items()})


def bipod_report(values: dict, *, alpha: float = 0.0, solve_zero: str | None = None,
                 name: str = "bipod") -> dict:
    """All the numbers and expressions of the plateau report (JSON-ready).

    Parameters
    ----------
    values : dict
        The :data:`hexlin.symbolic.bipod.PARAMETERS` (SI).
    alpha : float
        Input angle from strut 1 towards strut 2 (rad), for the base-joint TF vectors.
    solve_zero : str, optional
        A parameter to solve for so that lambda = 0 (one of
        :data:`hexlin.symbolic.bipod.DESIGN_PARAMETERS`).
    name : str
        Model label.

    Returns
    -------
    dict
        Keys ``model``, ``parameters``, ``units``, ``m_dyn``, ``I_s``, ``lambda``,
        ``plateau_db`` (-400, the exact-zero value, when lambda = 0),
        ``natural_frequency_hz``, ``k_bar``,
        ``c_bar``, ``shear_dominance_hz`` (None when lambda = 0),
        ``shear_dominance_undamped_hz``, ``shear_dominance_definition``, ``alpha``,
        ``high_frequency_limits``, ``tf`` (per TF: ``expr``, ``latex``, ``numeric``,
        ``numeric_latex``) and, when asked, ``lambda_zero``.
    """
    import sympy as sp

    from ..symbolic import bipod

    values = bipod.check_parameters(values)
    coefficients = bipod.coefficients(values)
    lam = coefficients["lambda"]
    ideal = bipod.idealised(values, math.pi / 2, alpha)
    r = bipod.derive()
    tfs = {"axial": r.tf_axial, "shear": r.tf_shear, "total": r.tf_total}
    tf = {}
    for key, expr in tfs.items():
        numeric = _numeric_tf(expr, values, coefficients)
        tf[key] = {"expr": sp.sstr(expr), "latex": sp.latex(expr),
                   "numeric": sp.sstr(numeric), "numeric_latex": sp.latex(numeric)}
    tf["b1"] = {"expr": sp.sstr(list(r.tf_b1)), "latex": sp.latex(r.tf_b1)}
    tf["b2"] = {"expr": sp.sstr(list(r.tf_b2)), "latex": sp.latex(r.tf_b2)}
    m_dyn = coefficients["m_dyn"]
    report = {
        "model": name,
        "parameters": values,
        "units": {key: bipod.unit(key) for key in values},
        "m_dyn": m_dyn,
        "I_s": coefficients["I_s"],
        "lambda": lam,
        "plateau_db": _db(lam),
        "natural_frequency_hz": math.sqrt((lam + 1) * values["k"] / m_dyn) / (2 * math.pi),
        "k_bar": ideal["k_bar"],
        "c_bar": ideal["c_bar"],
        "ideal_natural_frequency_hz": ideal["natural_frequency_hz"],
        "shear_dominance_hz": bipod.shear_dominance_frequency(values),
        "shear_dominance_undamped_hz": bipod.shear_dominance_frequency(values,
                                                                       damped_ideal=False),
        "shear_dominance_definition": SHEAR_DOMINANCE_DEFINITION,
        "alpha": alpha,
        "high_frequency_limits": {"axial": sp.sstr(r.limit_axial),
                                  "shear": sp.sstr(r.limit_shear)},
        "tf": tf,
    }
    if solve_zero is not None:
        design = bipod.solve_lambda_zero(solve_zero, values)
        solved = bipod.coefficients(design.parameters)
        report["lambda_zero"] = {
            "parameter": design.parameter, "value": design.value,
            "unit": bipod.unit(design.parameter), "previous": values[design.parameter],
            "solutions": list(design.solutions), "lambda": design.lam,
            "m_dyn": solved["m_dyn"], "I_s": solved["I_s"],
            "closed_form": [sp.sstr(x) for x in bipod.lambda_zero_solutions(design.parameter)],
        }
    return report


def _check_finite(report: dict, values: dict) -> None:
    """Refuse parameters whose closed forms overflow double precision (``report`` None:
    an OverflowError on the way)."""
    extreme = max(values, key=lambda k: abs(math.log10(values[k])) if values[k] > 0 else 0.0)
    if report is None:
        raise ModelError(f"{extreme}: the closed forms overflow double precision; "
                         f"{extreme} = {values[extreme]:g} is too extreme")
    for key in ("m_dyn", "I_s", "lambda", "plateau_db", "natural_frequency_hz", "k_bar",
                "c_bar", "ideal_natural_frequency_hz"):
        value = report[key]
        if value is not None and not math.isfinite(value):
            raise ModelError(f"{extreme}: the closed forms overflow double precision ({key} "
                             f"is {value}); {extreme} = {values[extreme]:g} is too extreme")


def _plateau_text(report: dict) -> str:
    return "none" if report["lambda"] == 0 else f"{report['plateau_db']:.2f}"


def _g(x, digits: int = 6) -> str:
    return "none" if x is None else f"{x:.{digits}g}"


def _pretty(label: str, expr) -> str:
    import sympy as sp

    return sp.pretty(sp.Eq(sp.Symbol(label), expr, evaluate=False), use_unicode=False)


def format_text(report: dict) -> str:
    """The report as plain text (pretty-printed expressions).

    Parameters
    ----------
    report : dict
        From :func:`bipod_report` (with ``high_frequency_limit_db`` added by
        :func:`run`, when known).

    Returns
    -------
    str
    """
    from ..symbolic import bipod

    r = bipod.derive()
    lines = [f"Closed-form pin-pin bipod (Sec. 2.3), model '{report['model']}'", "",
             "Parameters"]
    for key, value in report["parameters"].items():
        lines.append(f"  {key:<6} = {value:<12.6g} {report['units'][key]:<7} "
                     f"{_DESCRIPTIONS[key]}")
    plateau = _plateau_text(report)
    lines += [
        "", "Results",
        f"  m_dyn   = {report['m_dyn']:<10.6g} kg      m_p + m_t + eta_t m_t + eta_b m_b",
        f"  I_s     = {report['I_s']:<10.6g} kg m^2  I_t + I_b + (m_t eta_t^2 + m_b eta_b^2) L^2",
        f"  lambda  = {report['lambda']:<10.4e} -       m_dyn L^2 / (I_s + (m_p + m_t) L^2) - 1",
        f"  plateau = {plateau:<10} dB      20 log10 |lambda| = lim |TF_shear|, f -> oo",
        f"  f_n     = {report['natural_frequency_hz']:<10.6g} Hz      "
        "sqrt((lambda + 1) k / m_dyn) / (2 pi)",
        f"  massless idealisation: k_bar = {report['k_bar']:.6g} N/m, c_bar = "
        f"{report['c_bar']:.6g} N s/m, f_n = {report['ideal_natural_frequency_hz']:.6g} Hz "
        "(orthogonal struts: the same for every alpha)",
        f"  shear dominance above {_g(report['shear_dominance_hz'])} Hz "
        f"(undamped idealisation: {_g(report['shear_dominance_undamped_hz'])} Hz)",
        f"    definition: {report['shear_dominance_definition']}",
        "", "Transfer functions (force of the base on the bipod per unit input force; "
        f"alpha = {report['alpha']:g} rad)",
        _pretty("TF_axial", r.tf_axial), "", _pretty("TF_shear", r.tf_shear), "",
        _pretty("TF_total", r.tf_total), "",
        f"  TF_axial(s) = {report['tf']['axial']['numeric']}",
        f"  TF_shear(s) = {report['tf']['shear']['numeric']}",
        f"  TF_B1 = {report['tf']['b1']['expr']},  TF_B2 = {report['tf']['b2']['expr']}"
        "  ([x_1, x_2] components)",
        f"  limits f -> oo: TF_axial -> {report['high_frequency_limits']['axial']}, "
        f"TF_shear -> {report['high_frequency_limits']['shear']}",
    ]
    lines += _design_lines(report, "  ")
    return "\n".join(lines) + "\n"


def _design_lines(report: dict, indent: str) -> list:
    design = report.get("lambda_zero")
    if design is None:
        return []
    others = ""
    if len(design["solutions"]) > 1:
        others = " (solutions: " + ", ".join(_g(x) for x in design["solutions"]) + ")"
    return ["", "lambda = 0 design",
            f"{indent}{design['parameter']} = {design['value']:.6g} {design['unit']} "
            f"(was {design['previous']:.6g}){others}",
            f"{indent}lambda = {design['lambda']:.3e}, m_dyn = {design['m_dyn']:.6g} kg, "
            f"I_s = {design['I_s']:.6g} kg m^2",
            f"{indent}closed form: {design['parameter']} = "
            + " or ".join(design["closed_form"])]


def format_markdown(report: dict) -> str:
    """The report as Markdown (tables, LaTeX math in ``$...$``).

    Parameters
    ----------
    report : dict
        From :func:`bipod_report` (with ``high_frequency_limit_db`` added by
        :func:`run`, when known).

    Returns
    -------
    str
    """
    lines = [f"# Closed-form pin-pin bipod: {_markdown_text(report['model'])}", "",
             "| parameter | value | unit | meaning |", "|---|---|---|---|"]
    for key, value in report["parameters"].items():
        lines.append(f"| `{key}` | {value:.6g} | {report['units'][key]} | "
                     f"{_DESCRIPTIONS[key]} |")
    plateau = _plateau_text(report)
    lines += ["", "| result | value | unit |", "|---|---|---|",
              f"| $m_{{dyn}}$ | {report['m_dyn']:.6g} | kg |",
              f"| $I_s$ | {report['I_s']:.6g} | kg m^2 |",
              f"| $\\lambda$ | {report['lambda']:.4e} | - |",
              f"| plateau $20\\log_{{10}}\\lvert\\lambda\\rvert$ | {plateau} | dB |",
              f"| $f_n$ | {report['natural_frequency_hz']:.6g} | Hz |",
              f"| $\\bar k$ | {report['k_bar']:.6g} | N/m |",
              f"| $\\bar c$ | {report['c_bar']:.6g} | N s/m |",
              f"| shear dominance | {_g(report['shear_dominance_hz'])} | Hz |",
              f"| shear dominance (undamped ideal) | "
              f"{_g(report['shear_dominance_undamped_hz'])} | Hz |",
              "", f"Shear dominance: {report['shear_dominance_definition']}.", "",
              "## Transfer functions", ""]
    for key in ("axial", "shear", "total"):
        tf = report["tf"][key]
        lines += [f"$$\\mathrm{{TF}}_\\mathrm{{{key}}}(s) = {tf['latex']} = "
                  f"{tf['numeric_latex']}$$", ""]
    lines += [f"$$\\mathrm{{TF}}_{{B_1}} = {report['tf']['b1']['latex']}, \\quad "
              f"\\mathrm{{TF}}_{{B_2}} = {report['tf']['b2']['latex']}$$"]
    lines += _design_lines(report, "- ")
    return "\n".join(lines) + "\n"


def format_latex(report: dict) -> str:
    """The report as a LaTeX ``align*`` block (needs amsmath).

    Parameters
    ----------
    report : dict
        From :func:`bipod_report` (with ``high_frequency_limit_db`` added by
        :func:`run`, when known).

    Returns
    -------
    str
    """
    import sympy as sp

    from ..symbolic import bipod

    p = bipod.symbols()
    r = bipod.derive()
    rows = []
    def unit(text):
        return "" if text == "-" else f"\\ \\mathrm{{{text.replace(' ', '~')}}}"

    for key, value in report["parameters"].items():
        rows.append(f"{sp.latex(getattr(p, key))} &= {sp.latex(sp.Float(value, 6))}"
                    f"{unit(report['units'][key])}")
    rows += [f"m_{{dyn}} &= {sp.latex(r.m_dyn)} = {sp.latex(sp.Float(report['m_dyn'], 6))}"
             f"{unit('kg')}",
             f"I_{{s}} &= {sp.latex(r.I_s)} = {sp.latex(sp.Float(report['I_s'], 6))}"
             f"{unit('kg m^2')}",
             f"\\lambda &= {sp.latex(r.lam)} = {sp.latex(sp.Float(report['lambda'], 6))}"]
    if report["lambda"] != 0:
        rows.append(f"20 \\log_{{10}} |\\lambda| &= "
                    f"{sp.latex(sp.Float(report['plateau_db'], 5))}\\ \\mathrm{{dB}}")
    for key in ("axial", "shear", "total"):
        tf = report["tf"][key]
        rows.append(f"\\mathrm{{TF}}_\\mathrm{{{key}}}(s) &= {tf['latex']} "
                    f"= {tf['numeric_latex']}")
    rows.append(f"\\mathrm{{TF}}_{{B_1}} &= {report['tf']['b1']['latex']}, \\quad "
                f"\\mathrm{{TF}}_{{B_2}} = {report['tf']['b2']['latex']}")
    def number(value, digits=6):
        return sp.latex(sp.Float(value, digits))

    rows += [f"f_n &= \\frac{{1}}{{2\\pi}}\\sqrt{{\\frac{{(\\lambda + 1) k}}{{m_{{dyn}}}}}} = "
             f"{number(report['natural_frequency_hz'])}{unit('Hz')}",
             f"\\bar k &= {number(report['k_bar'])}{unit('N/m')}, \\quad \\bar c = "
             f"{number(report['c_bar'])}{unit('N s/m')}, \\quad \\bar f_n = "
             f"{number(report['ideal_natural_frequency_hz'])}{unit('Hz')}"]
    if report["shear_dominance_hz"] is not None:
        rows.append(f"f_\\mathrm{{shear}} &= "
                    f"{number(report['shear_dominance_hz'])}\\ \\mathrm{{Hz}}")
    if report["shear_dominance_undamped_hz"] is not None:
        rows.append(f"f_\\mathrm{{shear}}^{{c = 0}} &= "
                    f"{number(report['shear_dominance_undamped_hz'])}\\ \\mathrm{{Hz}}")
    rows.append(f"\\lim_{{f \\to \\infty}} \\mathrm{{TF}}_\\mathrm{{axial}} &= "
                f"{sp.latex(r.limit_axial)}, \\quad "
                f"\\lim_{{f \\to \\infty}} \\mathrm{{TF}}_\\mathrm{{shear}} = "
                f"{sp.latex(r.limit_shear)}")
    design = report.get("lambda_zero")
    if design is not None:
        rows.append(f"{sp.latex(getattr(p, design['parameter']))}\\big|_{{\\lambda = 0}} &= "
                    f"{number(design['value'])}{unit(design['unit'])} "
                    f"\\quad (\\lambda = {number(design['lambda'], 3)}, m_{{dyn}} = "
                    f"{number(design['m_dyn'])}{unit('kg')}, I_s = "
                    f"{number(design['I_s'])}{unit('kg m^2')})")
    header = (f"% hexlin.plateau: closed-form pin-pin bipod (Sec. 2.3), model "
              f"{_latex_comment(report['model'])}\n"
              f"% shear dominance: {report['shear_dominance_definition']}\n")
    return header + "\\begin{align*}\n" + " \\\\\n".join(rows) + "\n\\end{align*}\n"


def format_json(report: dict) -> str:
    """The report as JSON (no NaN or Infinity).

    Parameters
    ----------
    report : dict
        From :func:`bipod_report` (with ``high_frequency_limit_db`` added by
        :func:`run`, when known).

    Returns
    -------
    str
    """
    return json.dumps(report, indent=1, allow_nan=False) + "\n"


FORMATTERS = {"text": format_text, "markdown": format_markdown, "latex": format_latex,
              "json": format_json}


# ------------------------------------------------------------------------ Fig. 3 plot

def plot_fig3(values: dict, path=None, *, title: str | None = None, design: dict | None = None):
    """Fig. 3: axial, shear, total and idealised TFs (dB against Hz, log axis).

    Parameters
    ----------
    values : dict
        The bipod parameters.
    path : path-like, optional
        Write a PNG there (atomically); otherwise only return the figure.
    title : str, optional
        Figure title.
    design : dict, optional
        The parameters of a lambda = 0 design; its total TF is drawn too.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..symbolic import bipod

    f = np.logspace(math.log10(FIG3_RANGE_HZ[0]), math.log10(FIG3_RANGE_HZ[1]), 2000)
    tf = bipod.transfer_functions(values, f)

    db = magnitude_db

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.semilogx(f, db(tf["ideal_undamped"]), "k:", label="F-F, idealised (massless, c = 0)")
    ax.semilogx(f, db(tf["axial"]), "b-", lw=1, label=r"$F_{in}-F_{axial}$")
    ax.semilogx(f, db(tf["shear"]), "r-", lw=1, label=r"$F_{in}-F_{shear}$")
    ax.semilogx(f, db(tf["total_magnitude"]), "--", color="navy", lw=2.5,
                label=r"$F_{in}-F_{total}$")
    if design is not None:
        solved = bipod.transfer_functions(design, f)
        ax.semilogx(f, db(solved["total_magnitude"]), "-", color="green", lw=1.5,
                    label=r"$F_{in}-F_{total}$, $\lambda = 0$ design")
    ax.set(xlim=FIG3_RANGE_HZ, ylim=(-120, 60), xlabel="Frequency (Hz)",
           ylabel="Magnitude (dB)", title=None if title is None else plain_text(title))
    ax.grid(True, which="both", lw=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    if path is not None:
        try:
            atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
        finally:
            plt.close(fig)
    return fig


# ------------------------------------------------------------- any model: the limit

def model_report(manipulator: Manipulator, joint_moments: bool = True) -> dict:
    """The high-frequency limit of H for any model (JSON-ready).

    Parameters
    ----------
    manipulator : Manipulator
        Any model ``linearize`` accepts (ideal or compliant joints).
    joint_moments : bool
        Physical total base moment (True) or the paper's printed mu_r,G (False).

    Returns
    -------
    dict
        ``model``, ``bc``, ``struts``, ``moments``, ``rows``, ``columns``,
        ``high_frequency_limit`` (6x6, real: the feedthrough is real),
        ``high_frequency_limit_db`` (6x6, ``20 log10 |H_ij(f -> oo)|``, exact zeros -400),
        ``force_plateau_db`` / ``moment_plateau_db`` (the largest entry of the force and
        moment rows) and ``worst_force_entry`` / ``worst_moment_entry`` (``"H15"``).
    """
    from ..engines import linearize

    model = linearize(manipulator, joint_moments=joint_moments)
    limit = model.high_frequency_limit()
    db = magnitude_db(limit)
    bcs = manipulator.bcs
    report = {
        "model": manipulator.name,
        "bc": ("compliant" if manipulator.has_compliant_joints
               else bcs[0] if len(bcs) == 1 else "mixed"),
        "struts": ("massless" if all(link.strut.is_massless for link in manipulator.links)
                   else "real"),
        "moments": "physical" if joint_moments else "axial",
        "rows": [f"base {o}" for o in OUTPUTS], "columns": [f"payload {i}" for i in INPUTS],
        "high_frequency_limit": limit.tolist(),
        "high_frequency_limit_db": db.tolist(),
    }
    for label, rows in (("force", slice(0, 3)), ("moment", slice(3, 6))):
        block = db[rows]
        i, j = np.unravel_index(int(np.argmax(block)), block.shape)
        report[f"{label}_plateau_db"] = float(block[i, j])
        report[f"worst_{label}_entry"] = f"H{i + 1 + rows.start}{j + 1}"
    return report


def _worst_lines(report: dict, bullet: str) -> list:
    lines = []
    for kind in ("force", "moment"):
        value = report[f"{kind}_plateau_db"]
        lines.append(f"{bullet}{kind} plateau: none (every {kind} entry is exactly 0)"
                     if value <= ZERO_DB else
                     f"{bullet}{kind} plateau: {value:.2f} dB ({report[f'worst_{kind}_entry']})")
    return lines


#: Entries this far (dB) below the largest one are round-off of a symmetric zero.
ROUND_OFF_DB = 200.0


def _limit_rows(report: dict):
    """Rows of dB text: ``zero`` for an exact zero, ``~0`` for round-off."""
    db = np.array(report["high_frequency_limit_db"])
    floor = db.max() - ROUND_OFF_DB
    for i, row in enumerate(db):
        yield OUTPUTS[i], ["zero" if x <= ZERO_DB else "~0" if x < floor else f"{x:.2f}"
                           for x in row]


def format_limit_text(report: dict) -> str:
    """The high-frequency limit report as plain text.

    Parameters
    ----------
    report : dict
        From :func:`model_report`.

    Returns
    -------
    str
    """
    lines = [f"High-frequency limit of H (f -> infinity), model '{report['model']}', "
             f"{report['bc']}, {report['struts']} struts, {report['moments']} moments", "",
             "20 log10 |H_ij| in dB (zero: exactly 0; ~0: round-off, 200 dB below the largest); "
             "rows base force/moment about G, columns payload force/torque", "",
             f"{'':>6}" + "".join(f"{c:>10}" for c in INPUTS)]
    for name, cells in _limit_rows(report):
        lines.append(f"{name:>6}" + "".join(f"{c:>10}" for c in cells))
    lines += ["", *_worst_lines(report, "")]
    return "\n".join(lines) + "\n"


def format_limit_markdown(report: dict) -> str:
    """The high-frequency limit report as Markdown.

    Parameters
    ----------
    report : dict
        From :func:`model_report`.

    Returns
    -------
    str
    """
    lines = [f"# High-frequency limit of H: {_markdown_text(report['model'])}", "",
             f"{report['bc']}, {report['struts']} struts, {report['moments']} moments; "
             "20 log10 |H_ij| in dB as f -> infinity (zero: exactly 0; ~0: round-off).", "",
             "| base \\ payload | " + " | ".join(INPUTS) + " |",
             "|---|" + "---|" * 6]
    for name, cells in _limit_rows(report):
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", *_worst_lines(report, "- ")]
    return "\n".join(lines) + "\n"


def format_limit_latex(report: dict) -> str:
    """The high-frequency limit report as a LaTeX table (dB).

    Parameters
    ----------
    report : dict
        From :func:`model_report`.

    Returns
    -------
    str
    """
    head = " & ".join(["", *[f"$\\mathrm{{{c}}}$" for c in INPUTS]])
    rows = [" & ".join([f"$\\mathrm{{{name}}}$", *cells])
            for name, cells in _limit_rows(report)]
    name = _latex_comment(report["model"])
    return (f"% hexlin.plateau: high-frequency limit of H, model {name}\n"
            f"% {report['bc']}, {report['struts']} struts, {report['moments']} moments; dB\n"
            "\\begin{tabular}{l" + "r" * 6 + "}\n" + head + " \\\\\n\\hline\n"
            + " \\\\\n".join(rows) + " \\\\\n\\end{tabular}\n"
            + "".join(f"% {line}\n" for line in _worst_lines(report, "")))


LIMIT_FORMATTERS = {"text": format_limit_text, "markdown": format_limit_markdown,
                    "latex": format_limit_latex, "json": format_json}


def _markdown_text(text: str) -> str:
    """A model name safe in Markdown: one line, markup characters escaped."""
    text = " ".join(str(text).split())
    return "".join("\\" + c if c in "\\`*_{}[]<>()#+-.!|$" else c for c in text)


def _latex_comment(text: str) -> str:
    """A model name safe in a LaTeX comment line: no line breaks."""
    return " ".join(str(text).split())


# ------------------------------------------------------------------------------ CLI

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
        "values. Shear dominance frequency: " + SHEAR_DOMINANCE_DEFINITION + ". Errors: one "
        "line on stderr, exit status 2.")
    parser.add_argument("model", nargs="?", default="bipod", type=common.input_file,
                        help="a preset name (default: bipod, the Table 2 bipod) or a TOML "
                        "file; the closed forms need exactly two pin-pin links, the same "
                        "strut, coincident pins and perpendicular directions")
    group = parser.add_argument_group("bipod parameters (override the model's values)")
    for key in bipod_names.PARAMETERS:
        group.add_argument(f"--{key}", metavar="VALUE", default=None,
                           help=f"{_DESCRIPTIONS[key]} ({bipod_names.UNITS[key]})")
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


def _with_values(manipulator: Manipulator, values: dict) -> Manipulator:
    """The bipod model with the (overridden) closed-form parameters."""
    strut = {key: values[key] for key in STRUT_FIELDS}
    links = tuple(dataclasses.replace(link, strut=dataclasses.replace(link.strut, **strut))
                  for link in manipulator.links)
    payload = dataclasses.replace(manipulator.payload, mass=values["m_p"])
    return dataclasses.replace(manipulator, links=links, payload=payload)


def run(argv=None) -> int:
    """Parse ``argv``, build the report, write it (and the PNG); return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int

    Raises
    ------
    ModelError
        For any invalid input.
    """
    args = _parser().parse_args(argv)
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
        report = model_report(manipulator, joint_moments)
        text = LIMIT_FORMATTERS[args.format](report)
        figure = None
    else:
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
        _check_finite(report, values)
        limit = model_report(_with_values(manipulator, values), joint_moments)
        report["high_frequency_limit_db"] = limit["high_frequency_limit_db"]
        text = FORMATTERS[args.format](report)
        figure = None
        if args.png is not None:
            design = None
            if args.solve_zero is not None:
                design = dict(values, **{args.solve_zero: report["lambda_zero"]["value"]})
            figure = plot_fig3(values, None, title=f"{manipulator.name[:60]}: lambda = "
                                                   f"{report['lambda']:.4g}", design=design)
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


def main(argv=None) -> int:
    """Command-line entry point; returns the exit status (0, or 2 on bad input).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
    """
    return common.main("hexlin.plateau", run, argv)
