"""The paper's published numbers, labelled as the paper's.

Source: "PID Controller Tuning for Electro Hydraulic Actuator using Radial
Basis Function Neural Network" (the workbook's reference paper).  Nothing here
is computed by ehatools; notebooks and tests show these values *beside* the
numbers that ehatools computes, never in place of them.

Attributes
----------
TS : float
    Sampling time of the identification data [s].
N_SAMPLES : int
    Length of the identification record [samples].
ESTIMATION, VALIDATION : tuple of int
    The paper's 1-based inclusive sample ranges (1-1001, 1001-2000).
ORDERS : tuple of int
    ARX orders (na, nb, nk) of the paper's model ARX331.
A, B : numpy.ndarray
    Eq. (18) polynomials in q^-1, MATLAB convention (B with nk leading zeros).
LOSS, FPE : float
    Loss function and FPE reported for ARX331 (paper-era FPE = V(1 + 2d/N)).
N_PARAMS : int
    Number of estimated parameters of ARX331 (na + nb = 6).
N_ESTIMATION : int
    Samples in the estimation data (1001).
FIT_PERCENT : float
    Best fit on the validation data [%] (Fig. 6).
D, D_LARGE : ehatools.DesignSpace
    Table 1's initial space D (540 configurations) and large space D' (1560).
D_COUNT, D_LARGE_COUNT : int
    The configuration counts printed in Table 1.
TABLE2 : dict
    Table 2's best gains: ``{"step": (Kp, Ki, Kd), "sine": (Kp, Ki, Kd)}``.
RBF_CENTRES, RBF_SPREAD, RBF_GOAL : int, float, float
    The paper's RBF settings (30 centres, spread beta = 200, error goal 0.1); :func:`rbf_network`
    builds the network with them.
"""

import numpy as np

from . import defaults as _defaults
from .design import DesignSpace
from .rbf import RBFNetwork

__all__ = [
    "TS", "N_SAMPLES", "ESTIMATION", "VALIDATION", "ORDERS", "A", "B",
    "LOSS", "FPE", "N_PARAMS", "N_ESTIMATION", "FIT_PERCENT",
    "D", "D_LARGE", "D_COUNT", "D_LARGE_COUNT", "TABLE2",
    "RBF_CENTRES", "RBF_SPREAD", "RBF_GOAL", "eq18_tf", "rbf_network",
]

TS = _defaults.TS
N_SAMPLES = 2000
ESTIMATION = (1, 1001)
VALIDATION = (1001, 2000)
ORDERS = (3, 3, 1)

A = np.array([1.0, -2.237, 1.818, -0.581])
B = np.array([0.0, 0.3937, -0.5916, 0.3108])

LOSS = 0.0209026
FPE = 0.0211532
N_PARAMS = 6
N_ESTIMATION = 1001
FIT_PERCENT = 96.75

D = DesignSpace(kp_spec=(0.5, 0.015, 0.9), ki_spec=(0.05, 0.015, 0.07), kd_spec=(0.0001, 0.001, 0.01), name="D (Table 1)")
D_LARGE = DesignSpace(kp_spec=(0.55, 0.011, 0.97), ki_spec=(0.04, 0.011, 0.08), kd_spec=(0.0001, 0.001, 0.01), name="D' (Table 1)")
D_COUNT = 540
D_LARGE_COUNT = 1560

TABLE2 = {"step": (0.709, 0.07, 0.0091), "sine": (0.968, 0.04, 0.0091)}

RBF_CENTRES = 30
RBF_SPREAD = 200.0
RBF_GOAL = 0.1


def eq18_tf():
    """Eq. (18) as a discrete ``control.TransferFunction`` with ``dt = TS``.

    Returns
    -------
    control.TransferFunction
        B(z)/A(z) in positive powers of z (numerator ``B``, denominator ``A``;
        both have length 4, so the leading zero of ``B`` gives one sample of delay).
    """
    import control as ct

    return ct.tf(B, A, TS)


def rbf_network(error="mse"):
    """The paper's network settings: raw gains, spread 200, goal 0.1, at most 30 centres.

    Parameters
    ----------
    error : {"mse", "sse"}
        Whether the goal 0.1 [target unit^2] applies to the mean or the sum of squared errors.

    Returns
    -------
    RBFNetwork
        Unfitted network with ``spread=200`` [raw gain units], ``goal=0.1``, ``max_neurons=30``,
        ``scale=None``.
    """
    return RBFNetwork(spread=RBF_SPREAD, goal=RBF_GOAL, max_neurons=RBF_CENTRES, scale=None, error=error)
