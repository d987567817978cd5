"""The budget itself: sources through each model, RMS, insertion loss, margins."""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from ..errors import ModelError, shown
from ..description.toml import load_model
from ..conventions import OUTPUTS
from ..conventions import frequency_grid as log_grid
from ..conventions import resonance_grid
from ..engines import LinearModel, linearize
from ..engines.coupled import CoupledSystem

from . import at_speed, spectra, statistics
from .requirement import Requirement, load_requirement, requirement_from_dict
from .margins import judge
from .results import Budget, BudgetResult, TonalResult, WaterfallResult
from .sources import (BroadbandSource, TonalSource, WheelSource, check_line_points,
                      load_sources)
from .defaults import BC_CHOICES, DEFAULT_BAND_HZ, DEFAULT_POINTS  # re-exported


def frequency_grid(band_hz, points: int = DEFAULT_POINTS) -> np.ndarray:
    """Log-spaced grid over the band, both ends included.

    Parameters
    ----------
    band_hz : (float, float)
        The band (Hz).
    points : int
        Number of points, >= 2.

    Returns
    -------
    ndarray
    """
    lo, hi = statistics.check_band(band_hz)
    return log_grid(lo, hi, points, fields=("band", "band", "points"))


def structure_grid(plants, band_hz, points: int = DEFAULT_POINTS) -> np.ndarray:
    """The budget's grid on a structure: :func:`frequency_grid` and, about every coupled
    mode in the band, the points of :func:`hexlin.conventions.resonance_grid` (a mode
    damped 0.1 % is 0.2 % wide, narrower than the 0.23 % step of 2000 log-spaced points
    over 1-1000 Hz).

    Parameters
    ----------
    plants : sequence of CoupledSystem
        The isolators on the structure (one grid for all: the rigid-base comparison and
        the tables share it).
    band_hz : (float, float)
    points : int
        Points of the log grid.

    Returns
    -------
    ndarray
    """
    lo, hi = statistics.check_band(band_hz)
    modes = [plant_modes(p) for p in plants]
    fn = np.concatenate([[]] + [m.frequencies_hz for m in modes])
    zeta = np.concatenate([[]] + [m.damping for m in modes])
    return resonance_grid(lo, hi, points, fn, zeta, fields=("band", "band", "points"))


def _variants(models, bc):
    """(label, bc name, LinearModel) for every model and BC."""
    if bc not in BC_CHOICES:
        raise ModelError(f"bc: must be one of {', '.join(BC_CHOICES)}, got {shown(bc)}")
    if not isinstance(models, (list, tuple)):
        models = [models]
    out = []
    for m in models:
        if isinstance(m, (str, os.PathLike)):
            m = load_model(m)
        # a LinearModel, or a design of the batched engine with its interface
        # (hexlin.design.batch.DesignModel): already linearised
        if isinstance(m, LinearModel) or hasattr(m, "state_space_matrices"):
            if bc != "model":
                raise ModelError("bc: a LinearModel is already linearised; pass the "
                                 "Manipulator to change its boundary condition, or bc='model'")
            linear = [m]
        else:
            linear = [linearize(x) for x in m.bc_variants(bc)]
        for lm in linear:
            man = lm.manipulator
            name = ("compliant" if man.has_compliant_joints
                    else (man.bcs[0] if len(man.bcs) == 1 else "mixed"))
            out.append((f"{man.name}, {name}", name, lm))
    return out


def _sources(sources):
    if isinstance(sources, (str, os.PathLike)):
        return load_sources(sources)
    sources = list(sources)
    if not sources:
        raise ModelError("sources: no sources given")
    for i, s in enumerate(sources):
        if not isinstance(s, (WheelSource, TonalSource, BroadbandSource)):
            raise ModelError(f"sources[{i}]: must be a source object, got {type(s).__name__}")
    return sources


def _requirement(requirement, outputs=OUTPUTS):
    """The requirement as a Requirement, its outputs checked against ``outputs`` (None:
    the base outputs or any structure output name)."""
    if requirement is None:
        return None
    if isinstance(requirement, Requirement):
        requirement.check_outputs(outputs)
        return requirement
    if isinstance(requirement, dict):
        return requirement_from_dict(requirement, outputs=outputs)
    return load_requirement(requirement, outputs=outputs)


