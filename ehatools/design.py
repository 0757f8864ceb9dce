"""PID gain design spaces (the paper's Table 1 and users' own).

A design space is the Cartesian product of three gain ranges, each written in
MATLAB colon notation ``start:step:end`` as in the paper's Table 1.  The
ranges are built the way MATLAB builds them, ``start + k*step`` for
``k = 0 .. floor((end - start)/step + tol)``, so that floating-point
round-off neither drops nor adds the last value.

:func:`propose_space` proposes a space for a new plant: around Skogestad's SIMC tuning
for an integrating or a self-regulating plant, around the recorded controller for an
open-loop-unstable one (see its docstring for the reasoning).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import check_finite, discrete_siso, real_array

__all__ = ["colon_range", "DesignSpace", "SIMCProposal", "propose_space"]

_COLON_TOL = 1e-10


def colon_range(start: float, step: float, stop: float) -> np.ndarray:
    """Values of the MATLAB colon expression ``start:step:stop``.

    Parameters
    ----------
    start, step, stop : float
        First value, increment and upper bound, in the gain's own unit.
        ``step`` must be positive and finite; ``stop >= start``.

    Returns
    -------
    numpy.ndarray
        ``start + k*step`` for ``k = 0, 1, ..., floor((stop - start)/step)``,
        with a relative tolerance of 1e-10 on the floor so that a last value
        equal to ``stop`` up to round-off is kept.

    Raises
    ------
    ValueError
        If a value is not finite, ``step <= 0`` or ``stop < start``.
    """
    vals = np.array([start, step, stop], dtype=float)
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"colon range {start}:{step}:{stop} has a non-finite value")
    if step <= 0:
        raise ValueError(f"colon range {start}:{step}:{stop}: step must be > 0")
    if stop < start:
        raise ValueError(f"colon range {start}:{step}:{stop}: end is below start")
    n = int(np.floor((stop - start) / step + _COLON_TOL)) + 1
    return start + step * np.arange(n)


def _as_values(name: str, spec) -> np.ndarray:
    if isinstance(spec, tuple) and len(spec) == 3:
        return colon_range(*spec)
    arr = np.atleast_1d(real_array(spec, name))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name}: give a (start, step, end) tuple or a 1-D list of values")
    return check_finite(arr, name, "value {}")


@dataclass(frozen=True)
class DesignSpace:
    """Grid of PID gains Kp x Ki x Kd.

    Parameters
    ----------
    kp_spec, ki_spec, kd_spec : tuple or array_like
        The specification of each gain axis: either a MATLAB colon triple
        ``(start, step, end)`` or an explicit 1-D list of values.  Units: Kp in
        [V per position unit], Ki in [V per position unit per s], Kd in
        [V s per position unit].  (Named ``*_spec`` so that they cannot be
        confused with the value arrays ``kp``, ``ki``, ``kd``.)
    name : str, optional
        A label shown in tables and plots.

    Attributes
    ----------
    kp, ki, kd : numpy.ndarray
        The values along each axis.
    gains : numpy.ndarray, shape (n, 3)
        All configurations, columns Kp, Ki, Kd, Kp varying slowest.

    Examples
    --------
    >>> import ehatools as eha
    >>> space = eha.DesignSpace(kp_spec=(0.5, 0.1, 0.9), ki_spec=[0.05, 0.07], kd_spec=[0.001, 0.005])
    >>> space.shape, len(space)
    ((5, 2, 2), 20)
    >>> space.kp.round(3).tolist()                    # Kp [V/cm] from the colon spec 0.5:0.1:0.9
    [0.5, 0.6, 0.7, 0.8, 0.9]
    >>> space.gains[:2].tolist()                      # Kp, Ki, Kd per configuration, Kd fastest
    [[0.5, 0.05, 0.001], [0.5, 0.05, 0.005]]
    """

    kp_spec: object
    ki_spec: object
    kd_spec: object
    name: str = ""
    kp: np.ndarray = field(init=False, repr=False)
    ki: np.ndarray = field(init=False, repr=False)
    kd: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "kp", _as_values("kp_spec", self.kp_spec))
        object.__setattr__(self, "ki", _as_values("ki_spec", self.ki_spec))
        object.__setattr__(self, "kd", _as_values("kd_spec", self.kd_spec))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Number of values along Kp, Ki and Kd."""
        return (self.kp.size, self.ki.size, self.kd.size)

    def __len__(self) -> int:
        return int(np.prod(self.shape))

    @property
    def gains(self) -> np.ndarray:
        """All gain sets as an ``(n, 3)`` array of Kp, Ki, Kd."""
        kp, ki, kd = np.meshgrid(self.kp, self.ki, self.kd, indexing="ij")
        return np.column_stack([kp.ravel(), ki.ravel(), kd.ravel()])

    def reshape(self, values) -> np.ndarray:
        """Reshape a per-configuration vector (aligned with :attr:`gains`) to the grid ``(nKp, nKi, nKd)``.

        Parameters
        ----------
        values : array_like, shape (n, ...)
            One value (or row) per configuration, in any unit (e.g. ISE [cm² s]).

        Returns
        -------
        numpy.ndarray, shape (nKp, nKi, nKd, ...)
            The same values on the grid, same unit.

        Raises
        ------
        ValueError
            If ``values`` does not have one entry per configuration.
        """
        values = np.asarray(values)
        if values.shape[0] != len(self):
            raise ValueError(f"expected {len(self)} values (one per configuration), got {values.shape[0]}")
        return values.reshape(self.shape + values.shape[1:])

    def contains(self, gains, rtol: float = 1e-9) -> np.ndarray:
        """Whether each gain set lies on the grid.

        Parameters
        ----------
        gains : array_like, shape (m, 3)
            Rows of Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
        rtol : float
            Relative tolerance of the comparison with the grid values [-].

        Returns
        -------
        numpy.ndarray of bool, shape (m,)
            True where all three gains are grid values.
        """
        g = np.atleast_2d(np.asarray(gains, dtype=float))
        out = np.ones(g.shape[0], dtype=bool)
        for j, axis in enumerate((self.kp, self.ki, self.kd)):
            out &= np.isclose(g[:, [j]], axis[None, :], rtol=rtol, atol=0).any(axis=1)
        return out


