"""Model validation in the style of MATLAB's System Identification Toolbox.

* :func:`compare` -- simulated vs measured output and the percent fit
  ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``, with estimated (MATLAB's
  default) or zero initial conditions.
* :func:`resid` -- residual auto-correlation and input-residual
  cross-correlation with 99 % bands (MATLAB ``resid``).
* :func:`arxstruc` / :func:`selstruc` -- order selection on validation data.
* :func:`model_facts` -- poles, zeros, integrator, stability, minimum phase.

Their plots (``plot_io``, ``plot_compare``, ``plot_resid``, ``plot_pzmap``) live in
:mod:`ehatools.plots`.
"""

from dataclasses import dataclass
import itertools

import numpy as np

from ._checks import check_bounded, integer
from .arxmodel import ARXModel, arx, check_orders, nmax_of, fpe_paper
from .metrics import fit_percent

__all__ = ["CompareResult", "compare", "ResidResult", "resid", "xcorr_biased",
           "OrderTable", "arxstruc", "selstruc", "ModelFacts", "model_facts",
           "persistence_loss", "integrating_gain"]

Z99 = 2.58  # two-sided 99 % point of the normal distribution (MATLAB resid)


def _check_same_ts(what, Ts_a, Ts_b, name_a, name_b, rtol=1e-9):
    """Raise ValueError if two sampling times [s] differ (MATLAB refuses mixed Ts too)."""
    if abs(Ts_a - Ts_b) > rtol * max(abs(Ts_a), abs(Ts_b)):
        raise ValueError(f"{what}: {name_a} has Ts = {Ts_a:g} s but {name_b} has Ts = {Ts_b:g} s")


# ====================================================================== compare
@dataclass(frozen=True, eq=False)
class CompareResult:
    """Result of :func:`compare`.

    Attributes
    ----------
    fit : float
        Normalised RMSE fit [%]: 100 (1 - ||y - yhat|| / ||y - mean(y)||).
    y, yhat : numpy.ndarray
        Measured and simulated output [output_unit].
    t : numpy.ndarray
        Sample times [time_unit].
    initial : str
        ``"estimate"`` or ``"zero"``.
    x0 : numpy.ndarray
        Initial filter state used (zeros for ``"zero"``), see
        :meth:`ehatools.arxmodel.ARXModel.free_response`.
    output_name, output_unit, time_unit : str
        Labels for plots.
    """

    fit: float
    y: np.ndarray
    yhat: np.ndarray
    t: np.ndarray
    initial: str
    x0: np.ndarray
    output_name: str = "y"
    output_unit: str = ""
    time_unit: str = "s"