def _peak(w_result_freq, amplitude, speeds, source, band, modes, outputs=OUTPUTS):
    """Per output: the largest in-band line with its speed, harmonic and mode."""
    f = w_result_freq
    inside = (f >= band[0]) & (f <= band[1])
    peaks = {}
    for k, axis in enumerate(outputs):
        a = np.where(inside, amplitude[..., k], -1.0)
        if not np.any(inside) or a.max() <= 0:
            peaks[axis] = None
            continue
        s, i = np.unravel_index(int(np.argmax(a)), a.shape)
        line = source.lines[i]
        peaks[axis] = {"amplitude": float(amplitude[s, i, k]), "speed_rpm": float(speeds[s]),
                       "frequency_hz": float(f[s, i]), "harmonic": float(line.harmonic),
                       "component": line.component,
                       "nearest_mode": statistics.nearest_mode(float(f[s, i]), modes)}
    return peaks


def on_structure(model, structure) -> CoupledSystem:
    """The isolator ``model`` on ``structure`` as the budget evaluates it: a
    :class:`~hexlin.engines.coupled.CoupledSystem` whose default plant is the payload wrench
    (body frame, at the CM) to the coupled base wrench (``base_Fx ... base_Mz``: force and
    moment about G of the struts on the structure, joint couples included; the budget's
    ``Fx ... Mz``) and the structure's accelerations (``structure_<name>_acceleration`` at
    each output DOF, or ``structure_ax ... structure_arz`` of a rigid body's CM), and on
    which an frf structure gives H = 0 outside its grid (wheel lines outside the band:
    :func:`check_band` makes the FRFs cover the band).

    Parameters
    ----------
    model : LinearModel
        The isolator (physical base moments).
    structure : Structure, FRFStructure or path-like
        What its base stands on (a structure TOML file is read).

    Returns
    -------
    CoupledSystem
    """
    from ..structure import couple, load_structure

    structure = load_structure(structure)
    groups = ["base_wrench"] + (["structure_acceleration"] if structure.output_names() else [])
    return couple(model, structure, outputs=groups, beyond_frf="zero")


def check_band(system, band_hz) -> None:
    """An frf structure must cover the band (one line naming its range otherwise).

    Parameters
    ----------
    system : CoupledSystem
    band_hz : (float, float)
    """
    if system.structure.kind == "frf":
        system.structure.at(np.asarray(band_hz, float))


def plant_modes(model):
    """The modes the budget reads of a plant (grids, crossing speeds, nearest modes).

    On rigid ground ``model.modes()``; on a structure the coupled oscillatory poles as a
    light table (:meth:`~hexlin.engines.coupled.CoupledSystem.pole_modes`) from the
    eigenvalues of the modal form the lines are evaluated with
    (:func:`spectra.modal_form`, cached: one eigendecomposition per plant), or of the
    coupled realisation where there is none (a residual flexibility); none for an frf
    structure.

    Parameters
    ----------
    model : LinearModel or CoupledSystem

    Returns
    -------
    object
        With ``frequencies_hz`` and ``describe(j)``.
    """
    if not isinstance(model, CoupledSystem):
        return model.modes()
    modal = None if model.structure.kind == "frf" else spectra.modal_form(model)
    return model.pole_modes(None if modal is None else modal[0])


def crossing_speeds(source: WheelSource, natural_frequencies_hz) -> np.ndarray:
    """The wheel's sweep plus every speed at which a harmonic crosses a natural frequency.

    A lightly damped mode (damping ratio ~1 %) is crossed within a fraction of a
    percent of the speed; a uniform sweep would step over the peak.

    Parameters
    ----------
    source : WheelSource
    natural_frequencies_hz : array_like

    Returns
    -------
    ndarray
        Sorted unique speeds (rpm) within the sweep's range.
    """
    sweep = np.asarray(source.speeds_rpm, dtype=float)
    fn = np.asarray(natural_frequencies_hz, dtype=float)
    fn = fn[fn > 0]
    ratios = np.array([line.ratio for line in source.lines])
    crossings = (60.0 * fn[None, :] / ratios[:, None]).ravel()
    inside = (crossings >= sweep.min()) & (crossings <= sweep.max())
    return np.unique(np.concatenate([sweep, crossings[inside]]))


