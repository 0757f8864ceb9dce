"""ARX estimation with MATLAB System Identification Toolbox conventions.

Model: ``A(q) y(t) = B(q) u(t) + e(t)`` with

    A(q) = 1 + a1 q^-1 + ... + a_na q^-na
    B(q) = b1 q^-nk + ... + b_nb q^-(nk+nb-1)

``B`` is stored as in MATLAB, with ``nk`` leading zeros (length ``nk + nb``).
The regressor is ``phi(t) = [-y(t-1) ... -y(t-na), u(t-nk) ... u(t-nk-nb+1)]``;
rows run over ``t = nmax+1 .. N`` (1-based) with ``nmax = max(na, nb+nk-1)``:
the first ``nmax`` samples are dropped, not zero padded.  ``theta`` is the
least-squares solution computed by a QR factorisation.

Loss ``V = SSE / N`` with ``N`` the number of *all* samples in the estimation
data.  Two FPE definitions are in use and both are offered:
``fpe`` = V(1 + 2d/N) (MATLAB of the paper's era, iddemo1; the default) and
``fpe_matlab`` = V(1 + d/N)/(1 - d/N) (current MATLAB documentation).
"""

from dataclasses import dataclass, field
import math
import numbers

import numpy as np
from scipy import linalg, signal

from ._checks import check_bounded, integer, positive_ts
from .iodata import IOData

__all__ = ["ARXModel", "arx", "check_orders", "check_excitation", "fpe_paper", "fpe_current",
           "nmax_of"]


def _check_fpe_args(V, d, N, where):
    if not (np.isfinite(V) and V >= 0):
        raise ValueError(f"{where}: loss V must be finite and >= 0, got {V!r}")
    if not d >= 0:
        raise ValueError(f"{where}: number of parameters d must be >= 0, got {d!r}")
    if not N > 0:
        raise ValueError(f"{where}: number of samples N must be > 0, got {N!r}")


def fpe_paper(V, d, N):
    """Paper-era FPE = V(1 + 2d/N) (MATLAB 7.x, iddemo1).

    Parameters
    ----------
    V : float
        Loss function [output_unit^2].
    d : int
        Number of estimated parameters.
    N : int
        Number of estimation samples.

    Returns
    -------
    float
        FPE [output_unit^2].
    """
    _check_fpe_args(V, d, N, "fpe_paper")
    return V * (1.0 + 2.0 * d / N)


def fpe_current(V, d, N):
    """Current MATLAB FPE = V(1 + d/N)/(1 - d/N).

    Parameters
    ----------
    V, d, N : float, int, int
        Loss function [output_unit^2], number of estimated parameters and number of
        estimation samples (here N > d), as in :func:`fpe_paper`.

    Returns
    -------
    float
        The current FPE [output_unit^2].

    Raises
    ------
    ValueError
        If ``N <= d`` (the formula has a pole at N = d) or an argument is invalid.
    """
    _check_fpe_args(V, d, N, "fpe_current")
    if N <= d:
        raise ValueError(f"fpe_current: needs N > d, got N = {N}, d = {d}")
    return V * (1.0 + d / N) / (1.0 - d / N)


def _ln(V):
    return math.log(V) if V > 0 else -math.inf


def nmax_of(na, nb, nk):
    """Number of leading samples without a full regressor, ``max(na, nb+nk-1)``.

    Parameters
    ----------
    na, nb, nk : int
        ARX orders and input delay [samples].

    Returns
    -------
    int
        ``nmax`` [samples].
    """
    return max(na, nb + nk - 1)