@dataclass(frozen=True)
class SIMCProposal:
    """SIMC numbers for a plant and the design spaces proposed around them.

    Attributes
    ----------
    k_prime : float
        Integrating gain k' [position unit/(command unit s), e.g. cm/(V s)]: of ``k' e^{-theta s}/s``
        for an integrating plant; ``gain/tau1`` for a self-regulating one (its slope at the start of
        a step); NaN for an open-loop-unstable plant.
    theta : float
        Effective delay [s] (see :func:`propose_space`); NaN for an open-loop-unstable plant.
    tau_c : float
        Closed-loop time constant used [s]; NaN for an open-loop-unstable plant.
    Kc, tau_i, tau_d : float
        Controller gain [command unit/position unit], integral time [s], derivative time [s] of
        the centre (tau_i = inf where the centre has no integral action).
    centre : tuple of float
        Parallel gains (Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]) = (Kc, Kc/tau_i, Kc tau_d).
    space, large_space : DesignSpace
        Coarse space (to simulate, like Table 1's D) and finer space (to evaluate the
        metamodel on, like D') spanning the same ranges.
    kind : str
        ``"integrating"``, ``"self-regulating"`` or ``"unstable"`` (the centre is then the recorded
        controller's gains, not a SIMC tuning).
    gain : float
        The plant's gain: k' [position unit/(command unit s)] for an integrating plant, the static
        gain k = G(1) [position unit/command unit] for a self-regulating one; NaN for an unstable one.
    tau1 : float
        The dominant time constant [s] of a self-regulating plant's first-order-plus-delay
        approximation; inf for an integrating plant, NaN for an unstable one.
    """

    k_prime: float
    theta: float
    tau_c: float
    Kc: float
    tau_i: float
    tau_d: float
    centre: tuple
    space: DesignSpace
    large_space: DesignSpace
    kind: str = "integrating"
    gain: float = float("nan")
    tau1: float = float("inf")


