"""The paper's rig read back from its published numbers (:func:`read_back_paper_rig`).

The paper publishes its identified model, eq. (18) (:mod:`ehatools.paper`), but not the rig's
physical figures.  This study asks which physical rig eq. (18) would be: it simulates eq. (18)
in a stabilising P loop, reads off its velocity gain (:func:`ehatools.validation.integrating_gain`)
and its complex pole pair, turns them into a flow at full command and into the mass, or the bulk
modulus, that would put the emulator's hydraulic mode on the pair (Merritt 1967, *Hydraulic
Control Systems*: ``omega_h = sqrt(4 beta_e A_p^2 / (V_t m))``), and calibrates the emulator to
the simulated record (:func:`ehatools.calibration.calibrate`) twice: with the pair pinned, and
free.  "Rig" is meant literally: the paper's rig is a physical test bench; this module reads it
back, it does not emulate it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import warnings

import numpy as np
import pandas as pd

from ._checks import finite_real, integer
from .calibration import Calibration, CalibrationWarning, calibrate
from .iodata import IOData
from .measurement import M_TO_CM
from .params import EHAParams
from .validation import integrating_gain

__all__ = ["read_back_paper_rig", "PaperRigReadBack", "DATASHEET_DP"]

#: Pressure drop at which RE 29105 rates the 4WREE6's flow (4-32 L/min at 10 bar) [Pa].
DATASHEET_DP = 10e5


@dataclass(frozen=True, eq=False)
class PaperRigReadBack:
    """What eq. (18) implies for the paper's physical rig (:func:`read_back_paper_rig`).

    Attributes
    ----------
    record : IOData
        The record simulated from eq. (18): closed loop ``u = Kp (r - y)`` [V], position [cm].
    integrating_gain : float
        Eq. (18)'s velocity gain ``B(1) / (A(q) / (1 - q^-1))(1) / Ts`` [cm/(s V)], computed.
    pair : complex
        Eq. (18)'s upper complex pole [-].
    pair_frequency, pair_damping : float
        Its natural frequency ``|ln z| / Ts / (2 pi)`` [Hz] and damping ``-Re(ln z)/|ln z|`` [-].
    flow_full_command : float
        Flow for eq. (18)'s velocity at full command, ``gain u_max A_p`` [m^3/s].
    flow_at_datasheet_dp : float
        The same, scaled by ``sqrt(10 bar / P_s)`` (``q ~ sqrt(dp)``, the whole supply across the
        valve at no load) to RE 29105's rating drop [m^3/s].
    mass_for_pair : float
        The moving mass that puts ``omega_h = sqrt(4 beta_e A_p^2 / (V_t m))`` on the pair, at the
        starting ``bulk_modulus`` [kg].
    bulk_modulus_for_pair : float
        The effective bulk modulus that does so at the starting ``mass`` [Pa].
    pressure_for_mass_pair : float
        Peak load pressure ``mass_for_pair |y''| / A_p`` that the record's acceleration would need
        with that mass [Pa].
    pinned : Calibration
        The emulator with ``bulk_modulus_for_pair`` and the viscous friction of the pair's damping,
        ``rated_flow`` fitted.
    calibration : Calibration
        The emulator from the starting ``params``, the fields ``free`` of :func:`read_back_paper_rig`
        fitted (``calibration.free`` names them): the read-back's own calibration, beside the
        ``pinned`` variant.
    arx_pinned, arx_free : ARXModel
        ARX331 of each calibrated emulator's simulated record (``pinned``'s and ``calibration``'s;
        :func:`ehatools.arxmodel.arx`, as notebook 01); a model without a complex pair shows NaN
        pair columns in :meth:`to_frame`.
    """

    record: IOData
    integrating_gain: float
    pair: complex
    pair_frequency: float
    pair_damping: float
    flow_full_command: float
    flow_at_datasheet_dp: float
    mass_for_pair: float
    bulk_modulus_for_pair: float
    pressure_for_mass_pair: float
    pinned: Calibration
    calibration: Calibration
    arx_pinned: object
    arx_free: object

    def summary(self) -> str:
        """The free fit's report, titled as what it is: the emulator fitted to eq. (18)'s simulated record.

        Not a calibration of the user's record: a notebook prints this whatever its ``CALIBRATION``.

        Returns
        -------
        str
        """
        return self.calibration.summary(title=f"eq. (18) read back: the emulator fitted to eq. (18)'s simulated "
                                              f"record (free: {', '.join(self.calibration.free)})")

    def to_frame(self) -> pd.DataFrame:
        """Eq. (18) and the two calibrated emulators side by side.

        Returns
        -------
        pandas.DataFrame
            Rows ``eq. (18)``, ``emulator, pair pinned``, ``emulator, free``; columns
            ``velocity gain [cm/(s V)]`` (from each ARX331), ``pair |z|``, ``pair angle [rad]``,
            ``pair [Hz]``, ``fit [%]`` (the emulator's output-error fit to the eq. (18) record).
        """
        rows = {"eq. (18)": (self.integrating_gain, self.pair, None)}
        for name, cal, m in (("emulator, pair pinned", self.pinned, self.arx_pinned),
                             ("emulator, free", self.calibration, self.arx_free)):
            rows[name] = (integrating_gain(m.A, m.B, m.Ts), _upper_pole(m.A), cal.fit)
        return pd.DataFrame({k: {"velocity gain [cm/(s V)]": g, "pair |z|": abs(z), "pair angle [rad]": np.angle(z),
                                 "pair [Hz]": _pair_hz(z, self.record.Ts)[0], "fit [%]": f}
                             for k, (g, z, f) in rows.items()}).T


def _upper_pole(A):
    """The complex pole with the largest imaginary part; NaN when every pole is real."""
    roots = np.roots(np.asarray(A, dtype=float))
    roots = roots[roots.imag > 1e-9]
    return complex(roots[np.argmax(roots.imag)]) if roots.size else complex(np.nan, np.nan)


def _pair_hz(z, Ts):
    """Natural frequency [Hz] and damping [-] of the discrete pole ``z`` at the sample interval Ts [s]."""
    s = np.log(z) / Ts
    return float(abs(s) / (2 * math.pi)), float(-s.real / abs(s))


def read_back_paper_rig(params=None, kp=1.0, amplitude=1.5, n_samples=1000, seed=0,
                        free=("rated_flow", "valve_tau"), max_nfev=30):
    """Calibrate the emulator to a record simulated from eq. (18), and read back the rig it implies.

    The record: eq. (18) (:func:`ehatools.paper.eq18_tf`, positions taken as cm) in the closed
    loop ``u = kp (r - y)``, ``r`` = mid-stroke plus the shipped experiment's multisine
    (``MultisineDesign().frequencies``, 0.05-2 Hz), at the paper's Ts = 0.05 s, noise free.
    Eq. (18)'s figures: its velocity gain (:func:`ehatools.validation.integrating_gain`) and its
    complex pole pair.  The hydraulic natural frequency (Merritt 1967, *Hydraulic Control Systems*)
    ``omega_h = sqrt(4 beta_e A_p^2 / (V_t m))`` gives the mass, or the bulk modulus, that would
    put the emulator's hydraulic mode on that pair; the velocity gain gives the flow at full
    command. Two calibrations (:func:`ehatools.calibration.calibrate`, output error, in the loop):

    * **pinned**: ``bulk_modulus`` set for the pair, ``viscous_friction`` for its damping
      (``2 zeta omega = b/m + 4 beta_e C_T / V_t``), ``rated_flow`` fitted;
    * **calibration**: ``free`` fitted from ``params``.

    Parameters
    ----------
    params : EHAParams, optional
        The starting emulator; default the shipped one without Coulomb friction (eq. (18) is
        linear, and the tanh friction acts as a viscous ``F_c / v_s`` near rest).
    kp : float
        Gain of the stabilising P loop [V/cm] (eq. (18) integrates).
    amplitude : float
        Amplitude of each sine of the reference [cm].
    n_samples : int
        Record length [samples].
    seed : int
        Seed of the multisine's phases [-].
    free : sequence of str
        The fields of the free calibration [-].
    max_nfev : int
        Budget of each calibration [simulations].

    Returns
    -------
    PaperRigReadBack

    Raises
    ------
    ValueError
        ``kp`` or ``amplitude`` not positive, ``n_samples`` below 100, a loop that eq. (18) makes
        unstable, or a reference that leaves the stroke; and :func:`ehatools.calibration.calibrate`'s
        errors.
    """
    from . import paper
    from .arxmodel import ARXModel, arx
    from .closedloop import simulate_batch
    from .experiment import MultisineDesign, multisine

    p0 = replace(EHAParams(), coulomb_friction=0.0) if params is None else params
    if not isinstance(p0, EHAParams):
        raise ValueError(f"params must be an EHAParams, got {type(p0).__name__}")
    for name, v in (("kp", kp), ("amplitude", amplitude)):
        if finite_real(v, name) <= 0:
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    n_samples = integer(n_samples, "n_samples", minimum=100)
    Ts = paper.TS
    eq18 = ARXModel(paper.A, paper.B, Ts)
    t = np.arange(n_samples) * Ts
    r0 = 0.5 * p0.stroke * M_TO_CM
    dr = multisine(t, MultisineDesign().frequencies, amplitude, seed)
    res = simulate_batch(eq18, [[kp, 0.0, 0.0]], reference=dr, duration=n_samples * Ts, step_info=False)
    if not bool(np.all(res.stable)):
        raise ValueError(f"eq. (18) in the loop u = {kp} (r - y) is unstable: choose a smaller kp")
    y = r0 + res.y[0][:n_samples]
    if y.min() <= 0 or y.max() >= p0.stroke * M_TO_CM:
        raise ValueError(f"the record leaves the stroke ({y.min():.3g} .. {y.max():.3g} cm): lower amplitude")
    data = IOData(u=res.u[0][:n_samples], y=y, Ts=Ts, extra={"r": r0 + dr}, input_unit="V", output_unit="cm")

    gain = integrating_gain(paper.A, paper.B, Ts)
    z = _upper_pole(paper.A)
    f_pair, zeta = _pair_hz(z, Ts)
    w = 2 * math.pi * f_pair
    A_p, V_t = p0.area, p0.total_volume
    leak = 4 * p0.leakage / V_t                     # 4 C_T / V_t [1/(s Pa)]
    m_pair = 4 * p0.bulk_modulus * A_p ** 2 / (V_t * w ** 2)
    beta_pair = w ** 2 * V_t * p0.mass / (4 * A_p ** 2)
    b_pair = max(p0.mass * (2 * zeta * w - beta_pair * leak), 0.0)
    acc = np.abs(np.diff(y, 2)).max() / Ts ** 2 / M_TO_CM
    q_full = gain / M_TO_CM * p0.u_max * A_p

    ctrl = {"Kp": kp}
    pinned_p = replace(p0, bulk_modulus=beta_pair, viscous_friction=b_pair)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        pinned = calibrate(data, params=pinned_p, free=("rated_flow",), controller=ctrl, max_nfev=max_nfev,
                           progress=False)
        cal = calibrate(data, params=p0, free=free, controller=ctrl, max_nfev=max_nfev, progress=False)

    def arx331(c):
        run = c.simulate(data)
        return arx(IOData(u=run.u, y=run.y, Ts=Ts), *paper.ORDERS)

    return PaperRigReadBack(record=data, integrating_gain=gain, pair=z, pair_frequency=f_pair, pair_damping=zeta,
                            flow_full_command=q_full,
                            flow_at_datasheet_dp=q_full * math.sqrt(DATASHEET_DP / p0.supply_pressure),
                            mass_for_pair=m_pair, bulk_modulus_for_pair=beta_pair,
                            pressure_for_mass_pair=m_pair * acc / A_p, pinned=pinned, calibration=cal,
                            arx_pinned=arx331(pinned), arx_free=arx331(cal))