def compare(model, data, initial="estimate"):
    """Compare the model's pure simulation with measured data (MATLAB ``compare``).

    The prediction horizon is infinite: ``yhat = B/A u`` driven by the
    measured input only.  ``initial="estimate"`` is the default, as in
    MATLAB: the simulated output is affine in the initial filter state x0,
    ``yhat = simulate(u) + F x0`` (``F`` from
    :meth:`~ehatools.arxmodel.ARXModel.free_response`), so x0 is the linear
    least-squares solution that minimises ||y - yhat||.  Its fit is therefore
    never below that of ``initial="zero"`` (x0 = 0).  Models with an
    integrator (a pole at z = 1) are sensitive to this choice.

    Parameters
    ----------
    model : ARXModel
        Model to simulate.
    data : IOData
        Validation data (input [input_unit], output [output_unit]).
    initial : {"estimate", "zero"}
        Initial-condition handling.

    Returns
    -------
    CompareResult
        Fit [%], measured and simulated output [output_unit], times [s].

    Raises
    ------
    ValueError
        Unknown ``initial``, model and data with different Ts, a constant output, or a
        model whose simulation diverges over the record (the message names the largest
        pole modulus and the first sample whose magnitude overflows the fit).

    Examples
    --------
    >>> import ehatools as eha
    >>> data = eha.read_csv("data/eha_multisine.csv")
    >>> model = eha.arx(data[:1001], 2, 2, 1)
    >>> result = eha.compare(model, data[1000:])     # validation samples 1001-2000
    >>> round(result.fit, 1)                          # percent fit [%], MATLAB's compare
    99.1
    """
    if initial not in ("estimate", "zero"):
        raise ValueError(f"initial must be 'estimate' or 'zero', got {initial!r}")
    _check_same_ts("compare", model.Ts, data.Ts, "the model", "the data")
    y = data.y
    if np.ptp(y) == 0:
        raise ValueError(f"output '{data.output_name}' is constant: the fit is undefined")
    yf = model.simulate(data.u)
    F = model.free_response(data.N)
    # beyond this magnitude the squared norms of the fit overflow: the simulation has diverged
    big = np.sqrt(np.finfo(float).max / (4.0 * data.N))
    check_bounded(model, yf, "compare", big)
    check_bounded(model, F, "compare (free response)", big)
    if initial == "estimate" and F.shape[1]:
        x0, *_ = np.linalg.lstsq(F, y - yf, rcond=None)
    else:
        x0 = np.zeros(F.shape[1])
    yhat = yf + F @ x0
    fit = fit_percent(y, yhat, data.output_name)
    return CompareResult(fit=fit, y=y, yhat=yhat, t=data.t, initial=initial, x0=x0,
                         output_name=data.output_name, output_unit=data.output_unit,
                         time_unit=data.time_unit)


