"""The one timing helper of the benchmarks (each script imports it from this folder)."""

import time


def best_of(function, repeat=7, clock=time.perf_counter):
    """The shortest of ``repeat`` timed calls of ``function()`` (s): the least disturbed one
    on a shared machine.

    Parameters
    ----------
    function : callable
        Called with no arguments.
    repeat : int
        Number of calls.
    clock : callable
        The clock (default wall time; ``time.process_time``: this process's CPU time,
        the fairer measure under load).

    Returns
    -------
    float
    """
    times = []
    for _ in range(repeat):
        start = clock()
        function()
        times.append(clock() - start)
    return min(times)
