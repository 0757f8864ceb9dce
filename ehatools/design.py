"""PID gain design spaces (the paper's Table 1 and users' own).

A design space is the Cartesian product of three gain ranges, each written in
MATLAB colon notation ``start:step:end`` as in the paper's Table 1.  The
ranges are built the way MATLAB builds them, ``start + k*step`` for
``k = 0 .. floor((end - start)/step + tol)``, so that floating-point
round-off neither drops nor adds the last value.

:func:`propose_space` proposes a space for a new plant from Skogestad's SIMC
rules for an integrating process (see its docstring for the reasoning).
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
    """SIMC numbers for an integrating plant and the design spaces proposed around them.

    Attributes
    ----------
    k_prime : float
        Integrating gain k' of ``k' e^{-theta s}/s`` [position unit/(V s), e.g. cm/(V s)].
    theta : float
        Effective delay [s] (lag dynamics' first moment plus half a sample for the hold).
    tau_c : float
        Closed-loop time constant used [s].
    Kc, tau_i, tau_d : float
        SIMC controller gain [V/cm], integral time [s], derivative time [s].
    centre : tuple of float
        Parallel gains (Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]) = (Kc, Kc/tau_i, Kc tau_d).
    space, large_space : DesignSpace
        Coarse space (to simulate, like Table 1's D) and finer space (to evaluate the
        metamodel on, like D') spanning the same ranges.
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


def _integrating_fit(plant, integrator_tol):
    """(k', T_ar, Ts): integrating gain and first moment of the remaining dynamics."""
    _, num, den, Ts = discrete_siso(plant, "propose_space")
    poles = np.roots(den)
    real = poles[np.abs(poles.imag) < 1e-9].real
    if real.size == 0 or np.min(np.abs(real - 1.0)) > integrator_tol:
        raise ValueError(
            "propose_space: the plant has no integrator (no real pole within "
            f"{integrator_tol} of z = 1); the SIMC rule used here is for integrating plants such as position control")
    p_int = real[np.argmin(np.abs(real - 1.0))]    # an identified model's integrator is only near z = 1
    den0, _ = np.polydiv(den, [1.0, -p_int])
    n1, d1 = np.polyval(num, 1.0), np.polyval(den0, 1.0)
    if n1 == 0 or d1 == 0:
        raise ValueError("propose_space: the plant has more than one integrator or a zero at z = 1")
    k_prime = n1 / d1 / Ts
    # first moment of H = G (z-1)/(k' Ts), H(1) = 1: T_ar = Ts (D'(1)/D(1) - N'(1)/N(1))
    t_ar = Ts * (np.polyval(np.polyder(den0), 1.0) / d1 - np.polyval(np.polyder(num), 1.0) / n1)
    return float(k_prime), float(t_ar), float(Ts)


def propose_space(plant, tau_c=None, derivative_fraction=0.5, kp_span=(0.5, 2.0),
                  n=(27, 2, 10), n_large=(39, 4, 10), name="SIMC proposal", integrator_tol=0.02):
    """Propose a PID design space for an integrating plant around Skogestad's SIMC tuning.

    Reasoning.  A position servo at Ts = 50 ms looks like an integrator plus fast lags,
    ``G(s) ~ k' e^{-theta s}/s``.  From the discrete model ``G(z)``:

    * ``k' = lim_{z->1} (z - p) G(z) / Ts`` -- the integrating gain (velocity per volt),
      with ``p`` the real pole nearest to 1 (exactly 1 in eq. 18; an identified model's
      integrator lands only near 1, so ``|p - 1| <= integrator_tol`` is accepted: a time
      constant of at least ``Ts/integrator_tol``, 2.5 s by default, acts as an integrator
      on the time scale of the loop);
    * the remaining dynamics ``H(z) = (z - p) G(z)/(k' Ts)`` has ``H(1) = 1``; its first
      time moment ``T_ar = Ts (D'(1)/D(1) - N'(1)/N(1))`` (``H = N/D``) is the sum of its
      lag time constants and delays minus its lead time constants -- the "effective delay"
      the half rule approximates, valid also for complex poles and for near pole/zero
      cancellation (as in eq. 18).  ``theta = max(T_ar, 0) + Ts/2``: half a sample is
      added for the zero-order hold of the digital loop (SIMC's rule for sampled control).
    * SIMC: ``Kc = 1/(k' (tau_c + theta))``, ``tau_I = 4 (tau_c + theta)``, default
      ``tau_c = theta`` ("tight control"); a derivative time ``tau_D`` = a modest fraction
      (``derivative_fraction``, default 1/2) of ``theta`` adds phase lead.  Parallel gains:
      ``Kp = Kc``, ``Ki = Kc/tau_I``, ``Kd = Kc tau_D``.

    The proposed ranges: Kp from ``kp_span[0] Kc`` to ``kp_span[1] Kc`` (the ISE optimum of
    a set-point step usually lies above Kc, the integral mainly serves offsets);
    Ki from 0 to the SIMC value; Kd from 0 to twice the SIMC value.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete integrating plant, command [V] -> position [cm].
    tau_c : float, optional
        Desired closed-loop time constant [s]; default theta.
    derivative_fraction : float
        tau_D / theta [-]; 0 for a PI centre.
    kp_span : (float, float)
        Kp range as multiples of Kc [-].
    n, n_large : tuple of int
        Values along (Kp, Ki, Kd) of ``space`` and ``large_space`` (defaults: Table 1's sizes).
    name : str
        Label for the spaces.
    integrator_tol : float
        Largest ``|p - 1|`` of the pole taken as the integrator [-].

    Returns
    -------
    SIMCProposal
    """
    k_prime, t_ar, Ts = _integrating_fit(plant, integrator_tol)
    if k_prime <= 0:
        raise ValueError(f"propose_space: integrating gain k' = {k_prime:g} is not positive (reverse-acting plant)")
    theta = max(t_ar, 0.0) + Ts / 2
    tau_c = theta if tau_c is None else float(tau_c)
    if not tau_c > 0:
        raise ValueError(f"tau_c must be > 0 [s], got {tau_c}")
    if not (0 < kp_span[0] < kp_span[1]):
        raise ValueError(f"kp_span must be (lo, hi) with 0 < lo < hi, got {kp_span}")
    kc = 1.0 / (k_prime * (tau_c + theta))
    tau_i = 4.0 * (tau_c + theta)
    tau_d = derivative_fraction * theta
    centre = (kc, kc / tau_i, kc * tau_d)

    def grid(sizes, label):
        kd_hi = 2 * centre[2] if centre[2] > 0 else 0.0
        return DesignSpace(kp_spec=np.linspace(kp_span[0] * kc, kp_span[1] * kc, sizes[0]),
                           ki_spec=np.linspace(0.0, centre[1], sizes[1]),
                           kd_spec=np.linspace(0.0, kd_hi, sizes[2]) if kd_hi > 0 else [0.0],
                           name=f"{name} ({label})")

    return SIMCProposal(k_prime, theta, tau_c, kc, tau_i, tau_d, centre,
                        grid(n, "D"), grid(n_large, "D'"))