def analyse(model: LinearModel, sources, grid, band_hz, requirement=None, label: str = "",
            bc: str = "", resonance_speeds: bool = True, base=None,
            rigid_base: bool = True, progress=None, details: bool = True) -> BudgetResult:
    """The budget of one linear model, on rigid ground or on a structure.

    Parameters
    ----------
    model : LinearModel
    sources : list
        Source objects (:mod:`hexlin.budget.sources`).
    grid : ndarray
        Analysis frequencies (Hz), covering ``band_hz``.
    band_hz : (float, float)
    requirement : Requirement, optional
    label, bc : str
        Labels of the result.
    resonance_speeds : bool
        Add to each wheel's sweep the speeds where a harmonic crosses a natural
        frequency (:func:`crossing_speeds`; on a structure the coupled ones).
    base : Structure, FRFStructure, path-like or CoupledSystem, optional
        What the base stands on (None: rigid ground). Then the base outputs are the
        coupled base wrench, the structure's accelerations are added as outputs
        (:func:`on_structure`), and the same model on rigid ground is analysed too, as
        the result's ``rigid_base``.
    rigid_base : bool
        With ``base``: also analyse the model on rigid ground (the result's
        ``rigid_base``); False leaves it None (a design study's margins need only the
        coupled result).
    progress : callable, optional
        ``progress(points)`` as the (speed, line) points of the lines are evaluated.
    details : bool
        False: only what the margins and the band RMS values read (a design study's
        columns): a wheel's lines outside the band are not evaluated (amplitude 0 in
        its waterfall), its envelopes and peaks are not formed (0 and None). The
        margins, verdict and band RMS values are those of ``details=True``.

    Returns
    -------
    BudgetResult
    """
    if base is None:
        return _analyse(model, sources, grid, band_hz, requirement, label, bc,
                        resonance_speeds, progress, details)
    if not isinstance(base, CoupledSystem):
        from ..structure import check_modes, load_structure

        base = load_structure(base)
        check_modes(base, band_hz)
    plant = base if isinstance(base, CoupledSystem) else on_structure(model, base)
    check_band(plant, band_hz)
    if requirement is not None:
        requirement.check_outputs(at_speed.output_names(plant))
    rigid = None if not rigid_base else _analyse(
        model, sources, grid, band_hz,
        None if requirement is None else requirement.restricted(OUTPUTS), label, bc,
        resonance_speeds, progress, details)
    coupled = _analyse(plant, sources, grid, band_hz, requirement,
                       f"{label} on {plant.structure.name}", bc, resonance_speeds, progress,
                       details)
    return dataclasses.replace(coupled, rigid_base=rigid, base=plant.structure.to_dict())