def _first_moment(num, den, Ts):
    """Ts (D'(1)/D(1) - N'(1)/N(1)): the first time moment [s] of N/D (normalised to N(1)/D(1) = 1)."""
    n1, d1 = np.polyval(num, 1.0), np.polyval(den, 1.0)
    return float(Ts * (np.polyval(np.polyder(den), 1.0) / d1 - np.polyval(np.polyder(num), 1.0) / n1))


def _plant_kind(poles, integrator_tol):
    """("integrating", p), ("unstable", p) or ("self-regulating", None) from the discrete poles."""
    real = poles[np.abs(poles.imag) < 1e-9].real
    near = real[np.abs(real - 1.0) <= integrator_tol]
    rest = poles if near.size == 0 else np.delete(poles, np.flatnonzero(np.isclose(poles, near[np.argmin(
        np.abs(near - 1.0))], rtol=0, atol=1e-12))[:1])
    outside = rest[np.abs(rest) > 1.0 + 1e-9]
    if outside.size or near.size > 1:
        bad = outside[np.argmax(np.abs(outside))] if outside.size else near[np.argmax(near)]
        return "unstable", bad
    if near.size:
        return "integrating", near[np.argmin(np.abs(near - 1.0))]
    return "self-regulating", None


def _integrating_fit(num, den, p_int, Ts):
    """(k', T_ar): integrating gain and first moment of the remaining dynamics."""
    den0, _ = np.polydiv(den, [1.0, -p_int])
    n1, d1 = np.polyval(num, 1.0), np.polyval(den0, 1.0)
    if n1 == 0 or d1 == 0:
        raise ValueError("propose_space: the plant has a zero at z = 1 (it differentiates its input)")
    return float(n1 / d1 / Ts), _first_moment(num, den0, Ts)


def _self_regulating_fit(num, den, poles, Ts):
    """(k, tau1, T_ar): static gain, dominant time constant [s] and first moment [s]."""
    n1, d1 = np.polyval(num, 1.0), np.polyval(den, 1.0)
    if n1 == 0:
        raise ValueError("propose_space: the plant has a zero at z = 1 (its static gain is 0)")
    r = float(np.max(np.abs(poles))) if poles.size else 0.0
    tau1 = -Ts / np.log(r) if r > 0 else 0.0        # the slowest pole's (envelope) time constant
    return float(n1 / d1), float(tau1), _first_moment(num, den, Ts)


def _axes(centre, kp_factors):
    """Per gain (low, high): Kp over kp_factors x Kc, Ki from 0 to the centre's, Kd from 0 to twice the centre's."""
    kp, ki, kd = centre
    low, high = kp_factors
    return ((low * kp, high * kp), (0.0, ki), (0.0, 2.0 * kd))