# ====================================================================== resid
def xcorr_biased(x, y, lags):
    """Biased correlation R_xy(k) = (1/N) sum_t x(t) y(t+k), no mean removal.

    Parameters
    ----------
    x, y : array_like
        Equal-length signals.
    lags : array_like of int
        Lags k (negative allowed).

    Returns
    -------
    numpy.ndarray
        R_xy at each lag [unit_x * unit_y].
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    N = x.size
    out = np.empty(len(lags))
    for i, k in enumerate(lags):
        k = int(k)
        out[i] = (x[:N - k] @ y[k:]) / N if k >= 0 else (x[-k:] @ y[:N + k]) / N
    return out


@dataclass(frozen=True, eq=False)
class ResidResult:
    """Result of :func:`resid`.

    Attributes
    ----------
    residuals : numpy.ndarray
        One-step prediction errors e(t) for samples ``start .. N-1`` [output_unit].
    t : numpy.ndarray
        Their times [time_unit].
    start : int
        First sample covered (the model's nmax).
    lags : numpy.ndarray
        0 .. max_lag.
    auto : numpy.ndarray
        R_ee(k) / R_ee(0).
    auto_band : float
        99 % band 2.58/sqrt(N) (N = number of residuals).
    cross_lags : numpy.ndarray
        -max_lag .. max_lag.
    cross : numpy.ndarray
        R_ue(k) / sqrt(R_ee(0) R_uu(0)), R_ue(k) = (1/N) sum u(t) e(t+k):
        positive k means the input leads the residual.
    cross_band : float
        99 % band 2.58 sqrt(R_ee(0)R_uu(0) + 2 sum_{k=1}^{max_lag-1} R_ee(k)R_uu(k))
        / (sqrt(N) sqrt(R_ee(0)R_uu(0))).
    auto_inside, cross_inside : float
        Fraction of lags inside the band (auto: lags 1..max_lag; cross: all).
    output_name, input_name : str
        Signal names, for labels.
    time_unit : str
        Unit of ``t`` (default ``"s"``).
    """

    residuals: np.ndarray
    t: np.ndarray
    start: int
    lags: np.ndarray
    auto: np.ndarray
    auto_band: float
    cross_lags: np.ndarray
    cross: np.ndarray
    cross_band: float
    auto_inside: float
    cross_inside: float
    output_name: str = "y"
    input_name: str = "u"
    time_unit: str = "s"


def resid(model, data, max_lag=25):
    """Residual analysis (MATLAB ``resid``) with biased correlations.

    The residuals are the one-step prediction errors on the samples
    ``nmax .. N-1``, i.e. exactly the rows ARX estimation uses; the first
    ``nmax`` samples (whose predictor would need data before the record) are
    left out rather than predicted from zero initial conditions.  On the
    estimation data, ``sum(e**2) / data.N == model.loss``.  All correlations
    use the ``N - nmax`` residuals and the input over the same samples.

    Parameters
    ----------
    model : ARXModel
        Model under test.
    data : IOData
        Data (input [input_unit], output [output_unit]).
    max_lag : int
        Largest lag [samples] (MATLAB default 25).

    Returns
    -------
    ResidResult
    """
    max_lag = integer(max_lag, "max_lag")
    _check_same_ts("resid", model.Ts, data.Ts, "the model", "the data")
    start = model.nmax
    e = data.y[start:] - model.predict(data, start=start)
    u = data.u[start:]
    N = e.size
    if max_lag < 1 or max_lag >= N:
        raise ValueError(f"max_lag = {max_lag} must be in [1, {N - 1}] for {N} residuals")
    lags = np.arange(max_lag + 1)
    Ree = xcorr_biased(e, e, lags)
    Ruu = xcorr_biased(u, u, lags)
    if Ree[0] == 0 or Ruu[0] == 0:
        raise ValueError("residuals or input are identically zero: correlations undefined")
    auto = Ree / Ree[0]
    auto_band = Z99 / np.sqrt(N)
    cross_lags = np.arange(-max_lag, max_lag + 1)
    scale = np.sqrt(Ree[0] * Ruu[0])
    cross = xcorr_biased(u, e, cross_lags) / scale
    var = Ree[0] * Ruu[0] + 2.0 * float(Ree[1:max_lag] @ Ruu[1:max_lag])
    cross_band = Z99 * np.sqrt(max(var, 0.0)) / (np.sqrt(N) * scale)
    return ResidResult(residuals=e, t=data.t[start:], start=start, lags=lags, auto=auto,
                       auto_band=float(auto_band), cross_lags=cross_lags, cross=cross,
                       cross_band=float(cross_band),
                       auto_inside=float(np.mean(np.abs(auto[1:]) <= auto_band)),
                       cross_inside=float(np.mean(np.abs(cross) <= cross_band)),
                       output_name=data.output_name, input_name=data.input_name,
                       time_unit=data.time_unit)


# ====================================================================== arxstruc
@dataclass(frozen=True, eq=False)
class OrderTable:
    """Result of :func:`arxstruc`: one row per candidate order.

    Attributes
    ----------
    table : pandas.DataFrame
        Columns ``na, nb, nk, d, loss, fpe, aic, note``: ``loss`` is the validation
        loss (sum of squared one-step errors over the common rows divided by
        their number) [output_unit^2]; ``fpe`` = loss (1 + 2d/N) and
        ``aic`` = loss (1 + 2d/(N - nmax)) (MATLAB ``selstruc(V,'aic')``),
        with N the estimation record length.  A candidate the estimation data cannot
        estimate (a rank-deficient regressor: the input does not excite those orders) has
        ``inf`` in all three and the reason in ``note`` (empty for the others), so it is never picked.
    nmax : int
        The common number of dropped rows.
    N : int
        Estimation record length.
    """

    table: object
    nmax: int
    N: int

    def select(self, criterion="aic"):
        """Orders minimising a column of :attr:`table`.

        Parameters
        ----------
        criterion : {"aic", "loss", "fpe"}
            Column to minimise.

        Returns
        -------
        tuple of int
            ``(na, nb, nk)``.
        """
        if criterion not in ("aic", "loss", "fpe"):
            raise ValueError(f"criterion must be 'aic', 'loss' or 'fpe', got {criterion!r}")
        row = self.table.loc[self.table[criterion].idxmin()]
        return int(row.na), int(row.nb), int(row.nk)

    @property
    def best(self):
        """tuple of int: orders chosen by ``'aic'``."""
        return self.select("aic")

    @property
    def best_loss(self):
        """tuple of int: orders with the smallest validation loss."""
        return self.select("loss")


def arxstruc(est, val, na_range, nb_range, nk_range):
    """Fit every ARX order on ``est`` and score it on ``val`` (MATLAB ``arxstruc``).

    All candidates drop the same first ``nmax = max over candidates of
    max(na, nb+nk-1)`` samples, both for estimation and for validation, so
    the losses are comparable.

    Parameters
    ----------
    est, val : IOData
        Estimation and validation data.
    na_range, nb_range, nk_range : iterable of int
        Candidate orders (all combinations are tried).

    Returns
    -------
    OrderTable
        A candidate that cannot be estimated is listed with ``inf`` loss and its reason, and
        the others are ranked (MATLAB's ``arxstruc`` likewise scores every candidate).

    Raises
    ------
    ValueError
        No candidates, different sampling times, too short validation data, or no candidate
        estimable (the first reason is given).
    """
    import pandas as pd

    cands = list(itertools.product(na_range, nb_range, nk_range))
    if not cands:
        raise ValueError("no candidate orders")
    _check_same_ts("arxstruc", est.Ts, val.Ts, "the estimation data", "the validation data")
    nmax = max(nmax_of(int(a), int(b), int(k)) for a, b, k in cands)
    rows = []
    n_val = val.N - nmax
    if n_val < 1:
        raise ValueError(f"validation data has {val.N} samples, fewer than nmax + 1 = {nmax + 1}")
    for na, nb, nk in cands:
        check_orders(int(na), int(nb), int(nk))
        try:
            m = arx(est, na, nb, nk, start=nmax)
        except ValueError as exc:      # this candidate only: the input does not excite these orders
            d = int(na) + int(nb)
            rows.append(dict(na=int(na), nb=int(nb), nk=int(nk), d=d, loss=np.inf, fpe=np.inf, aic=np.inf,
                             note=f"not estimable: {exc}"))
            continue
        e = val.y[nmax:] - m.predict(val, start=nmax)
        V = float(e @ e) / n_val
        d = m.n_params
        rows.append(dict(na=m.na, nb=m.nb, nk=m.nk, d=d, loss=V,
                         fpe=fpe_paper(V, d, est.N), aic=V * (1 + 2 * d / (est.N - nmax)), note=""))
    table = pd.DataFrame(rows)
    if not np.isfinite(table["loss"]).any():
        raise ValueError(f"arxstruc: no candidate order can be estimated; {table['note'].iloc[0]}")
    return OrderTable(table=table, nmax=nmax, N=est.N)


def selstruc(order_table, criterion="aic"):
    """Pick orders from an :class:`OrderTable` (MATLAB ``selstruc``).

    Parameters
    ----------
    order_table : OrderTable
        Output of :func:`arxstruc`.
    criterion : {"aic", "loss", "fpe"}
        ``'aic'`` minimises V(1 + 2d/(N - nmax)); ``'loss'`` the plain
        validation loss.

    Returns
    -------
    tuple of int
        ``(na, nb, nk)``.
    """
    return order_table.select(criterion)


def persistence_loss(data, start=1):
    """Loss of the no-change predictor y^(t) = y(t-1), the yardstick of an ARX model's loss.

    A one-step predictor that is not clearly better than repeating the last sample has learnt
    nothing from the input.  Comparing the ARX loss with ``var(y)`` instead says little: on a
    slow or integrating axis any predictor follows the slow motion one step ahead, and on a fast
    noisy one a good model's loss is the noise, however small ``var(y)`` makes it look.

    Parameters
    ----------
    data : IOData
        Estimation data (output ``y`` [output_unit]).
    start : int
        First row (0-based), as the model's: ``model.nmax`` [samples], at least 1.

    Returns
    -------
    float
        ``sum_{t=start}^{N-1} (y(t) - y(t-1))^2 / N`` [output_unit^2], N counting every sample,
        as the ARX loss does (MATLAB's convention).

    Raises
    ------
    ValueError
        ``start`` below 1 or not below N.
    """
    y = np.asarray(data.y, float)
    start = integer(start, "start", minimum=1)
    if start >= y.size:
        raise ValueError(f"persistence_loss: start = {start} leaves no row of the {y.size} samples")
    dy = y[start:] - y[start - 1:-1]
    return float(dy @ dy) / y.size


# ====================================================================== facts
def _at_one(p, tol, integrator_tol):
    """Poles taken as integrators: within ``tol`` of z = 1, or real in (1, 1 + integrator_tol]."""
    p = np.asarray(p, complex)
    return (np.abs(p - 1) <= tol) | ((np.abs(p.imag) <= tol) & (p.real > 1) & (p.real <= 1 + integrator_tol))


@dataclass(frozen=True, eq=False)
class ModelFacts:
    """Result of :func:`model_facts`.

    Attributes
    ----------
    poles, zeros : numpy.ndarray
        Complex poles and finite zeros in z.
    integrator : bool
        A pole lies within ``tol`` of z = 1, or is real in (1, 1 + ``integrator_tol``].
    n_integrators : int
        Number of such poles.
    stable : bool
        All poles satisfy |p| < 1 - tol (asymptotically stable).
    marginally_stable : bool
        Not stable, no pole outside |z| = 1 + tol other than integrators, and the poles on
        the unit circle (within tol) are simple.
    minimum_phase : bool
        All finite zeros satisfy |z| < 1 - tol.
    max_pole_radius, max_zero_radius : float
        Largest |p| and |z| (0 when there are no zeros).
    tol : float
        Tolerance used [-].
    integrator_tol : float
        How far outside z = 1 a real pole still counts as an integrator [-].
    """

    poles: np.ndarray
    zeros: np.ndarray
    integrator: bool
    n_integrators: int
    stable: bool
    marginally_stable: bool
    minimum_phase: bool
    max_pole_radius: float
    max_zero_radius: float
    tol: float
    integrator_tol: float = 0.0

    def summary(self, digits: int = 4) -> dict:
        """The facts as a flat dict of rounded, printable values (for tables).

        Parameters
        ----------
        digits : int
            Decimals kept for pole and zero positions and radii.

        Returns
        -------
        dict
            ``"poles (z != 0)"``, ``"zeros"`` (str, comma-separated complex positions in z,
            dimensionless, ``"-"`` if none); ``"poles at z = 0 (delay)"`` (int, number of delay
            poles [samples]); ``"max |pole|"``, ``"max |zero|"`` (float, radii in z [-]);
            ``"integrator (pole at z = 1)"``, ``"asymptotically stable"``, ``"marginally stable"``,
            ``"minimum phase"`` (bool).
        """
        def fmt(values):
            nz = values[np.abs(values) > 10.0 ** -digits]  # delay poles at z = 0 are listed separately
            return ", ".join(f"{complex(round(v.real, digits), round(v.imag, digits)):.{digits}g}"
                             for v in sorted(nz, key=lambda v: (round(v.real, 9), v.imag))) or "-"
        return {
            "poles (z != 0)": fmt(self.poles),
            "poles at z = 0 (delay)": int(np.sum(np.abs(self.poles) <= 10.0 ** -digits)),
            "zeros": fmt(self.zeros),
            "max |pole|": round(self.max_pole_radius, digits),
            "max |zero|": round(self.max_zero_radius, digits),
            "integrator (pole at z = 1)": self.integrator,
            "asymptotically stable": self.stable,
            "marginally stable": self.marginally_stable,
            "minimum phase": self.minimum_phase,
        }

    def describe(self) -> str:
        """The facts in one sentence: stability, integrator and phase.

        Returns
        -------
        str
            E.g. ``"marginally stable (a pole on the unit circle); an integrator at z = 1; minimum
            phase"``.
        """
        p = np.asarray(self.poles, complex)
        at_one = _at_one(p, self.tol, self.integrator_tol)
        outside = p[(np.abs(p) > 1 + self.tol) & ~at_one]
        if self.marginally_stable:
            kind = "marginally stable (a pole on the unit circle)"
        elif self.stable:
            kind = "stable"
        elif outside.size:
            where = ", ".join(f"z = {v.real:.4g}" if abs(v.imag) <= self.tol else f"z = {v:.4g} (|z| = {abs(v):.4g})"
                              for v in sorted(outside, key=lambda v: -abs(v)))
            kind = f"unstable (pole{'s' if outside.size > 1 else ''} outside the unit circle at {where})"
        else:                                  # repeated poles on the unit circle
            kind = "unstable"
        off = p[at_one & (np.abs(p - 1) > self.tol)]
        if not self.integrator:
            integ = "no integrator"
        elif off.size:
            at = ", ".join(f"{v.real:.4g}" for v in sorted(off, key=lambda v: v.real))
            n = "an integrator" if self.n_integrators == 1 else f"{self.n_integrators} integrators"
            integ = f"{n}: pole at z = {at}, within {self.integrator_tol:g} of z = 1"
        else:
            integ = "an integrator at z = 1" if self.n_integrators == 1 else f"{self.n_integrators} integrators at z = 1"
        return f"{kind}; {integ}; {'minimum phase' if self.minimum_phase else 'non-minimum phase'}"


def model_facts(model, tol=1e-3, integrator_tol=1e-2):
    """Poles, zeros and stability facts of a discrete model.

    Parameters
    ----------
    model : ARXModel or control.TransferFunction
        Discrete SISO model.
    tol : float
        Distance in the z-plane within which a pole counts as "at z = 1" or
        "on the unit circle" (default 1e-3) [-].
    integrator_tol : float
        A real pole in (1, 1 + integrator_tol] also counts as an integrator [-]: a position
        that integrates velocity, identified from a short or closed-loop record, often gets
        its pole at 1.003 rather than 1; it is reported with its value (default 1e-2, i.e. a
        growth of at most 1 % per sample).  A pole further out is unstable.

    Returns
    -------
    ModelFacts
    """
    if isinstance(model, ARXModel):
        p, z = model.poles(), model.zeros()
    else:
        p = np.asarray(model.poles(), complex)
        z = np.asarray(model.zeros(), complex)
    r = np.abs(p)
    at_one = _at_one(p, tol, integrator_tol)
    on = (np.abs(r - 1) <= tol) | at_one
    n_int = int(np.sum(at_one))
    stable = bool(np.all(r < 1 - tol))
    pc = p[on]
    simple = all(np.abs(pc[i] - pc[j]) > tol for i in range(pc.size) for j in range(i + 1, pc.size))
    marg = (not stable) and bool(np.all((r <= 1 + tol) | at_one)) and simple
    zr = np.abs(z)
    return ModelFacts(poles=p, zeros=z, integrator=n_int > 0, n_integrators=n_int, stable=stable,
                      marginally_stable=marg, minimum_phase=bool(np.all(zr < 1 - tol)),
                      max_pole_radius=float(r.max()) if r.size else 0.0,
                      max_zero_radius=float(zr.max()) if zr.size else 0.0, tol=float(tol),
                      integrator_tol=float(integrator_tol))


def integrating_gain(A, B, Ts):
    """Velocity gain of a discrete model with a pole at z = 1: ``B(1) / A_r(1) / Ts``, ``A = (1 - q^-1) A_r``.

    Parameters
    ----------
    A, B : array_like
        Polynomials in q^-1 (MATLAB convention); ``A``'s pole nearest z = 1 is divided out.
    Ts : float
        Sample interval [s].

    Returns
    -------
    float
        The gain from the input to the output's rate of change [output unit / (s input unit)].
    """
    A = np.asarray(A, dtype=float)
    roots = np.roots(A)
    one = roots[np.argmin(np.abs(roots - 1.0))].real
    A_r = np.polydiv(A, [1.0, -one])[0]
    return float(np.sum(B) / np.sum(A_r) / Ts)
