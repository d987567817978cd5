"""Campbell diagrams: natural frequencies over rotor speed, whirl, and harmonic crossings.

A rotor's angular momentum splits each rocking pair of the payload into a forward whirl
(turning with the spin, rising with speed towards the nutation frequency ``h / I_t``) and
a backward whirl (falling towards zero). :func:`campbell` follows every undamped
gyroscopic natural frequency over a sweep of speeds (every rotor at the same speed), labels
each ``forward``, ``backward`` or ``none`` (:func:`hexlin.engines.spinning.whirl_labels`)
and finds where each harmonic line ``f = h |speed| / 60`` crosses each mode: in closed
form, one small Hermitian eigenproblem per harmonic
(:func:`hexlin.engines.spinning.harmonic_speeds`), or by root finding between the samples
when a rotor that is not swept turns (never the nearest sample).

The gyroscopic term is linear in the speed, so nothing is linearised again per speed:
the whole sweep is solved in the modes at rest (:func:`hexlin.engines.spinning.campbell_modes`).
A term of rank two (one rotor, or rigid rotors whose momenta add up to one) has the
frequencies as counted roots of a scalar equation and the mode vectors in closed form
(:func:`hexlin.engines.rank_two.proportional_modes`); any other, one batched reduction of
a real skew-symmetric matrix (:func:`hexlin.engines.gyroscopic.gyroscopic_modes`).

Examples
--------
>>> import dataclasses, hexlin
>>> from hexlin.description.rotors import Rotor
>>> man = dataclasses.replace(hexlin.preset("hexapod2"),
...                           rotors=(Rotor(name="RW1", polar_inertia=0.05),))
>>> diagram = hexlin.campbell(man, [0.0, 1000.0, 2000.0], harmonics=[1])
>>> diagram.natural_frequencies_hz.shape
(3, 6)
"""

from __future__ import annotations

import math
import sys
import types
from dataclasses import dataclass, field

import numpy as np

from ..description.model import Manipulator
from ..description.validate import real_array
from ..errors import ModelError, shown

#: Whirl labels and their colours in :meth:`CampbellDiagram.plot`.
WHIRL_COLOURS = {"forward": "tab:red", "backward": "tab:blue", "none": "0.45"}