def check_orders(na, nb, nk):
    """Validate ARX orders; raise ValueError naming the bad one.

    Parameters
    ----------
    na, nb, nk : int
        Orders: ``na >= 0``, ``nb >= 1``, delay ``nk >= 0`` [samples].

    Returns
    -------
    tuple of int
        ``(na, nb, nk)`` as Python ints.
    """
    out = []
    for name, v, lo in (("na", na, 0), ("nb", nb, 1), ("nk", nk, 0)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise ValueError(f"{name} must be an integer, got {v!r}")
        if v < lo:
            raise ValueError(f"{name} must be >= {lo}, got {v}")
        out.append(int(v))
    return tuple(out)


def check_excitation(data, na, nb, nk, start=None):
    """Check that ``data`` can support an ARX(na, nb, nk) fit.

    Parameters
    ----------
    data : IOData
        Estimation data.
    na, nb, nk : int
        ARX orders and delay [samples].
    start : int, optional
        First regression row (0-based); default ``nmax``.

    Raises
    ------
    ValueError
        If the input or the output is constant, a signal is so large that its
        sums of squares overflow, or there are fewer than ``start + na + nb + 1``
        samples (more equations than parameters).
    """
    na, nb, nk = check_orders(na, nb, nk)
    d = na + nb
    start = nmax_of(na, nb, nk) if start is None else integer(start, "start")
    need = start + d + 1
    if data.N < need:
        raise ValueError(f"too few samples: N = {data.N} for na = {na}, nb = {nb}, nk = {nk} "
                         f"(first {start} samples dropped, {d} parameters); at least {need} needed")
    if np.ptp(data.u) == 0:
        raise ValueError(f"input '{data.input_name}' is constant (std = 0) and does not "
                         "excite the system")
    if np.ptp(data.y) == 0:
        raise ValueError(f"output '{data.output_name}' is constant (every sample = {float(data.y[0])!r}): "
                         "it carries no response to identify (check the output column and sensor)")
    big = math.sqrt(np.finfo(float).max / (4 * data.N * max(d, 1)))   # squares and sums stay finite
    for name, v in ((data.input_name, data.u), (data.output_name, data.y)):
        peak = float(np.max(np.abs(v)))
        if peak > big:
            raise ValueError(f"signal '{name}' reaches |{peak:.3g}|: the least-squares sums of squares would "
                             f"overflow float64 (limit about {big:.3g} for N = {data.N}); rescale the data "
                             "(e.g. another unit)")


def _regressor(y, u, na, nb, nk, start):
    """Rows ``t = start..N-1`` of [-y(t-1..t-na), u(t-nk..t-nk-nb+1)]."""
    N = y.size
    t = np.arange(start, N)
    cols = [-y[t - i] for i in range(1, na + 1)] + [u[t - nk - j] for j in range(nb)]
    return np.column_stack(cols), y[t]


@dataclass(frozen=True, eq=False)
class ARXModel:
    """Discrete SISO ARX model ``A(q) y(t) = B(q) u(t) + e(t)``.

    Parameters
    ----------
    A : array_like
        ``[1, a1, ..., a_na]``, coefficients of powers of q^-1.
    B : array_like
        ``[0]*nk + [b1, ..., b_nb]`` [output_unit/input_unit].
    Ts : float
        Sampling time [s].
    nk : int, optional
        Input delay [samples]; default: the number of leading zeros of ``B``.
    N : int, optional
        Number of samples of the estimation data (None if not estimated).
    loss : float, optional
        Loss function V = SSE/N [output_unit^2] (None if not estimated).
    cov : numpy.ndarray, optional
        Covariance of ``theta = [a1..a_na, b1..b_nb]``.
    input_name, output_name, input_unit, output_unit, time_unit : str
        Signal labels and units copied from the estimation data.
    u_offset : float, optional
        Constant input offset u0 [input_unit] of the model
        ``A(q) y(t) = B(q) (u(t) - u0) + e(t)`` (default 0: the plain ARX model).
        Estimated by ``arx(..., input_offset=True)``; :meth:`predict` and
        :meth:`simulate` subtract it from the input they are given.
    u_offset_std : float, optional
        Standard deviation of the estimated ``u_offset`` [input_unit] (first-order
        propagation of the LS covariance; None if not estimated).

    Attributes
    ----------
    na, nb, nk : int
        Orders and delay [samples].
    n_params : int
        d = na + nb.
    nmax : int
        max(na, nb + nk - 1) [samples].
    fpe, fpe_matlab, naic, aic, bic : float or None
        Criteria (None for a model that was not estimated, i.e. without both
        ``loss`` and ``N``); ``fpe`` is the
        paper-era V(1 + 2d/N), ``fpe_matlab`` the current V(1+d/N)/(1-d/N),
        ``naic`` = ln V + 2d/N, ``aic`` = N ln V + 2d + N(ln 2 pi + 1),
        ``bic`` = N ln V + N(ln 2 pi + 1) + d ln N.
    """

    A: np.ndarray
    B: np.ndarray
    Ts: float
    nk: int = None
    N: int = None
    loss: float = None
    cov: np.ndarray = field(default=None, repr=False)
    input_name: str = "u"
    output_name: str = "y"
    input_unit: str = ""
    output_unit: str = ""
    time_unit: str = "s"
    u_offset: float = 0.0
    u_offset_std: float = None

    def __post_init__(self):
        A = np.array(self.A, dtype=float).ravel()
        B = np.array(self.B, dtype=float).ravel()
        if A.size < 1 or A[0] != 1.0:
            raise ValueError(f"A must start with 1, got {A[:1]}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ValueError("A and B must be finite")
        nz = np.flatnonzero(B)
        if self.nk is None and nz.size == 0:
            raise ValueError("B is all zeros: give nk explicitly")
        nk = int(nz[0]) if self.nk is None else int(self.nk)
        if nk < 0 or np.any(B[:nk] != 0) or B.size <= nk:
            raise ValueError(f"B = {B} is inconsistent with nk = {nk} (needs nk leading zeros)")
        positive_ts(self.Ts)
        A.setflags(write=False)
        B.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "nk", nk)
        object.__setattr__(self, "Ts", float(self.Ts))
        if not np.isfinite(self.u_offset):
            raise ValueError(f"u_offset must be finite [{self.input_unit or 'input unit'}], got {self.u_offset!r}")
        object.__setattr__(self, "u_offset", float(self.u_offset))

    # ---------------------------------------------------------- orders
    @property
    def na(self):
        """int: order of A."""
        return self.A.size - 1

    @property
    def nb(self):
        """int: number of B coefficients after the delay."""
        return self.B.size - self.nk

    @property
    def n_params(self):
        """int: d = na + nb."""
        return self.na + self.nb

    @property
    def nmax(self):
        """int: samples without a full regressor, max(na, nb + nk - 1)."""
        return nmax_of(self.na, self.nb, self.nk)

    @property
    def theta(self):
        """numpy.ndarray: ``[a1..a_na, b1..b_nb]``."""
        return np.concatenate([self.A[1:], self.B[self.nk:]])

    @property
    def std(self):
        """numpy.ndarray or None: standard deviations of :attr:`theta`."""
        return None if self.cov is None else np.sqrt(np.diag(self.cov))

    # ---------------------------------------------------------- criteria
    def _estimated(self):
        return self.loss is not None and self.N is not None

    @property
    def fpe(self):
        """float or None: paper-era FPE = V(1 + 2d/N) [output_unit^2] (default)."""
        return None if not self._estimated() else fpe_paper(self.loss, self.n_params, self.N)

    @property
    def fpe_matlab(self):
        """float or None: current-MATLAB FPE = V(1 + d/N)/(1 - d/N) [output_unit^2]."""
        return None if not self._estimated() else fpe_current(self.loss, self.n_params, self.N)

    @property
    def naic(self):
        """float or None: normalised AIC = ln V + 2d/N."""
        return None if not self._estimated() else _ln(self.loss) + 2 * self.n_params / self.N

    @property
    def aic(self):
        """float or None: AIC = N ln V + 2d + N(ln 2 pi + 1)."""
        if not self._estimated():
            return None
        return self.N * _ln(self.loss) + 2 * self.n_params + self.N * (math.log(2 * math.pi) + 1)

    @property
    def bic(self):
        """float or None: BIC = N ln V + N(ln 2 pi + 1) + d ln N."""
        if not self._estimated():
            return None
        return (self.N * _ln(self.loss) + self.N * (math.log(2 * math.pi) + 1)
                + self.n_params * math.log(self.N))

    # ---------------------------------------------------------- LTI views
    def _padded(self):
        L = max(self.A.size, self.B.size)
        num = np.zeros(L)
        den = np.zeros(L)
        num[:self.B.size] = self.B
        den[:self.A.size] = self.A
        return num, den

    def to_tf(self):
        """Return B(q^-1)/A(q^-1) as a ``control.TransferFunction`` with ``dt = Ts``.

        Both polynomials are padded with trailing zeros to the same length
        ``L`` and read as coefficients of z^(L-1) ... z^0, which multiplies
        numerator and denominator by the same z^(L-1).

        Returns
        -------
        control.TransferFunction
            Gain [output_unit/input_unit], ``dt = Ts`` [s].
        """
        import control as ct

        num, den = self._padded()
        return ct.tf(num, den, self.Ts)

    def poles(self):
        """Poles in z of :meth:`to_tf`, including the delay poles at z = 0.

        Returns
        -------
        numpy.ndarray
            Complex poles, ``max(na, nb + nk - 1)`` of them.
        """
        _, den = self._padded()
        return np.roots(den).astype(complex)

    def zeros(self):
        """Finite zeros in z of B (roots of ``B`` with its leading zeros removed).

        Returns
        -------
        numpy.ndarray
            Complex zeros, ``nb - 1`` of them.
        """
        return np.roots(self.B[self.nk:]).astype(complex)

    # ---------------------------------------------------------- time domain
    def predict(self, data, start=None):
        """One-step-ahead prediction yhat(t | t-1) = (1 - A(q)) y(t) + B(q) u(t).

        Parameters
        ----------
        data : IOData
            Input [input_unit] and output [output_unit] record.
        start : int, optional
            First predicted sample (0-based).  Default ``nmax``: the same rows
            as the estimation, so ``sum((y[nmax:] - yhat)**2) / N == loss`` on
            the estimation data.  The first ``start`` samples are not predicted
            (their predictor would need samples before the record); they are
            left out of the returned array, not zero padded.

        Returns
        -------
        numpy.ndarray
            Predictions for samples ``start .. N-1`` [output_unit].
        """
        start = self.nmax if start is None else int(start)
        if start < self.nmax or start >= data.N:
            raise ValueError(f"start = {start} must lie in [nmax = {self.nmax}, N = {data.N})")
        ar = np.concatenate([[0.0], -self.A[1:]])
        yhat = signal.lfilter(self.B, [1.0], data.u - self.u_offset) + signal.lfilter(ar, [1.0], data.y)
        return yhat[start:]

    def simulate(self, u, *, y_past=None, u_past=None):
        """Pure simulation y = B(q)/A(q) u (infinite-horizon prediction).

        Parameters
        ----------
        u : array_like or IOData
            Input [input_unit] (the ``u`` of an IOData).
        y_past : array_like, optional
            Outputs before the first sample, ``[y(-1), y(-2), ...]`` [output_unit];
            default zeros (zero initial conditions).
        u_past : array_like, optional
            Inputs before the first sample, ``[u(-1), u(-2), ...]`` [input_unit],
            measured from ``u_offset`` like ``u``; default zeros (i.e. ``u = u_offset``).

        Returns
        -------
        numpy.ndarray
            Simulated output [output_unit], same length as ``u``.

        Raises
        ------
        ValueError
            If the simulation diverges to a non-finite value (an unstable model over
            a long record); the message names the largest pole modulus and the sample.
        """
        u = np.asarray(u.u if isinstance(u, IOData) else u, dtype=float) - self.u_offset
        zi = None
        if y_past is not None or u_past is not None:
            zi = signal.lfiltic(self.B, self.A, np.zeros(0) if y_past is None else y_past,
                                np.zeros(0) if u_past is None else u_past)
            y, _ = signal.lfilter(self.B, self.A, u, zi=zi)
        else:
            y = signal.lfilter(self.B, self.A, u)
        check_bounded(self, y, "ARXModel.simulate")
        return y

    def free_response(self, n):
        """Output from each unit initial state of the filter, with zero input.

        The state is that of :func:`scipy.signal.lfilter` (transposed direct
        form II, ``max(na, nb + nk - 1)`` states; observable), so any
        simulation is ``simulate(u) + free_response(n) @ x0``.

        Parameters
        ----------
        n : int
            Number of samples.

        Returns
        -------
        numpy.ndarray
            Shape ``(n, nx)`` [output_unit per unit state].

        Raises
        ------
        ValueError
            If the free response diverges to a non-finite value (see :meth:`simulate`).
        """
        L = max(self.A.size, self.B.size)
        nx = L - 1
        F = np.zeros((n, nx))
        for j in range(nx):
            zi = np.zeros(nx)
            zi[j] = 1.0
            F[:, j], _ = signal.lfilter(self.B, self.A, np.zeros(n), zi=zi)
        check_bounded(self, F, "ARXModel.free_response")
        return F

    # ---------------------------------------------------------- display
    def __str__(self):
        def poly(name, c, first):
            terms = []
            for k, ck in enumerate(c):
                if ck == 0 and not (k == 0 and first):
                    continue
                mag = f"{abs(ck):.4g}"
                pw = "" if k == 0 else f" q^-{k}"
                if not terms:
                    terms.append(("-" if ck < 0 else "") + mag + pw)
                else:
                    terms.append(("- " if ck < 0 else "+ ") + mag + pw)
            return f"  {name}(q) = " + " ".join(terms)

        lines = [f"Discrete-time ARX model [na nb nk] = [{self.na} {self.nb} {self.nk}]: "
                 "A(q)y(t) = B(q)u(t) + e(t)",
                 poly("A", self.A, True), poly("B", self.B, False),
                 f"  Sample time: {self.Ts:g} {self.time_unit}"]
        if self._estimated():
            lines.append(f"  Loss function {self.loss:.6g} and FPE {self.fpe:.6g} "
                         f"(paper-era FPE = V(1+2d/N); current MATLAB FPE {self.fpe_matlab:.6g})")
        if self.u_offset != 0.0:
            lines[0] = lines[0].replace("B(q)u(t)", "B(q)(u(t) - u0)")
            lines.append(f"  Input offset u0 = {self.u_offset:.6g} {self.input_unit}".rstrip())
        return "\n".join(lines)


def arx(data, na, nb, nk=1, *, start=None, input_offset=False):
    """Estimate an ARX model by least squares (MATLAB ``arx(data, [na nb nk])``).

    Parameters
    ----------
    data : IOData
        Estimation data: input [input_unit], output [output_unit], Ts [s].
        Remove means first if wanted (``data.detrend()``), or estimate an input
        offset (``input_offset=True``).
    na : int
        Number of A coefficients (poles), >= 0.
    nb : int
        Number of B coefficients, >= 1.
    nk : int, optional
        Input delay [samples], >= 0 (default 1).
    start : int, optional
        First regression row (0-based), >= nmax.  Default ``nmax``
        (MATLAB: the first nmax samples are dropped, not zero padded).
        :func:`ehatools.validation.arxstruc` passes a common value.
    input_offset : bool, optional
        Also estimate a constant input offset u0 [input_unit] of the model
        ``A(q) y = B(q) (u - u0) + e`` (default False).  This is the steady command an
        integrating plant needs to hold still, e.g. a cylinder carrying a hanging load.
        The regression gets one constant regressor whose coefficient is
        ``c = -B(1) u0``; ``u0 = -c / B(1)`` is returned in ``model.u_offset``.  The
        parameter count ``d`` of the criteria stays ``na + nb`` (one more estimated
        constant, as for removed means).  Refused when ``B(1) = 0`` (no static gain,
        the offset is not identifiable).

    Returns
    -------
    ARXModel
        With ``loss`` = SSE/N over all ``N = data.N`` samples and
        ``cov`` = lambda (Phi^T Phi)^-1 with lambda = SSE/(rows - d) (the textbook
        LS covariance; not checked against MATLAB's reported uncertainties).

    Raises
    ------
    ValueError
        Bad orders, too few samples, constant input, or a rank-deficient
        regressor (input not persistently exciting for these orders).

    Examples
    --------
    The paper's ARX221 from the shipped record (samples 1-1001 estimate, MATLAB's ``arx``):

    >>> import ehatools as eha
    >>> data = eha.read_csv("data/eha_multisine.csv")
    >>> model = eha.arx(data[:1001], 2, 2, 1)
    >>> print(model.A.round(4), model.B.round(4))
    [ 1.     -0.9234 -0.0766] [0.     0.0804 0.0477]
    """
    if not isinstance(data, IOData):
        raise ValueError(f"data must be an IOData, got {type(data).__name__}")
    na, nb, nk = check_orders(na, nb, nk)
    nmax = nmax_of(na, nb, nk)
    start = nmax if start is None else integer(start, "start")
    if start < nmax:
        raise ValueError(f"start = {start} is below nmax = {nmax} for [na nb nk] = [{na} {nb} {nk}]")
    check_excitation(data, na, nb, nk, start)
    Phi, Y = _regressor(data.y, data.u, na, nb, nk, start)
    if input_offset:
        Phi = np.column_stack([Phi, np.ones(Phi.shape[0])])
    d = Phi.shape[1]
    Q, R = linalg.qr(Phi, mode="economic")
    sv = linalg.svdvals(R)
    tol = max(Phi.shape) * np.finfo(float).eps * sv[0]
    rank = int(np.sum(sv > tol))
    if rank < d:
        # sv[-1] can be round-off (1e-300 with some BLAS kernels): the ratio is then reported as inf
        cond = sv[0] / sv[-1] if sv[-1] > sv[0] / np.finfo(float).max else np.inf
        raise ValueError(f"regressor for [na nb nk] = [{na} {nb} {nk}] is rank deficient "
                         f"(rank {rank} < {d} parameters, condition number "
                         f"{cond:.3g}): input "
                         f"'{data.input_name}' does not excite the system enough for these orders")
    theta = linalg.solve_triangular(R, Q.T @ Y)
    e = Y - Phi @ theta
    sse = float(e @ e)
    Rinv = linalg.solve_triangular(R, np.eye(d))
    lam = sse / (Phi.shape[0] - d)
    cov = lam * (Rinv @ Rinv.T)
    A = np.concatenate([[1.0], theta[:na]])
    B = np.concatenate([np.zeros(nk), theta[na:na + nb]])
    u0 = 0.0
    u0_std = None
    if input_offset:
        gain_b = float(theta[na:na + nb].sum())                  # B(1)
        if abs(gain_b) <= 1e-12 * max(1.0, float(np.abs(theta[na:na + nb]).max())):
            raise ValueError(f"input_offset: B(1) = {gain_b:.3g} for [na nb nk] = [{na} {nb} {nk}]; "
                             "a model without static gain cannot identify an input offset")
        c = float(theta[-1])
        u0 = -c / gain_b
        # first-order propagation: du0/dc = -1/B(1), du0/db_j = c/B(1)^2
        grad = np.zeros(d)
        grad[na:na + nb] = c / gain_b ** 2
        grad[-1] = -1.0 / gain_b
        u0_std = float(np.sqrt(max(grad @ cov @ grad, 0.0)))
        cov = cov[:na + nb, :na + nb]
    return ARXModel(A=A, B=B, Ts=data.Ts, nk=nk, N=data.N, loss=sse / data.N, cov=cov,
                    input_name=data.input_name, output_name=data.output_name,
                    input_unit=data.input_unit, output_unit=data.output_unit,
                    time_unit=data.time_unit, u_offset=u0, u_offset_std=u0_std)
