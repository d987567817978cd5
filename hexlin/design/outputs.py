"""A study's outputs from its chunks: the one pass that keeps the Pareto set, the best
designs and a sample for the figures (bounded memory), ``pareto.csv``, the best designs'
model files and the figures; :func:`read_results` reads ``results.parquet`` back.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _stringio

import numpy as np

from ..description.toml import model_from_dict, model_toml, parse_toml
from ..files import figure_writer, text_writer
from ..plot import plain_text

from .batch import build, design_base
from .pareto import choose_best, feasible, objective_matrix, pareto_mask
from .results import DesignTable, require
from .study_file import Study


def _row(columns: dict, study: Study, i: int) -> dict:
    row = {p.name: columns[p.name][i] for p in study.parameters}
    if study.bc is not None:
        row["bc"] = study.bc
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}


def _figures(study, columns, shown_mask, mask, chosen, chosen_rows, models, start, out):
    """``(path, writer)`` pairs of the figures (``columns``: the retained designs)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    writers = []

    def saver(make):
        return figure_writer(make, dpi=100)

    names = [m for m, _ in study.objectives] or ["isotropy", "moment_plateau_db"]
    shown = np.flatnonzero(shown_mask)

    def front():
        fig, ax = plt.subplots(figsize=(6, 4.5))
        if len(names) >= 2:
            x, y = names[0], names[1]
        else:
            x, y = study.parameters[0].name, names[0]
        if x == "bc" or y == "bc":
            x = y = names[0]
        ax.scatter(columns[x][shown], columns[y][shown], s=4, color="0.7", label="feasible")
        if len(names) >= 2:
            ax.scatter(columns[x][mask], columns[y][mask], s=12, color="tab:blue",
                       label="Pareto set")
        if chosen:
            ax.scatter(columns[x][chosen], columns[y][chosen], s=50, marker="*",
                       color="tab:red", label="chosen")
        if x in start and y in start:
            ax.scatter([start[x]], [start[y]], s=60, marker="D", color="k", label="start")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(plain_text(f"{study.name}: {study.method}"))
        ax.legend(fontsize=8)
        fig.tight_layout()
        return fig

    writers.append((out / "pareto.png", saver(front)))
    if len(study.objectives) > 2 and mask.any():
        def parallel():
            fig, ax = plt.subplots(figsize=(7, 4.5))
            F = np.column_stack([columns[n][mask] for n in names])
            lo, hi = F.min(axis=0), F.max(axis=0)
            span = np.where(hi > lo, hi - lo, 1.0)
            for row in (F - lo) / span:
                ax.plot(range(len(names)), row, color="tab:blue", alpha=0.3, lw=0.8)
            ax.set_xticks(range(len(names)), names, rotation=20, fontsize=8)
            ax.set_ylabel("normalised over the Pareto set")
            ax.set_title("Pareto set, parallel coordinates")
            fig.tight_layout()
            return fig
        writers.append((out / "parallel.png", saver(parallel)))
    if chosen:
        from ..plot import plot_geometries
        from ..engines import linearize
        from ..plot import plot_transfer_matrix

        f = np.logspace(-1, 3, 200)

        def bode():
            start_model = study.base.manipulator
            if study.bc is not None:
                start_model = start_model.with_bc(study.bc)
            responses = [linearize(start_model).transfer_matrix(f)]
            labels = ["start"]
            for k, m in zip(chosen_rows, models):
                responses.append(linearize(m).transfer_matrix(f))
                labels.append(f"design {k}")
            return plot_transfer_matrix(responses, labels=labels,
                                        title=f"{study.name}: chosen designs against the start")

        def geometry():  # one scale for every design, the legend below the drawings
            return plot_geometries(models, titles=[f"design {k}" for k in chosen_rows])

        writers.append((out / "bode.png", saver(bode)))
        writers.append((out / "geometry.png", saver(geometry)))
    if study.options.budget is not None:
        writers += _budget_figures(study, columns, shown_mask, mask, start, out, saver)
    return writers


def _budget_figure_columns(study) -> set:
    """The columns the budget's decision figures read (none without a budget)."""
    if study.options.budget is None:
        return set()
    ranges = [p.name for p in study.parameters if p.is_range][:2]
    return {"margin_db", *ranges} | ({"bc"} if any(p.name == "bc" for p in study.parameters)
                                     else set())