def _analyse(model, sources, grid, band_hz, requirement, label, bc, resonance_speeds,
             progress=None, details=True):
    """:func:`analyse` of a LinearModel or a :func:`on_structure` plant."""
    band = tuple(band_hz)
    outputs = at_speed.output_names(model)
    groups = getattr(model, "output_groups", None)
    n_out = len(outputs)
    modes = plant_modes(model)
    hard_matrix = spectra.hard_mount_matrix(model.manipulator)
    n_f = len(grid)
    # broadband, on the input CSD over an exact scale (a power of 4): a PSD of 1e306
    # N^2/Hz through a resonance or over a band does not overflow on the way
    broadband = [s for s in sources if isinstance(s, BroadbandSource)]
    parts = [s.csd(grid) for s in broadband]
    for s, part in zip(broadband, parts):
        _finite(part, s, "cross-spectral density at the CM")
    scale = statistics.power_scale([np.abs(p).max() for p in parts]) if parts else 1.0
    root = np.sqrt(scale)
    S_in = np.zeros((n_f, 6, 6), dtype=complex)
    for part in parts:
        S_in += part / scale
    if broadband:
        H = model.transfer_matrix(grid).H
        csd = statistics.output_csd(H, S_in)
    else:
        csd = np.zeros((n_f, n_out, n_out), dtype=complex)
    csd_hard = (np.einsum("ab,fbc,dc->fad", hard_matrix, S_in, hard_matrix) if broadband
                else np.zeros((n_f, 6, 6), dtype=complex))
    psd = statistics.drop_roundoff(np.real(np.einsum("fii->fi", csd)),
                                   statistics.ROUNDOFF ** 2, groups)
    psd_hard = statistics.drop_roundoff(np.real(np.einsum("fii->fi", csd_hard)),
                                        statistics.ROUNDOFF ** 2)
    with np.errstate(over="ignore"):  # the stored CSD alone may not fit (asd does)
        csd = csd * scale
    asd, asd_hard = np.sqrt(psd) * root, np.sqrt(psd_hard) * root
    cum = statistics.cumulative_rms(grid, psd.T).T * root
    bb = statistics.band_rms(grid, psd.T, band) * root
    bb_hard = statistics.band_rms(grid, psd_hard.T, band) * root
    for values in (asd, asd_hard, cum, bb, bb_hard):
        _finite(values, broadband, "transmitted ASD and band RMS")
    waterfalls, tonals, env, env_hard, in_band = _lines(
        model, sources, grid, band, modes, outputs, groups, hard_matrix, resonance_speeds,
        progress, details)
    # the powers (squares) over an exact scale, so that lines of 1e300 N do not overflow
    c = np.sqrt(statistics.power_scale([bb.max(initial=0.0), bb_hard.max(initial=0.0)]
                                       + [x.max(initial=0.0) for a, h, _ in in_band
                                          for x in (a, h)]))
    line_power = np.zeros(n_out)
    line_power_hard = np.zeros(6)
    for amp, hard, wheel in in_band:
        if wheel:  # worst speed per output: RMS of the in-band lines at each speed
            line_power += np.max(np.sum((amp / c) ** 2 / 2, axis=1), axis=0)
            line_power_hard += np.max(np.sum((hard / c) ** 2 / 2, axis=1), axis=0)
        else:
            line_power += np.sum((amp / c) ** 2 / 2, axis=0)
            line_power_hard += np.sum((hard / c) ** 2 / 2, axis=0)
    total = np.sqrt((bb / c) ** 2 + line_power) * c
    total_hard = np.sqrt((bb_hard / c) ** 2 + line_power_hard) * c
    line_rms = np.sqrt(line_power) * c
    for values in (total, total_hard):
        _finite(values, sources, "band RMS")
    base = slice(0, len(OUTPUTS))  # the hard-mounted reference exists for the base only
    il_band = statistics.insertion_loss_db(total_hard, total[base])

    def per_axis(values, names=outputs):
        return {axis: float(values[k]) for k, axis in enumerate(names)}

    def asd_at(f):  # the transmitted ASD anywhere (the peak locator's)
        S = sum(s.csd(f) for s in broadband) / scale
        p = np.real(np.einsum("fii->fi", statistics.output_csd(model.transfer_matrix(f).H, S)))
        return np.sqrt(np.clip(p, 0.0, None)) * root

    margins, verdict = {}, None
    if requirement is not None:
        by_name = {s.name: s for s in sources}

        def refine_lines(w, k, weight):
            return at_speed.worst_lines(model, by_name[w.source], w.speeds_rpm, w.amplitude,
                                        weight, [k])
        margins, verdict = judge(requirement, grid, band, asd, env, total, waterfalls,
                                    tonals, sources, bool(broadband), outputs,
                                    asd_at if isinstance(model, CoupledSystem) else None,
                                    refine_lines)
    return BudgetResult(
        label=label, bc=bc, band_hz=band, frequency_hz=np.asarray(grid),
        natural_frequencies_hz=np.sort(modes.frequencies_hz), asd=asd, asd_hard=asd_hard,
        csd=csd, cumulative_rms=cum,
        insertion_loss_db=statistics.insertion_loss_db(asd_hard, asd[:, base]),
        envelope=env, envelope_hard=env_hard, band_rms=per_axis(total),
        band_rms_hard=per_axis(total_hard, OUTPUTS), band_rms_broadband=per_axis(bb),
        band_rms_lines=per_axis(line_rms),
        insertion_loss_band_db=per_axis(il_band, OUTPUTS), waterfalls=waterfalls,
        tonals=tonals, margins=margins, verdict=verdict, model=model.manipulator.to_dict(),
        outputs=outputs)


