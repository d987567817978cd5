"""A budget result against its requirement: margins per output and the verdict.

Masks on the ASD or on the lines' amplitudes and band-RMS limits
(:mod:`hexlin.budget.requirement`), each worst point located between the grid points or
the sweep's samples where the plant allows (a structure's ASD, a wheel at speed).
"""

from __future__ import annotations

import numpy as np

from ..conventions import OUTPUTS, refine_peaks
from . import statistics


def judge(requirement, grid, band, asd, env, total, waterfalls, tonals, sources,
             has_broadband, outputs=OUTPUTS, asd_at=None, refine_lines=None):
    """Margins per output and the verdict of a budget result against a requirement.

    With ``asd_at`` (on a structure) an ASD mask's worst point is located between the grid
    points (:func:`hexlin.conventions.refine_peaks` on ``ASD / mask``); with
    ``refine_lines`` a line mask's worst point of a wheel at speed between the sweep's
    samples (:func:`_line_worst`).

    Parameters
    ----------
    requirement : Requirement
    grid : ndarray
        The analysis grid (Hz).
    band : (float, float)
    asd, env : ndarray, shape (n_f, n_out)
        Transmitted ASD and line envelope on the grid.
    total : ndarray, shape (n_out,)
        Band RMS values.
    waterfalls, tonals : list
        The lines' results.
    sources : list
        The sources (their lines name the worst ones).
    has_broadband : bool
        Whether a broadband source is present (an ASD mask applies).
    outputs : sequence of str
        The outputs' names.
    asd_at : callable, optional
        ``asd_at(f) -> (n, n_out)``: the transmitted ASD anywhere.
    refine_lines : callable, optional
        ``refine_lines(waterfall, k, weight)``: a wheel at speed's refined worst lines.

    Returns
    -------
    margins : dict
        Per output its mask and band-RMS margins, worst margin and pass.
    verdict : str or None
        ``pass``, ``fail`` or None (nothing judged).
    """
    margins = {}
    by_name = {s.name: s for s in sources}
    for k, axis in enumerate(outputs):
        entry = {}
        mask = requirement.masks.get(axis)
        if mask is not None:
            level_grid = asd[:, k] if mask.kind == "asd" else env[:, k]
            mask_grid = mask.level(grid)
            item = {"kind": mask.kind, "frequency_hz": grid.tolist(),
                    "level": level_grid.tolist(), "mask": mask_grid.tolist(),
                    "margin_db": statistics.margin_db(mask_grid, level_grid).tolist()}
            if mask.kind == "asd":
                item["applicable"] = has_broadband
                m = np.array(item["margin_db"])
                j = int(np.argmin(m))
                worst = {"frequency_hz": float(grid[j]), "level": float(asd[j, k]),
                         "mask": float(mask_grid[j]), "margin_db": float(m[j])}
                if asd_at is not None and has_broadband:
                    worst = _refined_worst(asd_at, mask, grid, asd[:, k], mask_grid, k,
                                           worst)
            else:
                item["applicable"] = bool(waterfalls or tonals)
                worst = None
                candidates = [(w.source, w.frequency_hz, w.amplitude[..., k], w.speeds_rpm)
                              for w in waterfalls]
                candidates += [(t.source, t.frequency_hz[None, :], t.amplitude[None, :, k],
                                None) for t in tonals]
                for name, f, a, speeds in candidates:
                    inside = (f >= band[0]) & (f <= band[1]) & (a > 0)
                    if not np.any(inside):
                        continue
                    m = np.full(f.shape, np.inf)
                    m[inside] = statistics.margin_db(mask.level(f[inside]), a[inside])
                    s, i = np.unravel_index(int(np.argmin(m)), m.shape)
                    if worst is None or m[s, i] < worst["margin_db"]:
                        line = by_name[name].lines[i]
                        worst = {"frequency_hz": float(f[s, i]), "level": float(a[s, i]),
                                 "mask": float(mask.level(f[s, i])), "margin_db": float(m[s, i]),
                                 "source": name, "harmonic": float(line.harmonic),
                                 "component": line.component,
                                 "speed_rpm": None if speeds is None else float(speeds[s])}
                for w in waterfalls:  # a wheel at speed: its lines' refined worst margins
                    if w.line_worst is not None and refine_lines is not None:
                        worst = _line_worst(w, k, mask, band, worst, refine_lines)
                if worst is None:  # no line in band: nothing transmitted there
                    worst = {"frequency_hz": None, "level": 0.0, "mask": None,
                             "margin_db": 400.0}
            item["worst"] = worst
            entry["mask"] = item
        limit = requirement.band_rms.get(axis)
        if limit is not None:
            entry["band_rms"] = {"limit": limit, "rms": float(total[k]),
                                 "margin_db": float(statistics.margin_db(limit, total[k]))}
        if not entry:
            continue
        values = []
        if "mask" in entry and entry["mask"]["applicable"]:
            values.append(entry["mask"]["worst"]["margin_db"])
        if "band_rms" in entry:
            values.append(entry["band_rms"]["margin_db"])
        entry["worst_margin_db"] = min(values) if values else None
        entry["pass"] = None if not values else bool(min(values) >= 0)
        margins[axis] = entry
    checks = [e["pass"] for e in margins.values() if e["pass"] is not None]
    verdict = None if not checks else ("pass" if all(checks) else "fail")
    return margins, verdict


def _line_worst(waterfall, k, mask, band, worst, refine_lines):
    """``worst``, or the smallest margin of a wheel-at-speed waterfall's lines to a line
    mask on output ``k`` where smaller, located between the sweep's samples.

    ``refine_lines(waterfall, k, weight)`` is :func:`at_speed.worst_lines` of the
    waterfall's source with ``weight = 1 / mask`` in the band (0 outside): the worst
    margin of every local maximum of each line, never less severe than the samples'."""
    def weight(f):
        f = np.asarray(f, dtype=float)
        out = np.zeros(f.shape)
        inside = (f >= band[0]) & (f <= band[1])
        out[inside] = 1.0 / mask.level(f[inside])
        return out
    for line in refine_lines(waterfall, k, weight):
        f, level = line["frequency_hz"], line["amplitude"]
        if not (band[0] <= f <= band[1]) or not level > 0:
            continue
        limit = float(mask.level(np.array([f]))[0])
        margin = float(statistics.margin_db(limit, level))
        if worst is None or margin < worst["margin_db"]:
            worst = {"frequency_hz": f, "level": level, "mask": limit, "margin_db": margin,
                     "source": waterfall.source, "harmonic": line["harmonic"],
                     "component": line["component"], "speed_rpm": line["speed_rpm"]}
    return worst


def _refined_worst(asd_at, mask, grid, level, mask_grid, k, worst) -> dict:
    """The worst point of an ASD mask, between the grid points (never less severe)."""
    if not np.any((mask_grid > 0) & (level > 0)):
        return worst
    ratio = np.where(mask_grid > 0, level / np.where(mask_grid > 0, mask_grid, 1.0), 0.0)

    def magnitude(f):
        m = mask.level(f)
        return np.where(m > 0, asd_at(f)[:, k] / np.where(m > 0, m, 1.0), 0.0)[:, None]

    where, _ = refine_peaks(magnitude, grid, ratio[:, None])
    f = float(where[0])
    lvl, msk = float(asd_at(np.array([f]))[0, k]), float(mask.level(np.array([f]))[0])
    margin = float(statistics.margin_db(msk, lvl))
    if margin >= worst["margin_db"]:
        return worst
    return {"frequency_hz": f, "level": lvl, "mask": msk, "margin_db": margin}


__all__ = ["judge"]