def propose_space(plant, tau_c=None, derivative_fraction=0.5, kp_factors=(0.5, 2.0),
                  n=(27, 2, 10), n_large=(39, 4, 10), name="SIMC proposal", integrator_tol=0.02,
                  controller=None):
    """Propose a PID design space for a plant, around Skogestad's SIMC tuning.

    The plant's kind is read from its discrete poles: an integrator (a real pole within
    ``integrator_tol`` of z = 1), every pole inside the unit circle (self-regulating), or a pole
    outside it (open-loop unstable, also two poles near z = 1).

    **Integrating plant.**  A position servo looks like an integrator plus fast lags,
    ``G(s) ~ k' e^{-theta s}/s``.  From the discrete model ``G(z)``:

    * ``k' = lim_{z->1} (z - p) G(z) / Ts`` -- the integrating gain (velocity per volt),
      with ``p`` the real pole nearest to 1 (exactly 1 in eq. 18; an identified model's
      integrator lands only near 1, so ``|p - 1| <= integrator_tol`` is accepted: a time
      constant of at least ``Ts/integrator_tol``, 2.5 s at Ts = 0.05 s, acts as an integrator
      on the time scale of the loop);
    * the remaining dynamics ``H(z) = (z - p) G(z)/(k' Ts)`` has ``H(1) = 1``; its first
      time moment ``T_ar = Ts (D'(1)/D(1) - N'(1)/N(1))`` (``H = N/D``) is the sum of its
      lag time constants and delays minus its lead time constants -- the "effective delay"
      the half rule approximates, valid also for complex poles and for near pole/zero
      cancellation (as in eq. 18).  ``theta = max(T_ar, 0) + Ts/2``: half a sample is
      added for the zero-order hold of the digital loop (SIMC's rule for sampled control).
    * SIMC (Skogestad 2003, eq. 27): ``Kc = 1/(k' (tau_c + theta))``, ``tau_I = 4 (tau_c + theta)``.

    **Self-regulating plant** (no integrator, every pole inside the unit circle): a
    first-order-plus-delay approximation ``k e^{-theta s}/(tau1 s + 1)`` with ``k = G(1)``,
    ``tau1 = -Ts/ln|p_max|`` the slowest pole's time constant (the envelope of a complex pair),
    and ``theta = max(T_ar - tau1, 0) + Ts/2`` where ``T_ar`` is the first moment of ``G/G(1)``
    (the mean residence time ``tau1 + theta`` of the FOPDT).  SIMC (Skogestad 2003, eqs. 23-24):
    ``Kc = tau1/(k (tau_c + theta))``, ``tau_I = min(tau1, 4 (tau_c + theta))``.

    For both, default ``tau_c = theta`` ("tight control"), and a derivative time
    ``tau_D = derivative_fraction * theta`` (ours, not SIMC's: a modest phase lead; 0 gives a
    PI centre).  Parallel gains: ``Kp = Kc``, ``Ki = Kc/tau_I``, ``Kd = Kc tau_D``.

    **Open-loop-unstable plant:** no SIMC rule applies.  With ``controller`` (the gains the rig
    runs, which keep it stable) the space is centred on those gains; without, ValueError naming
    the unstable pole.

    The proposed ranges: Kp from ``kp_factors[0] Kc`` to ``kp_factors[1] Kc`` (the ISE optimum of
    a set-point step usually lies above Kc, the integral mainly serves offsets);
    Ki from 0 to the centre's value; Kd from 0 to twice the centre's.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, command [V] -> position [cm] (or the record's units).
    tau_c : float, optional
        Desired closed-loop time constant [s]; default theta.
    derivative_fraction : float
        tau_D / theta [-]; 0 for a PI centre.
    kp_factors : (float, float)
        Kp range as multiples of Kc [-].
    n, n_large : tuple of int
        Values along (Kp, Ki, Kd) of ``space`` and ``large_space`` (defaults: Table 1's sizes).
    name : str
        Label for the spaces.
    integrator_tol : float
        Largest ``|p - 1|`` of the pole taken as the integrator [-].
    controller : array_like of 3 floats or object with ``Kp``, ``Ki``, ``Kd``, optional
        The recorded controller's gains [command unit/position unit, .../s, ... s]: the centre
        for an open-loop-unstable plant (ignored for the others).

    Returns
    -------
    SIMCProposal

    Raises
    ------
    ValueError
        A plant that is not discrete SISO; a reverse-acting plant (negative gain); a zero at
        z = 1; an open-loop-unstable plant without ``controller`` (the message names the pole and
        its time constant); bad ``tau_c`` or ``kp_factors``.

    Examples
    --------
    >>> import control as ct
    >>> import ehatools as eha
    >>> p = eha.propose_space(ct.tf([0.02], [1, -0.98], 0.05))   # a first-order lag, tau1 = 2.5 s
    >>> p.kind, round(p.gain, 3), round(p.tau1, 2)
    ('self-regulating', 1.0, 2.47)
    """
    _, num, den, Ts = discrete_siso(plant, "propose_space")
    if not (0 < kp_factors[0] < kp_factors[1]):
        raise ValueError(f"kp_factors must be (lo, hi) with 0 < lo < hi, got {kp_factors}")
    poles = np.roots(den)
    kind, p = _plant_kind(poles, integrator_tol)
    if kind == "unstable":
        where = f"z = {complex(p).real:.6g}" + (f"{complex(p).imag:+.6g}j" if abs(complex(p).imag) > 1e-12 else "")
        tau = Ts / np.log(abs(p)) if abs(p) > 1 else np.inf
        if controller is None:
            raise ValueError(f"propose_space: the plant is open-loop unstable (pole at {where}, |z| = {abs(p):.6g}, "
                             f"a growth time constant of {tau:.4g} s); no SIMC rule applies: give the recorded "
                             "controller (CONTROLLER) to centre a space on its gains")
        g = np.asarray([controller.Kp, controller.Ki, controller.Kd] if hasattr(controller, "Kp") else controller,
                       dtype=float).ravel()
        if g.size != 3 or not np.all(np.isfinite(g)) or g[0] <= 0 or np.any(g < 0):
            raise ValueError(f"propose_space: the controller's gains must be 3 finite values, Kp > 0, "
                             f"Ki, Kd >= 0; got {g.tolist()}")
        centre = tuple(float(v) for v in g)
        nan = float("nan")
        tau_i = centre[0] / centre[1] if centre[1] > 0 else np.inf
        out = (nan, nan, nan, centre[0], tau_i, centre[2] / centre[0], centre, "unstable", nan, nan)
    else:
        if kind == "integrating":
            k_prime, t_ar = _integrating_fit(num, den, p, Ts)
            gain, tau1, theta = k_prime, np.inf, max(t_ar, 0.0) + Ts / 2
            if k_prime <= 0:
                raise ValueError(f"propose_space: integrating gain k' = {k_prime:g} is not positive (reverse-acting plant: "
                                 f"flip the command's sign, SCALE = {{'input': {{'scale': -1}}}}, and the gains with it)")
        else:
            gain, tau1, t_ar = _self_regulating_fit(num, den, poles, Ts)
            if gain <= 0:
                raise ValueError(f"propose_space: static gain k = G(1) = {gain:g} is not positive (reverse-acting plant: "
                                 f"flip the command's sign, SCALE = {{'input': {{'scale': -1}}}}, and the gains with it)")
            theta = max(t_ar - tau1, 0.0) + Ts / 2
            k_prime = gain / tau1 if tau1 > 0 else np.inf
        tau_c = theta if tau_c is None else float(tau_c)
        if not tau_c > 0:
            raise ValueError(f"tau_c must be > 0 [s], got {tau_c}")
        if kind == "integrating":
            kc, tau_i = 1.0 / (k_prime * (tau_c + theta)), 4.0 * (tau_c + theta)
        else:
            kc, tau_i = tau1 / (gain * (tau_c + theta)), min(tau1, 4.0 * (tau_c + theta))
            if not tau_i > 0:       # a static plant (no dynamics at all): an integral controller alone
                kc, tau_i = 0.0, np.inf
        tau_d = derivative_fraction * theta
        centre = (kc, kc / tau_i, kc * tau_d)
        out = (k_prime, theta, tau_c, kc, tau_i, tau_d, centre, kind, gain, tau1)
    k_prime, theta, tau_c, kc, tau_i, tau_d, centre, kind, gain, tau1 = out
    if not centre[0] > 0:
        raise ValueError(f"propose_space: the {kind} plant's centre has Kp = {centre[0]:g}; no space can be proposed")
    axes = _axes(centre, kp_factors)

    def grid(sizes, label):
        return DesignSpace(*(np.linspace(lo, hi, k) if hi > lo else [lo] for (lo, hi), k in zip(axes, sizes)),
                           name=f"{name} ({label})")

    return SIMCProposal(k_prime, theta, tau_c, kc, tau_i, tau_d, centre, grid(n, "D"), grid(n_large, "D'"),
                        kind, gain, tau1)
