"""Private optimisation helpers shared by :mod:`ehatools.baselines` and :mod:`ehatools.peers`.

The COBYQA polish and its point cache.  Private: with ``_checks.py`` it is the only module whose
helpers other modules may import.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RoundedCache", "polish_cobyqa"]


class RoundedCache:
    """Memoise ``f(u)`` on ``u`` rounded to 15 decimals (optimisers re-ask the same point).

    Parameters
    ----------
    f : callable
        ``f(u)`` of a point ``u`` (array, shape (d,), scaled to the unit cube [-]); called with
        the point as asked.

    Attributes
    ----------
    cache : dict
        ``{tuple(round(u, 15)): f(u)}`` of every point evaluated, in order.
    """

    def __init__(self, f):
        self.f = f
        self.cache = {}

    def __call__(self, u):
        key = tuple(np.round(u, 15))
        if key not in self.cache:
            self.cache[key] = self.f(u)
        return self.cache[key]


def polish_cobyqa(f, u0, upper, options=None, cap=1e6):
    """Minimise ``f(u) -> (cost, [constraint values])`` over the unit cube with scipy's COBYQA.

    Each constraint ``values[j] <= upper[j]`` is explicit (one ``NonlinearConstraint`` each);
    the cost and the constraint values are capped at ``cap`` (an unstable run counts as ``cap``
    for both).  Points are evaluated through a :class:`RoundedCache`; an exception raised by
    ``f`` (e.g. an experiment budget) propagates.

    Parameters
    ----------
    f : callable
        ``f(u) -> (cost, values)`` for u in [0, 1]^d [-]; cost and values in their units.
    u0 : array_like, shape (d,)
        Start point, scaled to the unit cube [-].
    upper : sequence of float
        Upper bounds of the constraint values [their units].
    options : dict, optional
        COBYQA options (``maxfev``, ``initial_tr_radius`` ...).
    cap : float
        Value standing for a non-finite cost or constraint [their units].

    Returns
    -------
    dict
        The cache ``{tuple(round(u, 15)): (cost, values)}`` of every point evaluated.
    """
    from scipy.optimize import NonlinearConstraint, minimize

    ev = RoundedCache(f)

    def part(u, j):
        J, v = ev(u)
        return min(v[j], cap) if np.isfinite(J) else cap

    nl = [NonlinearConstraint(lambda u, j=j: part(u, j), -np.inf, b) for j, b in enumerate(upper)]
    minimize(lambda u: min(ev(u)[0], cap), np.asarray(u0, float), method="COBYQA",
             bounds=[(0, 1)] * len(u0), constraints=nl, options=dict(options or {}))
    return ev.cache