def _budget_figures(study, columns, shown_mask, mask, start, out, saver) -> list:
    """The decision figures of a study judged by a budget: ``trade.png`` (the worst margin
    against the first one or two range parameters, per BC, with the pass line) and
    ``pareto_margins.png`` (the objectives coloured by the margin)."""
    from .figures import plot_pareto_margins, plot_trade

    ranges = [p.name for p in study.parameters if p.is_range]
    shown = {k: np.asarray(v)[shown_mask] for k, v in columns.items()}
    writers = []
    if ranges:
        writers.append((out / "trade.png", saver(lambda: plot_trade(
            shown, ranges[0], ranges[1] if len(ranges) > 1 else None,
            title=f"{study.name}: worst margin against the design"))))
    names = [m for m, _ in study.objectives]
    if len(names) >= 2:
        x, y = names[0], names[1]
    elif names and ranges:
        x, y = ranges[0], names[0]
    else:
        return writers
    writers.append((out / "pareto_margins.png", saver(lambda: plot_pareto_margins(
        shown, x, y, pareto=np.asarray(mask)[shown_mask], start=start,
        title=f"{study.name}: {study.method}, coloured by the worst margin"))))
    return writers


def _csv_text(columns: dict, rows, labels) -> str:
    """CSV of some rows; the first column ``row`` is ``labels`` (rows of results.parquet)."""
    buffer = _stringio.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["row"] + list(columns))
    for i, label in zip(rows, labels):
        out = [str(int(label))]
        for name in columns:
            v = columns[name][i]
            out.append(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v))
        writer.writerow(out)
    return buffer.getvalue()


def output_writers(pq, study: Study, store, keys, out, figures: bool = True):
    """The ``(path, writer)`` pairs of a finished run's outputs, from its chunk files.

    ``results.parquet`` (the chunks in order, each verified again as it is copied),
    ``pareto.csv``, ``best_<k>.toml`` (each must load back) and, with ``figures``, the
    PNG figures; nothing is written here (the caller writes them all or nothing).

    Parameters
    ----------
    pq : module
        ``pyarrow.parquet``.
    study : Study
    store : ChunkStore
        The run's chunks.
    keys : list of int
        The chunks of this run, in order.
    out : pathlib.Path
        The output folder.
    figures : bool
        Draw the figures.

    Returns
    -------
    writers : list of (pathlib.Path, callable)
    summary : dict
        ``designs`` (count), ``pareto`` (rows of results.parquet), ``best`` (rows).
    """
    paths = [store.path(k) for k in keys]
    schema = pq.read_schema(paths[0])
    union, shown_mask, mask, n_total = _summarise(pq, paths, study)
    chosen_local = choose_best(union, study, mask)
    chosen = [int(union["row"][i]) for i in chosen_local]
    wanted_rows = np.sort(union["row"][mask])
    if len(wanted_rows) > 100000:
        wanted_rows = wanted_rows[:100000]
    rows_needed = np.union1d(wanted_rows, chosen).astype(int)
    full = _rows_from_chunks(pq, paths, rows_needed)
    pareto_cols = {k: v for k, v in full.items()}
    index_of = {int(r): j for j, r in enumerate(rows_needed)}

    def write_parquet(tmp):
        writer = pq.ParquetWriter(tmp, schema)
        try:
            for k, p in zip(keys, paths):
                chunk = pq.read_table(p)
                store.verify(k, chunk)
                writer.write_table(chunk)
        finally:
            writer.close()

    writers = [(out / "results.parquet", write_parquet)]
    pareto_rows = [index_of[int(r)] for r in wanted_rows]
    pareto_text = _csv_text(pareto_cols, pareto_rows, wanted_rows)
    writers.append((out / "pareto.csv", text_writer(pareto_text)))
    best, chosen_models = _best_files(study, full, index_of, chosen, out)
    writers += best
    if figures:
        start_model = study.base.manipulator
        if study.bc is not None:
            start_model = start_model.with_bc(study.bc)
        writers += _figures(study, union, shown_mask, mask, chosen_local, chosen,
                            chosen_models, _start_metrics(study, start_model), out)
    return writers, {"designs": n_total, "pareto": wanted_rows.tolist(), "best": chosen}


def _best_files(study, full, index_of, chosen, out):
    """The best designs' model files (``best_<k>.toml``, each checked to load back) and
    their models; ``full``: the columns of the rows ``index_of`` maps."""
    writers, models = [], []
    for rank, r in enumerate(chosen):
        j = index_of[int(r)]
        model = build(study.base, _row(full, study, j))
        models.append(model)
        model = dataclasses.replace(model, name=f"{study.name}-best{rank + 1}")
        summary = ", ".join(f"{m} = {float(full[m][j]):.6g}" for m, _ in study.objectives)
        text = model_toml(model, comment=f"{study.name}: results.parquet row {r}; {summary}")
        model_from_dict(parse_toml(text, f"best_{rank + 1}.toml", "model"))  # it must load back
        writers.append((out / f"best_{rank + 1}.toml", text_writer(text)))
    return writers, models