def _lines(model, sources, grid, band, modes, outputs, groups, hard_matrix, resonance_speeds,
           progress, details):
    """The line sources of :func:`_analyse`: ``(waterfalls, tonals, env, env_hard,
    in_band)``, ``in_band`` the (amplitudes, hard-mounted ones, wheel?) of the in-band
    lines."""
    n_f, n_out = len(grid), len(outputs)
    waterfalls, tonals = [], []
    env = np.zeros((n_f, n_out))
    env_hard = np.zeros((n_f, 6))
    in_band = []  # (source, amplitudes, hard-mounted ones, wheel?) of the in-band lines
    points = 0  # (speed, line) points so far, resonance crossings included
    for s in sources:
        if isinstance(s, WheelSource):
            worst = None
            if s.rotor is not None:  # the plant at each speed (issue 23)
                at_speed.check_rotor(model, s)
                if not resonance_speeds:
                    speeds = s.speeds_rpm
                elif isinstance(model, CoupledSystem):
                    # the coupled modes at rest and the isolator's at speed: where the
                    # peaks are searched from (worst_lines refines every local maximum)
                    speeds = np.union1d(crossing_speeds(s, modes.frequencies_hz),
                                        at_speed.resonance_speeds(model.model, s))
                else:
                    speeds = at_speed.resonance_speeds(model, s)
            else:
                speeds = (crossing_speeds(s, modes.frequencies_hz) if resonance_speeds
                          else s.speeds_rpm)
            check_line_points(f"source {s.name!r} (its sweep and the resonance crossings)",
                              len(speeds), len(s.lines), points)
            points += len(speeds) * len(s.lines)
            with np.errstate(all="ignore"):  # out of range: _finite says which source
                if s.rotor is None:
                    f, amp, hard = spectra.waterfall(model, s, speeds, progress=progress,
                                                     band_hz=None if details else band)
                else:
                    f, amp, hard = at_speed.waterfall_at_speed(model, s, speeds)
                    worst = at_speed.worst_lines(model, s, speeds, amp)
            for values in (f, amp, hard):
                _finite(values, s, "line frequencies and transmitted amplitudes")
            inside = ((f >= band[0]) & (f <= band[1]))[..., None]
            in_band.append((np.where(inside, amp, 0.0), np.where(inside, hard, 0.0), True))
            waterfalls.append(WaterfallResult(
                source=s.name, speeds_rpm=speeds,
                harmonics=np.array([x.harmonic for x in s.lines]),
                components=tuple(x.component for x in s.lines), frequency_hz=f,
                amplitude=amp, hard=hard,
                peaks=(_peak(f, amp, speeds, s, band, modes, outputs) if details
                       else dict.fromkeys(outputs)),
                outputs=outputs, line_worst=worst))
        elif isinstance(s, TonalSource):
            f = s.line_frequencies_hz()
            w = s.line_wrenches()
            amp = statistics.drop_roundoff(
                np.abs(spectra.line_response(spectra.transfer_on(model, f), w)), groups=groups)
            hard = statistics.drop_roundoff(np.abs(w @ hard_matrix.T))
            for values in (amp, hard):
                _finite(values, s, "transmitted line amplitudes")
            inside = ((f >= band[0]) & (f <= band[1]))[:, None]
            in_band.append((np.where(inside, amp, 0.0), np.where(inside, hard, 0.0), False))
            if progress is not None:
                progress(len(f))
            tonals.append(TonalResult(source=s.name,
                                      harmonics=np.array([x.harmonic for x in s.lines]),
                                      frequency_hz=f, amplitude=amp, hard=hard,
                                      outputs=outputs))
        else:
            continue
        if isinstance(s, WheelSource):
            if not details:  # what the margins read of the lines is their points
                continue
            env = np.maximum(env, statistics.sweep_envelope(f, amp, grid))
            env_hard = np.maximum(env_hard, statistics.sweep_envelope(f, hard, grid))
        else:
            env = np.maximum(env, statistics.envelope(f, amp, grid))
            env_hard = np.maximum(env_hard, statistics.envelope(f, hard, grid))
    return waterfalls, tonals, env, env_hard, in_band


def _finite(values, source, what) -> None:
    """A ModelError naming the source(s) if ``values`` are not all finite floats."""
    if np.all(np.isfinite(values)):
        return
    names = [s.name for s in (source if isinstance(source, (list, tuple)) else [source])]
    raise ModelError(f"sources: {', '.join(map(shown, names))}: the {what} are beyond double "
                     "precision (inf or nan); the source's values are out of range (check "
                     "their size and units)")


def _check_line_range(sources, manipulators) -> None:
    """A wheel whose line frequencies or hard-mounted line wrenches are beyond double
    precision is refused before the sweep (they need no transfer matrix), so the error
    comes before any slow work; :func:`_lines` checks the transmitted amplitudes too."""
    hard = [spectra.hard_mount_matrix(m) for m in manipulators]
    for s in sources:
        if isinstance(s, WheelSource):
            with np.errstate(all="ignore"):
                values = [s.line_frequencies_hz()] + [np.abs(s.line_wrenches() @ h.T)
                                                      for h in hard]
            for v in values:
                _finite(v, s, "line frequencies and transmitted amplitudes")


#: A budget run shows its progress (with ``progress=True``) once it has taken this long (s).
PROGRESS_DELAY_S = 2.0


def _line_points(sources, model, resonance_speeds: bool) -> int:
    """The (speed, line) points the lines of ``sources`` cost on ``model``."""
    n = 0
    for s in sources:
        if isinstance(s, WheelSource):
            speeds = (crossing_speeds(s, plant_modes(model).frequencies_hz) if resonance_speeds
                      else s.speeds_rpm)
            n += len(speeds) * len(s.lines)
        elif isinstance(s, TonalSource):
            n += len(s.lines)
    return n


