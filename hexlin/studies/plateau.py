"""The high-frequency plateau: the exact limit of H as f -> infinity for any model, and the
closed forms of the planar pin-pin bipod of Sec. 2.3.

For any model, :func:`model_report` gives the exact limit of the 6x6 transfer matrix
(:meth:`hexlin.engines.model.LinearModel.high_frequency_limit`, no frequency grid) in dB
per entry, with the worst force-row and moment-row entries.

For a bipod (two perpendicular pin-pin struts sharing one pin at a point-mass payload,
:func:`bipod_parameters` checks a model is one), :func:`bipod_report` gives the
parameters, ``m_dyn``, ``I_s``, ``lambda`` and the plateau ``20 log10 |lambda|`` in dB,
the transfer functions, the frequency above which the shear path dominates the massless
roll-off and, on request, a lambda = 0 design; :func:`plot_fig3` draws the paper's Fig. 3.
``python -m hexlin.plateau`` (:mod:`hexlin.cli.plateau`) reports both.

SymPy (the closed forms), SciPy (the engines) and Matplotlib are imported in the
functions that use them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..conventions import INPUTS, OUTPUTS, magnitude_db
from ..description.model import STRUT_FIELDS, Manipulator
from ..errors import ModelError, shown
from ..io.files import atomic_write
from ..plot import log_grid, plain_text
from ..symbolic.bipod_names import SHEAR_DOMINANCE_DEFINITION

#: Frequency grid of the Fig. 3 plot (Hz).
FIG3_RANGE_HZ = (0.1, 1000.0)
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
        "plateau_db": float(magnitude_db(lam)),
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


def check_finite(report: dict | None, values: dict) -> None:
    """Refuse parameters whose closed forms overflow double precision.

    Parameters
    ----------
    report : dict or None
        From :func:`bipod_report`; None when it raised OverflowError.
    values : dict
        The parameters it was computed from.

    Raises
    ------
    ModelError
        Naming the most extreme parameter.
    """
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


def with_bipod_parameters(manipulator: Manipulator, values: dict) -> Manipulator:
    """The bipod model with the closed-form parameters ``values`` (overridden ones).

    Parameters
    ----------
    manipulator : Manipulator
        A bipod (:func:`bipod_parameters`).
    values : dict
        The :data:`hexlin.symbolic.bipod.PARAMETERS` (SI).

    Returns
    -------
    Manipulator
        Every link's strut and the payload mass replaced.
    """
    strut = {key: values[key] for key in STRUT_FIELDS}
    links = tuple(dataclasses.replace(link, strut=dataclasses.replace(link.strut, **strut))
                  for link in manipulator.links)
    payload = dataclasses.replace(manipulator.payload, mass=values["m_p"])
    return dataclasses.replace(manipulator, links=links, payload=payload)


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
    log_grid(ax, lw=0.3)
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


