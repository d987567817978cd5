"""The reports of ``python -m hexlin.plateau``: text, Markdown, LaTeX or JSON.

:func:`format_report` writes a report of :func:`hexlin.studies.plateau.bipod_report` (the
closed forms of a bipod) or of :func:`hexlin.studies.plateau.model_report` (the
high-frequency limit of any model) in one of :data:`FORMATS`.
"""

from __future__ import annotations

import json

from ..conventions import INPUTS, OUTPUTS, ZERO_DB
from ..symbolic.bipod_names import PARAMETER_DESCRIPTIONS

#: The report formats.
FORMATS = ("text", "markdown", "latex", "json")


def format_report(report: dict, kind: str = "text") -> str:
    """A plateau report as text, Markdown, LaTeX or JSON.

    Parameters
    ----------
    report : dict
        From :func:`hexlin.studies.plateau.bipod_report` (it has ``lambda``; with
        ``high_frequency_limit_db`` added by the command line, when known) or from
        :func:`hexlin.studies.plateau.model_report`.
    kind : str
        One of :data:`FORMATS`.

    Returns
    -------
    str
        The report, ending in a newline.
    """
    return (_BIPOD if "lambda" in report else _LIMIT)[kind](report)


def _plateau_text(report: dict) -> str:
    return "none" if report["lambda"] == 0 else f"{report['plateau_db']:.2f}"


def _g(x, digits: int = 6) -> str:
    return "none" if x is None else f"{x:.{digits}g}"


def _pretty(label: str, expr) -> str:
    import sympy as sp

    return sp.pretty(sp.Eq(sp.Symbol(label), expr, evaluate=False), use_unicode=False)


def _text(report: dict) -> str:
    """A bipod report as plain text (pretty-printed expressions)."""
    from ..symbolic import bipod

    r = bipod.derive()
    lines = [f"Closed-form pin-pin bipod (Sec. 2.3), model '{report['model']}'", "",
             "Parameters"]
    for key, value in report["parameters"].items():
        lines.append(f"  {key:<6} = {value:<12.6g} {report['units'][key]:<7} "
                     f"{PARAMETER_DESCRIPTIONS[key]}")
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


def _markdown(report: dict) -> str:
    """A bipod report as Markdown (tables, LaTeX math in ``$...$``)."""
    lines = [f"# Closed-form pin-pin bipod: {_markdown_text(report['model'])}", "",
             "| parameter | value | unit | meaning |", "|---|---|---|---|"]
    for key, value in report["parameters"].items():
        lines.append(f"| `{key}` | {value:.6g} | {report['units'][key]} | "
                     f"{PARAMETER_DESCRIPTIONS[key]} |")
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


def _latex(report: dict) -> str:
    """A bipod report as a LaTeX ``align*`` block (needs amsmath)."""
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


def _json(report: dict) -> str:
    """A report as JSON (no NaN or Infinity)."""
    return json.dumps(report, indent=1, allow_nan=False) + "\n"


_BIPOD = {"text": _text, "markdown": _markdown, "latex": _latex, "json": _json}


def _worst_lines(report: dict, bullet: str) -> list:
    lines = []
    for kind in ("force", "moment"):
        value = report[f"{kind}_plateau_db"]
        lines.append(f"{bullet}{kind} plateau: none (every {kind} entry is exactly 0)"
                     if value <= ZERO_DB else
                     f"{bullet}{kind} plateau: {value:.2f} dB ({report[f'worst_{kind}_entry']})")
    return lines


def _limit_rows(report: dict):
    """Rows of dB text: ``zero`` for an exact zero, ``~0`` for round-off."""
    import numpy as np

    from ..plot import ROUND_OFF_DB

    db = np.array(report["high_frequency_limit_db"])
    floor = db.max() - ROUND_OFF_DB
    for i, row in enumerate(db):
        yield OUTPUTS[i], ["zero" if x <= ZERO_DB else "~0" if x < floor else f"{x:.2f}"
                           for x in row]


def _limit_text(report: dict) -> str:
    """A high-frequency limit report as plain text."""
    lines = [f"High-frequency limit of H (f -> infinity), model '{report['model']}', "
             f"{report['bc']}, {report['struts']} struts, {report['moments']} moments", "",
             "20 log10 |H_ij| in dB (zero: exactly 0; ~0: round-off, 200 dB below the largest); "
             "rows base force/moment about G, columns payload force/torque", "",
             f"{'':>6}" + "".join(f"{c:>10}" for c in INPUTS)]
    for name, cells in _limit_rows(report):
        lines.append(f"{name:>6}" + "".join(f"{c:>10}" for c in cells))
    lines += ["", *_worst_lines(report, "")]
    return "\n".join(lines) + "\n"


def _limit_markdown(report: dict) -> str:
    """A high-frequency limit report as Markdown."""
    lines = [f"# High-frequency limit of H: {_markdown_text(report['model'])}", "",
             f"{report['bc']}, {report['struts']} struts, {report['moments']} moments; "
             "20 log10 |H_ij| in dB as f -> infinity (zero: exactly 0; ~0: round-off).", "",
             "| base \\ payload | " + " | ".join(INPUTS) + " |",
             "|---|" + "---|" * 6]
    for name, cells in _limit_rows(report):
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", *_worst_lines(report, "- ")]
    return "\n".join(lines) + "\n"


def _limit_latex(report: dict) -> str:
    """A high-frequency limit report as a LaTeX table (dB)."""
    head = " & ".join(["", *[f"$\\mathrm{{{c}}}$" for c in INPUTS]])
    rows = [" & ".join([f"$\\mathrm{{{name}}}$", *cells])
            for name, cells in _limit_rows(report)]
    name = _latex_comment(report["model"])
    return (f"% hexlin.plateau: high-frequency limit of H, model {name}\n"
            f"% {report['bc']}, {report['struts']} struts, {report['moments']} moments; dB\n"
            "\\begin{tabular}{l" + "r" * 6 + "}\n" + head + " \\\\\n\\hline\n"
            + " \\\\\n".join(rows) + " \\\\\n\\end{tabular}\n"
            + "".join(f"% {line}\n" for line in _worst_lines(report, "")))


_LIMIT = {"text": _limit_text, "markdown": _limit_markdown, "latex": _limit_latex,
          "json": _json}


def _markdown_text(text: str) -> str:
    """A model name safe in Markdown: one line, markup characters escaped."""
    text = " ".join(str(text).split())
    return "".join("\\" + c if c in "\\`*_{}[]<>()#+-.!|$" else c for c in text)


def _latex_comment(text: str) -> str:
    """A model name safe in a LaTeX comment line: no line breaks."""
    return " ".join(str(text).split())