def budget(models, sources, requirement=None, band_hz=DEFAULT_BAND_HZ, bc: str = "model",
           points: int = DEFAULT_POINTS, resonance_speeds: bool = True, base=None,
           progress: bool = False) -> Budget:
    """Microvibration budget: transmitted base force and moment of real sources.

    Parameters
    ----------
    models : Manipulator, LinearModel, str or list of them
        Models to analyse side by side (a str is a preset name or a TOML path).
    sources : path-like or list of sources
        A sources TOML file (see the README) or source objects.
    requirement : path-like, dict or Requirement, optional
        Masks per output and band-RMS limits (base outputs ``Fx ... Mz``; with ``base``
        also the structure's outputs, e.g. ``structure_instrument_z_acceleration``).
    band_hz : (float, float)
        Band of the RMS values and of the analysis grid (Hz), default 1 to 1000.
    bc : {"model", "pin-slider", "pin-pin", "both"}
        Boundary condition of every link; ``both`` analyses each model with both.
    points : int
        Log-spaced grid points over the band; on a structure the grid also has points
        within +-3 damping ratios of every coupled mode in the band
        (:func:`structure_grid`), and an ASD mask's worst margin is located between
        them.
    resonance_speeds : bool
        Add to each wheel's sweep the speeds at which a harmonic crosses a natural
        frequency of the model, so resonant crossings are not stepped over.
    base : Structure, FRFStructure or path-like, optional
        The structure the isolator stands on (a structure TOML file, README "The
        isolator on a structure"); None (default): rigid ground. On a structure the
        base force and moment are the coupled base wrench at G (the struts' wrench on
        the structure), the structure's accelerations are outputs too
        (``structure_<name>_acceleration``; a rigid body's ``structure_ax ...
        structure_arz``), and each result carries the same model on rigid ground as
        ``rigid_base`` for comparison.
    progress : bool
        Show the progress (line points evaluated, rate, ETA) on stderr when the run
        takes longer than :data:`PROGRESS_DELAY_S` (as ``hexlin-design`` shows its
        designs); the command line sets it.

    Returns
    -------
    Budget

    Examples
    --------
    >>> from hexlin.budget import budget, example_path
    >>> b = budget("hexapod2", example_path("wheel_sources.toml"), bc="both")
    >>> print(b.summary())  # doctest: +SKIP
    """
    band = statistics.check_band(band_hz, "band_hz")
    grid = frequency_grid(band, points)
    srcs = _sources(sources)
    structure = None
    if base is not None:
        from ..structure import load_structure

        structure = load_structure(base)
    variants = _variants(models, bc)
    _check_line_range(srcs, [lm.manipulator for _, _, lm in variants])
    plants = [None] * len(variants)
    outputs = OUTPUTS
    if structure is not None:
        from ..structure import check_modes

        check_modes(structure, band)
        plants = [on_structure(lm, structure) for _, _, lm in variants]
        outputs = at_speed.output_names(plants[0])
        for plant in plants:
            check_band(plant, band)
        grid = structure_grid(plants, band, points)
    # on rigid ground a requirement may carry structure masks too (one file for both
    # runs): those are reported as not applicable, the rest judges the results
    req = _requirement(requirement, None if structure is None else outputs)
    applied, skipped = req, ()
    if req is not None:
        req.check_band(band)
        if structure is None:
            skipped = req.not_applicable(OUTPUTS)
            applied = req.restricted(OUTPUTS)
    reporter = None
    if progress:
        from ..progress import Progress

        total = sum(_line_points(srcs, m, resonance_speeds)
                    for (_, _, lm), plant in zip(variants, plants)
                    for m in ([lm] if plant is None else [lm, plant]))
        reporter = Progress("hexlin.budget", total, "line points", delay=PROGRESS_DELAY_S)
    try:
        results = [analyse(lm, srcs, grid, band, applied, label=label, bc=name,
                           resonance_speeds=resonance_speeds, base=plant,
                           progress=None if reporter is None else reporter.update)
                   for (label, name, lm), plant in zip(variants, plants)]
    finally:
        if reporter is not None:
            reporter.close()
    return Budget(results=results, sources=srcs, band_hz=band, requirement=req,
                  base=None if structure is None else structure.to_dict(),
                  not_applicable=skipped)