def _start_metrics(study, start_model) -> dict:
    """The metrics of the study's start model, for the figures ({} if it has none):
    evaluated with the study's own metric options (``evaluation_hz``, the band, the
    budget), as every design is."""
    from .core import evaluate_chunk

    cols = evaluate_chunk(design_base(start_model),
                          {"payload.mass": np.array([start_model.payload.mass])},
                          study.options)
    if not cols["valid"][0]:
        return {}
    start = {k: v[0] for k, v in cols.items() if k not in ("valid", "reason")}
    # the start's own parameter values, for a figure whose axis is a parameter
    for p in study.parameters:
        group, _, field = p.name.partition(".")
        values = set()
        if group == "strut":
            values = {getattr(link.strut, field) for link in start_model.links}
        elif group == "hexapod" and study.base.hexapod and field in study.base.hexapod:
            values = {study.base.hexapod[field]}
        elif p.name == "payload.mass":
            values = {start_model.payload.mass}
        if len(values) == 1:
            start[p.name] = float(values.pop())
    return start


def _summarise(pq, paths, study, sample: int = 20000):
    """One pass over the chunk files with bounded memory: the Pareto set, the best
    designs of a single objective and a sample of feasible designs for the figures.

    Returns ``(columns, shown, pareto, n)``: the needed columns (plus ``row``, the row of
    results.parquet) of the retained designs, masks over them, and the design count.
    """
    first = study.parameters[0].name
    names = [m for m, _ in study.objectives] or ["isotropy", "moment_plateau_db"]
    needed = sorted({"valid", *names, *(c[0] for c in study.constraints)}
                    | ({first} if len(study.objectives) < 2 and first != "bc" else set())
                    | _budget_figure_columns(study))
    counts = [pq.read_metadata(p).num_rows for p in paths]
    n_total = int(sum(counts))
    rng = np.random.default_rng(0)
    front = top = None
    samples = []
    offset = 0
    for p, n in zip(paths, counts):
        t = DesignTable.from_arrow(pq.read_table(p, columns=needed)).to_dict()
        t["row"] = np.arange(offset, offset + n)
        offset += n
        ok = feasible(t, study.constraints)
        if study.objectives:
            F = objective_matrix(t, study.objectives)
            ok &= np.all(np.isfinite(F), axis=1)
        good = np.flatnonzero(ok)
        take = min(len(good), max(1, int(round(sample * n / n_total))))
        samples.append(DesignTable(t).rows(np.sort(rng.choice(good, take, replace=False))))
        if not study.objectives or not len(good):
            continue
        cand = DesignTable(t).rows(good)
        front = cand if front is None else DesignTable.concat([front, cand])
        front = front.rows(pareto_mask(objective_matrix(front.to_dict(), study.objectives)))
        if len(study.objectives) == 1 and study.best:
            top = cand if top is None else DesignTable.concat([top, cand])
            f = objective_matrix(top.to_dict(), study.objectives)[:, 0]
            top = top.rows(np.sort(np.argsort(f, kind="stable")[:study.best]))
    parts = samples + [x for x in (front, top) if x is not None]
    union = DesignTable.concat(parts)
    rows, first_index = np.unique(union["row"], return_index=True)
    union = union.rows(first_index).to_dict()
    shown = np.isin(rows, np.concatenate([s["row"] for s in samples]))
    pareto = np.isin(rows, front["row"]) if front is not None else np.zeros(len(rows), bool)
    return union, shown, pareto, n_total


def _rows_from_chunks(pq, paths, rows) -> dict:
    """All columns of some global rows, reading one chunk file at a time."""
    parts, start = [], 0
    rows = np.asarray(rows, int)
    for p in paths:
        n = pq.read_metadata(p).num_rows
        local = rows[(rows >= start) & (rows < start + n)] - start
        if len(local):
            t = DesignTable.from_arrow(pq.read_table(p))
            parts.append(t.rows(local))
        start += n
    if not parts:
        t = DesignTable.from_arrow(pq.read_table(paths[0]))
        return t.rows(np.zeros(0, int)).to_dict()
    return DesignTable.concat(parts).to_dict()


def read_results(path) -> DesignTable:
    """A study's ``results.parquet`` as a :class:`DesignTable`.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    DesignTable
    """
    pq = require("pyarrow.parquet")
    return DesignTable.from_arrow(pq.read_table(path))


__all__ = ["output_writers", "read_results"]
