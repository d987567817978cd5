"""Chunked evaluation of designs: the fast batched path, the exact path, executors."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import ModelError
from ..engines import linearize
from ..conventions import BOUNDARY_CONDITIONS

from ..engines.batched import _modes_hf
from ..engines.ideal import constrained_by_modes, unconstrained
from .batch import DesignBase, assemble, build, check_parameter_names, design_base
from .metrics import Batch, MetricOptions, compute, metric_options
from .results import DesignTable

DEFAULT_CHUNK = 20000
#: Memory budget of one block (bytes): the engine splits a chunk into blocks of designs
#: whose temporary arrays fit in it (:func:`block_designs`), whatever the link count.
#: 128 MiB holds 8192 six-link hexapods with the default metrics.
BLOCK_BYTES = 128 * 2 ** 20
#: Peak temporary bytes of the vectorised assembly per design and link (the pin-level
#: matrices of every link, their products in payload coordinates; 1.7 kB measured).
LINK_DESIGN_BYTES = 2048
#: Temporary bytes per design besides its links (its matrices, modes, limits, columns).
DESIGN_BYTES = 4096
#: Temporary bytes per design of the band metrics (its modal form and a slab of
#: :data:`hexlin.design.metrics.BAND_SLAB` frequencies of H and their magnitudes).
BAND_DESIGN_BYTES = 65536


def _needs_exact_path(base: DesignBase, params: Mapping) -> bool:
    return base.manipulator.has_compliant_joints or any(k.startswith("joint.") for k in params)


def _exact_row(base: DesignBase, row: dict, options: MetricOptions) -> tuple:
    """One design through the model classes and ``linearize``: (columns, reason)."""
    try:
        model = linearize(build(base, row), joint_moments=options.joint_moments)
    except ModelError as error:
        return None, str(error)
    n = min(model.n, 6)
    freq = np.full((1, 6), np.nan)
    freq[0, :n] = model.natural_frequencies()[:n]
    strut_mass = sum(link.strut.m_s for link in model.manipulator.links)
    batch = Batch({k: np.array([v]) for k, v in row.items()}, np.array([True]),
                  model.coordinates, model.M[None], model.C[None], model.K[None],
                  model.B[None], model.Wq[None], model.Wv[None], model.Wa[None], freq,
                  model.high_frequency_limit()[None], np.array([strut_mass]), models=[model])
    cols = compute(batch, options)
    if not all(np.isfinite(cols[f"f{i}_hz"][0]) or i > n for i in range(1, 7)):
        return None, "modes: non-finite natural frequencies"
    bad = non_finite_metrics(cols, options, n)
    if bad[0]:
        return None, bad[0]
    return cols, ""


def non_finite_metrics(columns: dict, options: MetricOptions, n_modes: int) -> np.ndarray:
    """Per design, why its built-in metrics cannot be trusted ("" where they can).

    A natural frequency (of the ``n_modes`` a design has) that is not finite and > 0, or
    another built-in metric that is not finite (an isotropy of inf, a response that
    overflowed at ``evaluation_hz``), makes the design invalid: its numbers would rank
    it. User metrics may be NaN on purpose and are not judged.

    Parameters
    ----------
    columns : dict
        Metric columns, arrays (N,).
    options : MetricOptions
    n_modes : int
        Natural frequencies per design (columns ``f{n_modes + 1}_hz`` on are NaN).

    Returns
    -------
    ndarray of object, shape (N,)
    """
    user = {name for name, _ in options.user}
    N = len(next(iter(columns.values())))
    reason = np.full(N, "", dtype=object)
    for name in options.columns:
        if name in user or name in options.budget_columns or (
                name.startswith("f") and name.endswith("_hz") and int(name[1:-3]) > n_modes):
            continue
        v = np.asarray(columns[name], dtype=float)
        bad = ~np.isfinite(v) | ((v <= 0) if name.endswith("_hz") else False)
        for i in np.flatnonzero(bad & (reason == "")):
            reason[i] = (f"metrics: {name} = {float(v[i])!r} (not finite"
                         + (" and > 0" if name.endswith("_hz") else "")
                         + "): the model overflows or underflows double precision; check "
                           "the parameters for extreme values")
    return reason


def evaluate_chunk(base: DesignBase, params: Mapping, options: MetricOptions,
                   block_bytes: int | None = None) -> dict:
    """Metric columns (plus ``valid`` and ``reason``) of one chunk of designs.

    The chunk is evaluated in blocks of :func:`block_designs` designs.

    Parameters
    ----------
    base : DesignBase
        The starting model.
    params : mapping
        Parameter name -> array (N,).
    options : MetricOptions
    block_bytes : int, optional
        Memory budget of a block (bytes); default :data:`BLOCK_BYTES`.

    Returns
    -------
    dict
        ``valid``, ``reason`` and the metric columns, each an array (N,).
    """
    params = {k: np.asarray(v) for k, v in params.items()}
    N = len(next(iter(params.values()))) if params else 1
    block = block_designs(len(base.manipulator.links), options, block_bytes)
    if N <= block:
        return _evaluate_block(base, params, options)
    # bounded intermediate memory: the engine works on blocks of link-designs
    parts = [_evaluate_block(base, {k: v[s:e] for k, v in params.items()}, options)
             for s, e in chunk_bounds(N, block)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def block_designs(n_links: int, options: MetricOptions, block_bytes: int | None = None) -> int:
    """Designs per block: as many as fit in ``block_bytes`` of temporary arrays.

    The vectorised assembly holds every link of every design of a block at once, so a
    block is sized in link-designs: ``n_links * LINK_DESIGN_BYTES + DESIGN_BYTES`` (plus
    ``BAND_DESIGN_BYTES`` with a band metric) per design. A 600-link model gets a
    hundredth of the designs of a 6-link one per block; the results do not depend on it.

    Parameters
    ----------
    n_links : int
        Links of the starting model.
    options : MetricOptions
    block_bytes : int, optional
        Memory budget of a block; default :data:`BLOCK_BYTES`.

    Returns
    -------
    int
        At least 1.
    """
    budget = BLOCK_BYTES if block_bytes is None else block_bytes
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ModelError(f"block_bytes: must be an integer >= 1 (bytes), got {budget!r}")
    per_design = n_links * LINK_DESIGN_BYTES + DESIGN_BYTES
    if "cross_peak_db" in options.groups or "resonance_peak_db" in options.groups:
        per_design += BAND_DESIGN_BYTES
    return max(1, budget // per_design)


def _evaluate_block(base: DesignBase, params: dict, options: MetricOptions) -> dict:
    """:func:`evaluate_chunk` of one block (its temporaries held at once)."""
    N = len(next(iter(params.values()))) if params else 1
    columns = tuple(c for c in options.columns if c not in options.budget_columns)
    out = {"valid": np.zeros(N, bool), "reason": np.full(N, "", dtype=object)}
    out.update({c: np.full(N, np.nan) for c in columns})
    if _needs_exact_path(base, params):
        flagged = np.arange(N)
    else:
        a = assemble(base, params, joint_moments=options.joint_moments)
        bad = a["bad"].copy()
        M, K = a["M"], a["K"]
        for key in ("M", "K", "C", "B", "Wq", "Wv", "Wa"):  # C too: eig of the band metrics
            bad |= ~np.all(np.isfinite(a[key]), axis=(1, 2))
        M[bad] = np.eye(M.shape[1])
        K[bad] = np.eye(K.shape[1])
        # one eigen-solve: the modes prove most designs constrained; only the others
        # get the scaled-stiffness check of the exact path
        w2, freq, limit, chol = _modes_hf(M, K, a["B"], a["Wa"])
        doubt = ~bad & ~constrained_by_modes(w2, chol, a["coordinates"], a["length"])
        if doubt.any():
            bad[doubt] = unconstrained(K[doubt], a["coordinates"], a["length"][doubt])
        K[bad] = np.eye(K.shape[1])
        # a frequency of 0 from a stiffness that vanishes against the mass in round-off
        # (payload.mass = 1e20): the exact path gives it (1.4e-9 Hz)
        bad |= ~(np.all(np.isfinite(freq) & (freq > 0), axis=1)
                 & np.all(np.isfinite(limit), axis=(1, 2)))
        n = freq.shape[1]
        f6 = np.full((N, 6), np.nan)
        f6[:, :n] = freq[:, :6]
        batch = Batch(params, ~bad, a["coordinates"], M, a["C"], K, a["B"], a["Wq"], a["Wv"],
                      a["Wa"], f6, limit, a["strut_mass"])
        cols = compute(batch, options)
        bad |= non_finite_metrics(cols, options, n) != ""  # to the exact path, for its reason
        good = ~bad
        for c in columns:
            out[c][good] = cols[c][good]
        out["valid"][good] = True
        flagged = np.flatnonzero(bad)
    for i in flagged:
        row = {k: v[i] for k, v in params.items()}
        cols, reason = _exact_row(base, row, options)
        if cols is None:
            out["reason"][i] = reason
            continue
        out["valid"][i] = True
        for c in columns:
            out[c][i] = cols[c][0]
    if options.budget is not None:
        _budget_columns(base, params, out, options)
    return out


def _budget_columns(base: DesignBase, params: Mapping, out: dict, options: MetricOptions):
    """The budget metrics of the valid rows of ``out`` (filled in place; a design whose
    budget cannot be computed becomes invalid, with the budget's message as reason)."""
    from .budget_metrics import compute as budget_compute

    N = len(out["valid"])
    models = [None] * N
    for i in np.flatnonzero(out["valid"]):
        row = {k: v[i] for k, v in params.items()}
        models[i] = linearize(build(base, row), joint_moments=options.joint_moments)
    cols = budget_compute(models, options.budget)
    reasons = cols.pop("_reason")
    failed = reasons != ""
    out.update(cols)
    out["reason"][failed] = reasons[failed]
    out["valid"] &= ~failed


def _as_parameters(base: DesignBase, parameters) -> dict:
    if not isinstance(parameters, Mapping):
        raise ModelError("parameters: must be a mapping from parameter names to arrays, got "
                         f"{type(parameters).__name__}")
    check_parameter_names(base, parameters)
    params, lengths = {}, set()
    for name, values in parameters.items():
        arr = np.atleast_1d(np.asarray(values, dtype=object if name == "bc" else None))
        if arr.ndim != 1:
            raise ModelError(f"parameters.{name}: must be a 1-D array (one value per design)")
        if name == "bc":
            arr = arr.astype(object)
        else:
            try:
                arr = arr.astype(float)
            except (TypeError, ValueError):
                raise ModelError(f"parameters.{name}: must be numbers, got {arr[:3].tolist()}"
                                 ) from None
        params[name] = arr
        lengths.add(len(arr))
    if len(lengths) > 1:
        raise ModelError(f"parameters: arrays must have equal lengths, got {sorted(lengths)}")
    return params


def ignore_sigint() -> None:
    """Process-pool initializer: Ctrl-C interrupts the study's main process only."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def chunk_bounds(n: int, chunk_size: int):
    """``(start, stop)`` pairs covering ``range(n)`` in chunks of ``chunk_size``, lazily.

    A generator: a study of many designs in small chunks never holds the list.

    Parameters
    ----------
    n : int
        Number of designs.
    chunk_size : int
        Designs per chunk, >= 1.

    Yields
    ------
    tuple of int
    """
    for s in range(0, n, chunk_size):
        yield s, min(s + chunk_size, n)


#: Most local worker processes per CPU (``--workers``): the chunks are CPU-bound, so more
#: processes than cores only add memory (42 processes on 2 cores in a field trial).
MAX_WORKERS_PER_CPU = 4
#: The dask.distributed address schemes hexlin connects to (``--scheduler``): ``tls://``
#: needs certificates hexlin has no options for, ``ucx://`` the ucx-py package;
#: ``inproc://`` is a scheduler in this very process (a LocalCluster started in Python).
SCHEDULER_SCHEMES = ("tcp", "inproc")


def max_workers() -> int:
    """The most local worker processes accepted: ``MAX_WORKERS_PER_CPU * os.cpu_count()``."""
    import os
    return MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)


def check_workers(workers, field: str = "--workers") -> int:
    """Validate a number of local worker processes, 1 to :func:`max_workers`.

    Parameters
    ----------
    workers : int
    field : str
        Name in the message.

    Returns
    -------
    int

    Raises
    ------
    ModelError
        ``--workers: 42 is more than the 8 accepted (4 per CPU, 2 CPUs)``.
    """
    import os
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ModelError(f"{field}: must be an integer >= 1, got {workers!r}")
    if workers > max_workers():
        raise ModelError(f"{field}: {workers} is more than the {max_workers()} accepted "
                         f"({MAX_WORKERS_PER_CPU} per CPU, {os.cpu_count() or 1} CPUs)")
    return workers


def connect_scheduler(address: str, timeout: float = 20.0):
    """A ``distributed.Client`` of the scheduler at ``address``, within ``timeout``.

    The scheme is checked first (one of :data:`SCHEDULER_SCHEMES`). distributed applies
    the client's timeout to the TCP connection but not to the handshake read after it,
    so a peer that accepts and stays silent would hang the client forever: the
    handshake is done once here under ``timeout`` before the client is made.
    distributed has no setting bounding the size of a frame a peer announces: a
    hostile scheduler asking for 4 EiB gets a MemoryError, reported here in one line
    for the handshake; later frames are as trusted as the scheduler itself.

    Parameters
    ----------
    address : str
        ``tcp://host:port``.
    timeout : float
        Seconds for the connection and handshake, then for the client.

    Returns
    -------
    distributed.Client

    Raises
    ------
    ModelError
        One line naming ``--scheduler`` and the address.
    """
    import asyncio

    from ..errors import shown
    scheme, sep, rest = address.partition("://")
    if not sep or scheme not in SCHEDULER_SCHEMES or not rest:
        raise ModelError(f"--scheduler: unsupported address {shown(address)}; valid: "
                         + ", ".join(f"{x}://host:port" for x in SCHEDULER_SCHEMES))
    try:
        import distributed
        from distributed.comm import connect
    except ImportError:
        raise ModelError('--scheduler: dask.distributed is not installed: '
                         'pip install "hexlin[dask]"') from None

    async def handshake():
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        await comm.close()

    try:
        if scheme != "inproc":   # in this process: no peer that could stay silent
            asyncio.run(handshake())
        return distributed.Client(address, timeout=timeout)
    except (asyncio.TimeoutError, TimeoutError):
        raise ModelError(f"--scheduler: {shown(address)} did not answer within {timeout:g} s "
                         "(is it a dask scheduler?)") from None
    except (OSError, ValueError, TypeError, MemoryError, OverflowError) as error:
        raise ModelError(f"--scheduler: cannot connect to {shown(address)}: "
                         f"{type(error).__name__}: {str(error)[:200]}") from None


def run_chunks(base, jobs, options, executor=None, on_result=None, max_pending=None,
               block_bytes=None):
    """Evaluate chunks, serially or on an executor, handing results back in order.

    Parameters
    ----------
    base : DesignBase
    jobs : iterable of (key, params)
        Chunks to evaluate; ``params`` maps names to arrays.
    options : MetricOptions
    executor : concurrent.futures.Executor or distributed.Client, optional
        Anything with ``submit(fn, *args)`` returning a future with ``result()``.
    on_result : callable, optional
        ``on_result(key, params, columns)`` for each finished chunk, in input order.
    max_pending : int, optional
        Chunks in flight at once (bounds memory); default 4 per worker, at least 4.
    block_bytes : int, optional
        Memory budget of a block (:func:`evaluate_chunk`); default :data:`BLOCK_BYTES`.

    Returns
    -------
    None
    """
    if executor is None:
        for key, params in jobs:
            on_result(key, params, evaluate_chunk(base, params, options, block_bytes))
        return
    local = getattr(executor, "_max_workers", None)
    if isinstance(local, int) and hasattr(executor, "_processes"):  # before any is started
        check_workers(local)
    if max_pending is None:
        workers = getattr(executor, "_max_workers", None)
        if workers is None and hasattr(executor, "nthreads"):
            try:
                workers = sum(executor.nthreads().values())
            except Exception:  # pragma: no cover - a client without workers yet
                workers = None
        max_pending = max(4, 4 * (workers or 1))
    pending = []
    try:
        for key, params in jobs:
            pending.append((key, params, executor.submit(evaluate_chunk, base, params, options,
                                                         block_bytes)))
            while len(pending) >= max_pending:
                k, p, future = pending.pop(0)
                on_result(k, p, future.result())
        while pending:
            k, p, future = pending.pop(0)
            on_result(k, p, future.result())
    finally:
        for _, _, future in pending:
            future.cancel()


def evaluate(model, parameters, metrics=None, bc=None, executor=None, *,
             chunk_size: int = DEFAULT_CHUNK, evaluation_hz: float = 1000.0, band_hz=None,
             joint_moments: bool = True, progress=None, block_bytes=None,
             budget=None) -> DesignTable:
    """Evaluate many designs: the starting model with parameters changed per row.

    Parameters
    ----------
    model : str, path-like, Manipulator or mapping
        A preset name, a TOML path, a Manipulator or a parsed model dict.
    parameters : mapping
        Parameter names (see :data:`hexlin.design.batch.PARAMETERS`, e.g.
        ``"hexapod.gamma"``, ``"strut.m_t"``, ``"payload.mass"``, ``"bc"``,
        ``"joint.shear"``) to equal-length arrays, one design per row.
    metrics : optional
        Extra metrics: built-in names (``"H_at_db"``, ``"H33_at_db"``,
        ``"cross_peak_db"``, ``"resonance_peak_db"``) and/or user functions of a
        :class:`hexlin.design.metrics.Batch` (see :func:`metric_options`).
    bc : str or array_like, optional
        Boundary condition of every link, for all designs (a string) or per design.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the chunks run; default serially in this process. Results are identical.
    chunk_size : int
        Designs per chunk (memory grows linearly with it).
    evaluation_hz : float
        Frequency of the ``H_at_db`` metrics (Hz).
    band_hz : array_like, optional
        Frequencies of the band metrics (Hz).
    joint_moments : bool
        Physical base moment (default), as :func:`hexlin.engines.linearize`.
    progress : callable, optional
        ``progress(done, total)`` after each chunk.
    block_bytes : int, optional
        Memory budget of the blocks a chunk is evaluated in (bytes, see
        :func:`block_designs`); default :data:`BLOCK_BYTES`. Results do not depend on it.
    budget : hexlin.design.budget_metrics.BudgetOptions, optional
        Judge every design by this budget: the columns ``margin_db``,
        ``margin_<output>_db``, ``band_rms_<output>`` and ``verdict``
        (:func:`hexlin.design.budget_metrics.budget_options`).

    Returns
    -------
    DesignTable
        One row per design in input order: the parameter columns, ``valid``, ``reason``
        and the metrics (NaN on invalid rows).

    Examples
    --------
    >>> import numpy as np
    >>> t = evaluate("hexapod2", {"hexapod.gamma": np.linspace(1.0, 1.6, 4)})
    >>> t["isotropy"].shape
    (4,)
    """
    base = design_base(model)
    params = _as_parameters(base, parameters)
    if bc is not None:
        values = np.atleast_1d(np.asarray(bc, dtype=object))
        for v in set(values.tolist()):
            if v not in BOUNDARY_CONDITIONS:
                raise ModelError(f"bc: must be one of {', '.join(BOUNDARY_CONDITIONS)}, "
                                 f"got {v!r}")
        n = len(next(iter(params.values()))) if params else len(values)
        params_bc = dict(params)
        params_bc["bc"] = np.broadcast_to(values, (n,)).astype(object)
    else:
        params_bc = params
    options = metric_options(metrics, evaluation_hz, band_hz, joint_moments, budget=budget)
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise ModelError(f"chunk_size: must be an integer >= 1, got {chunk_size!r}")
    if not params_bc:
        params_bc = {"payload.mass": np.array([base.manipulator.payload.mass])}
        params = {}
    n = len(next(iter(params_bc.values())))
    bounds = chunk_bounds(n, chunk_size)
    parts = [None] * -(-n // chunk_size)
    done = [0]

    def collect(key, p, columns):
        parts[key] = columns
        done[0] += len(columns["valid"])
        if progress is not None:
            progress(done[0], n)

    jobs = ((k, {name: v[s:e] for name, v in params_bc.items()})
            for k, (s, e) in enumerate(bounds))
    block_designs(len(base.manipulator.links), options, block_bytes)  # checked before a chunk
    run_chunks(base, jobs, options, executor, collect, block_bytes=block_bytes)
    columns = dict(params)
    for name in parts[0] if parts else ():
        columns[name] = np.concatenate([p[name] for p in parts])
    return DesignTable(columns)