@dataclass(frozen=True)
class CampbellDiagram:
    """Natural frequencies over speed, their whirl, and the harmonic crossings.

    Attributes
    ----------
    speed_rpm : ndarray, shape (n_s,)
        Speed of every rotor (rpm), ascending.
    natural_frequencies_hz : ndarray, shape (n_s, n)
        Undamped gyroscopic natural frequencies (Hz), ascending at each speed.
    whirl : ndarray of str, shape (n_s, n)
        ``forward``, ``backward`` or ``none``.
    harmonics : tuple of float
        The harmonic orders ``h`` of the lines ``f = h |speed| / 60``.
    crossings : list of dict
        ``{"harmonic", "mode", "speed_rpm", "frequency_hz"}``: harmonic line ``harmonic``
        meets the ``mode``-th natural frequency (1-based, ascending) at that speed.
    label : str
        The model's name.
    """

    speed_rpm: np.ndarray
    natural_frequencies_hz: np.ndarray
    whirl: np.ndarray
    harmonics: tuple = (1.0,)
    crossings: list = field(default_factory=list)
    label: str = ""

    def to_dict(self) -> dict:
        """The ``campbell.json`` document.

        Returns
        -------
        dict
            ``speed_rpm`` (list), ``natural_frequencies_hz`` ([speed][mode]), ``whirl``
            ([speed][mode]), ``harmonics``, ``crossings`` and ``model`` (the name).
        """
        return {"model": self.label, "speed_rpm": self.speed_rpm.tolist(),
                "natural_frequencies_hz": self.natural_frequencies_hz.tolist(),
                "whirl": self.whirl.tolist(), "harmonics": list(self.harmonics),
                "crossings": [dict(c) for c in self.crossings]}

    def summary(self) -> str:
        """A plain-text table of the crossings."""
        lines = [f"Campbell diagram of {self.label}: {len(self.speed_rpm)} speeds "
                 f"{self.speed_rpm[0]:g} to {self.speed_rpm[-1]:g} rpm, "
                 f"{self.natural_frequencies_hz.shape[1]} modes"]
        if not self.crossings:
            lines.append("No harmonic line crosses a mode in the sweep.")
            return "\n".join(lines)
        lines.append(f"{'harmonic':>8}  {'mode':>4}  {'whirl':>8}  {'speed (rpm)':>12}  "
                     f"{'f (Hz)':>10}")
        for c in self.crossings:
            lines.append(f"{c['harmonic']:>8g}  {c['mode']:>4d}  {c['whirl']:>8}  "
                         f"{c['speed_rpm']:>12.2f}  {c['frequency_hz']:>10.4f}")
        return "\n".join(lines)

    def plot(self, ax=None, title=None):
        """The Campbell diagram: modes coloured by whirl, harmonic lines, crossings.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw in (default: a new figure).
        title : str, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(7.5, 5.0))
        else:
            fig = ax.figure
        speed, f = self.speed_rpm, self.natural_frequencies_hz
        for label, colour in WHIRL_COLOURS.items():
            shown_once = False
            for k in range(f.shape[1]):
                mask = self.whirl[:, k] == label
                if not mask.any():
                    continue
                # segments of one label, joined to their neighbours so that no gap shows
                grow = mask | np.r_[False, mask[:-1]] | np.r_[mask[1:], False]
                ax.plot(speed, np.where(grow, f[:, k], np.nan), color=colour, lw=1.6,
                        label=None if shown_once else f"{label} whirl" if label != "none"
                        else "no whirl")
                shown_once = True
        top = float(np.nanmax(f)) * 1.15 if f.size else 1.0
        span = np.abs(speed)
        for h in self.harmonics:
            ax.plot(speed, h * span / 60.0, "k--", lw=0.8)
            end = np.argmax(span)
            x, y = speed[end], h * span[end] / 60.0
            if y > top:  # label the line where it leaves the axes
                x = math.copysign(top * 60.0 / h, speed[end])
                y = top
            ax.annotate(f"{h:g}x", (x, y), fontsize=8, xytext=(2, -10),
                        textcoords="offset points")
        if self.crossings:
            ax.plot([c["speed_rpm"] for c in self.crossings],
                    [c["frequency_hz"] for c in self.crossings], "o", mfc="none", mec="k",
                    ms=6, label="crossing")
        ax.set_ylim(0.0, top)
        ax.set_xlim(speed[0], speed[-1])
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("natural frequency (Hz)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        ax.set_title(title or f"{self.label}: Campbell diagram")
        return fig


def _speeds(speeds_rpm) -> np.ndarray:
    speeds = real_array(speeds_rpm, "speeds_rpm")
    if speeds.ndim != 1 or len(speeds) < 1:
        raise ModelError(f"speeds_rpm: must be a 1-D list of speeds (rpm), got shape "
                         f"{speeds.shape}")
    if not np.all(np.isfinite(speeds)):
        raise ModelError("speeds_rpm: must be finite numbers (rpm)")
    if len(speeds) > 1 and not np.all(np.diff(speeds) > 0):
        raise ModelError("speeds_rpm: must be strictly ascending")
    return speeds


def _harmonics(harmonics) -> tuple:
    values = real_array(harmonics, "harmonics")
    if values.ndim != 1 or not np.all(np.isfinite(values)) or not np.all(values > 0):
        raise ModelError(f"harmonics: must be positive numbers (orders of the speed), got "
                         f"{shown(np.asarray(harmonics).tolist())}")
    return tuple(float(h) for h in values)


def _closed_form(model, speeds, harmonics, rotor):
    """``(harmonic, mode index, speed)`` of every crossing in the sweep's range from
    :func:`~hexlin.engines.spinning.harmonic_speeds`, or None when it does not apply."""
    from ..engines.spinning import harmonic_speeds

    found = harmonic_speeds(model, harmonics, rotor)
    if found is None:
        return None
    lo, hi = speeds[0], speeds[-1]
    return [(h, int(k), r) for h, (positive, modes) in zip(harmonics, found)
            for r, k in zip(np.concatenate([-positive[::-1], positive]),
                            np.concatenate([modes[::-1], modes])) if lo <= r <= hi]


def crossings(model, speeds_rpm, frequencies_hz, harmonics, whirl=None, rotor=None) -> list:
    """Where each harmonic line ``h |speed| / 60`` meets each natural frequency.

    When the gyroscopic term is proportional to the swept speed (every rotor swept, or
    the others at rest) the crossings come in closed form, one small Hermitian
    eigenproblem per harmonic (:func:`hexlin.engines.spinning.harmonic_speeds`): every
    crossing within the sweep's range, whatever its sampling. Otherwise, between
    consecutive samples where ``f_k(speed) - h |speed| / 60`` changes sign the speed is
    found by root finding on the model's frequency at any speed (the Illinois variant of
    regula falsi, every bracket at once, one batched eigenproblem per step).

    Parameters
    ----------
    model : LinearModel
        With rotors (:func:`hexlin.linearize`).
    speeds_rpm : ndarray, shape (n_s,)
    frequencies_hz : ndarray, shape (n_s, n)
        The natural frequencies at the samples.
    harmonics : sequence of float
    whirl : ndarray of str, shape (n_s, n), optional
        Labels at the samples; a crossing takes the label of the nearer sample.
    rotor : str, optional
        Only this rotor runs at the speeds (the others keep the model's); default all.

    Returns
    -------
    list of dict
        ``{"harmonic", "mode", "speed_rpm", "frequency_hz", "whirl"}``, by harmonic, then
        speed.
    """
    speeds = np.asarray(speeds_rpm, float)
    f = np.asarray(frequencies_hz, float)
    exact = _closed_form(model, speeds, harmonics, rotor)
    if exact is not None:
        roots = np.array([r for _, _, r in exact], float)
        below = np.maximum(np.searchsorted(speeds, roots, side="right") - 1, 0)
        exact = [(h, k, i) for (h, k, _), i in zip(exact, below.tolist())]
    else:
        brackets = []  # (harmonic, mode, sample i): a sign change between samples i, i + 1
        exact = []     # (harmonic, mode, sample i): the line passes through sample i
        for h in harmonics:
            gap = f - h * np.abs(speeds)[:, None] / 60.0
            for i, k in zip(*np.nonzero(gap == 0.0)):
                exact.append((h, k, i))
            for i, k in zip(*np.nonzero(gap[:-1] * gap[1:] < 0)):
                brackets.append((h, k, i))
        roots = np.array([speeds[i] for _, _, i in exact], float)
        if brackets:
            roots = np.concatenate([roots, _regula_falsi(model, speeds, f, brackets, rotor)])
            exact += brackets
    h = np.array([e[0] for e in exact], float)
    k = np.array([e[1] for e in exact], dtype=int)
    i = np.array([e[2] for e in exact], dtype=int)
    # a crossing takes the label of the nearer of the samples i, i + 1 around it
    after = np.minimum(i + 1, len(speeds) - 1)
    near = np.where((i + 1 >= len(speeds))
                    | (np.abs(roots - speeds[i]) <= np.abs(roots - speeds[after])), i, after)
    labels = ["none"] * len(exact) if whirl is None else whirl[near, k].tolist()
    found = [{"harmonic": a, "mode": b + 1, "speed_rpm": c, "frequency_hz": d, "whirl": e}
             for a, b, c, d, e in zip(h.tolist(), k.tolist(), roots.tolist(),
                                      (h * np.abs(roots) / 60.0).tolist(), labels)]
    return sorted(found, key=lambda c: (c["harmonic"] not in harmonics
                                        or list(harmonics).index(c["harmonic"]),
                                        c["speed_rpm"], c["mode"]))


def _regula_falsi(model, speeds, f, brackets, rotor):
    """The root in each bracket ``(harmonic, mode, sample i)`` (Illinois, all at once)."""
    from ..engines.spinning import spinning_modes

    h = np.array([b[0] for b in brackets])
    k = np.array([b[1] for b in brackets])
    i = np.array([b[2] for b in brackets])
    a, b = speeds[i], speeds[i + 1]
    ga = f[i, k] - h * np.abs(a) / 60.0
    gb = f[i + 1, k] - h * np.abs(b) / 60.0
    tol = 1e-12 * np.maximum(np.abs(speeds).max(), 1.0)
    index = np.arange(len(brackets))
    for _ in range(100):
        live = np.abs(b - a) > tol
        if not live.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = b - gb * (b - a) / (gb - ga)
        c = np.where(live & np.isfinite(secant), secant, np.where(live, (a + b) / 2, b))
        c = np.clip(c, np.minimum(a, b), np.maximum(a, b))
        gc = spinning_modes(model, c, rotor=rotor)[index, k] - h * np.abs(c) / 60.0
        same = np.sign(gc) == np.sign(gb)
        # Illinois: halve the kept end's value when the same end is kept twice
        ga = np.where(same, ga / 2, gb)
        a = np.where(same, a, b)
        b, gb = c, gc
        done = gc == 0
        a, ga = np.where(done, c, a), np.where(done, gc, ga)
    return (a + b) / 2


def campbell(model, speeds_rpm, harmonics=(1,)) -> CampbellDiagram:
    """The Campbell diagram of a model over a sweep of rotor speeds.

    Parameters
    ----------
    model : Manipulator or LinearModel
        A model with ``[[rotors]]`` (every rotor is set to each speed of the sweep); a
        model without rotors gives constant frequencies, all ``none``.
    speeds_rpm : array_like
        Speeds (rpm), strictly ascending.
    harmonics : sequence of float
        Orders ``h`` of the excitation lines ``f = h |speed| / 60`` (1: the imbalance).

    Returns
    -------
    CampbellDiagram
    """
    from ..engines import linearize
    from ..engines.model import LinearModel
    from ..engines.spinning import campbell_modes

    if isinstance(model, Manipulator):
        model = linearize(model)
    elif not isinstance(model, LinearModel):
        raise ModelError(f"model: must be a Manipulator or a LinearModel, got {shown(model)}")
    speeds = _speeds(speeds_rpm)
    orders = _harmonics(harmonics)
    frequencies, whirl = campbell_modes(model, speeds)
    found = crossings(model, speeds, frequencies, orders, whirl)
    return CampbellDiagram(speed_rpm=speeds, natural_frequencies_hz=frequencies,
                           whirl=whirl, harmonics=orders, crossings=found,
                           label=model.manipulator.name)


__all__ = ["WHIRL_COLOURS", "CampbellDiagram", "campbell", "crossings"]


class _CallableModule(types.ModuleType):
    """``hexlin.campbell`` is both this module (``python -m hexlin.campbell``) and the
    function: importing the submodule rebinds the package's attribute to the module, so the
    module calls the function."""

    def __call__(self, *args, **kwargs):
        return campbell(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
