"""The benchmark scripts' timer: the best of a few calls, so each method gets the same number of calls."""

import time

__all__ = ["best_of"]


def best_of(fn, repeat=3):
    """Call ``fn()`` ``repeat`` times; the shortest wall time [s] and the last call's result.

    Examples
    --------
    >>> seconds, value = best_of(lambda: 2 + 2, repeat=2)
    >>> value, seconds >= 0
    (4, True)
    """
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out
