"""The notebooks' setup: the record, its model and twin, and what a notebook can do on this record.

:func:`notebook_setup` is the common first step of notebooks 05-10: the record, its model, the
units and the twin (:func:`ehatools.twin.twin_of`), from the parameters cell.  Its
:class:`NotebookSetup` decides once what a notebook can do on this record
(:meth:`NotebookSetup.capabilities`) and ends a notebook early where it cannot run
(:meth:`NotebookSetup.end_unless`).  The calibration's caveats and the design's reference checks
are printed here as the notebook's findings (:func:`ehatools.notebook.finding`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..calibration import CalibrationWarning
from ..defaults import TS, U_LIMITS
from ..iodata import IOData
from ..measurement import LENGTH_UNITS, cm_per_unit
from ..pid import PID
from ..record import Identification, identify, is_inner_loop, load_record, reference_name, unit_labels
from ..timeaxis import DEFAULT_TOLERANCE
from ..twin import NO_COMMAND, Twin, twin_of
from .findings import finding, is_shipped

__all__ = ["NotebookSetup", "notebook_setup", "controller_weights"]


@dataclass(frozen=True, eq=False)
class NotebookSetup:
    """What a notebook starts from: the record, its model, the units and the twin, and what it can do.

    The capabilities (:attr:`has_twin`, :attr:`calibrated`, :attr:`recorded_controller`,
    :attr:`inner_loop`, :attr:`shipped`) are decided here once, from the record and the parameters;
    a notebook prints them in one line (:meth:`capabilities`) and ends early where it cannot run
    (:meth:`end_unless`), so its cells carry the method, not the special cases.

    Attributes
    ----------
    data : IOData
        The record (:func:`ehatools.load_record`).
    idn : Identification
        Its ARX model, identified as in every notebook (:func:`ehatools.identify`).
    twin : Twin or None
        :func:`ehatools.twin.twin_of` of the record; None where there is no twin to run on (why: ``no_twin``).
    shipped : bool
        The record is the shipped one (:func:`ehatools.notebook.is_shipped`): its regression values apply.
    units : (str, str)
        The position and command units of the labels (:func:`ehatools.unit_labels`).
    reference : str or None
        The key in ``data.extra`` of a closed-loop record's reference (``COLUMNS["reference"]``,
        read by :func:`ehatools.record.reference_name`); None for an open-loop record, and for a
        record without a command (its reference is the model's input).
    no_twin : str
        Why there is no twin ("" where there is one): for a record without a command channel,
        that a hydraulic twin needs the valve command.
    weights : dict
        The set-point weights ``{"b": ..., "c": ...}`` [-] of ``CONTROLLER`` (a 2-DOF PID), which
        every design on this record keeps (pass ``**setup.weights`` to the simulations and
        tuners); empty for a PID on the error or no controller.
    controller : dict, PID or None
        The notebook's ``CONTROLLER``: the controller the record was taken under.
    """

    data: IOData
    idn: Identification
    twin: Twin | None
    shipped: bool
    units: tuple
    reference: object
    no_twin: str = ""
    weights: dict = None
    controller: object = None

    def __post_init__(self):
        object.__setattr__(self, "weights", dict(self.weights or {}))

    @property
    def inner_loop(self) -> bool:
        """Whether the record has no command channel: the model is the inner closed loop r -> y
        (:func:`ehatools.record.is_inner_loop`), the design an outer loop around it."""
        return is_inner_loop(self.data)

    @property
    def has_twin(self) -> bool:
        """Whether there is a twin to run experiments on (``twin is not None``; why not: ``no_twin``)."""
        return self.twin is not None

    @property
    def calibrated(self) -> bool:
        """Whether the twin is the emulator calibrated on this record (``CALIBRATION`` set)."""
        return self.twin is not None and self.twin.calibration is not None

    @property
    def recorded_controller(self) -> bool:
        """Whether the record was taken under a known controller (``CONTROLLER`` set): a closed-loop record."""
        return self.reference is not None

    @property
    def loop(self) -> str:
        """``"closed-loop"`` for a record taken under ``CONTROLLER``, else ``"open-loop"``: the word of the labels."""
        return "closed-loop" if self.recorded_controller else "open-loop"

    @property
    def recorded_gains(self) -> dict:
        """The recorded controller's gains, to simulate beside a design: ``{"recorded controller": [Kp, Ki, Kd]}``
        [command unit per position unit, per (position unit s), s per position unit] where ``CONTROLLER``
        is a PID given by its gains; ``{}`` otherwise (no controller, or one given as C(z))."""
        c = self.controller
        if isinstance(c, dict) and set(c) <= {"Kp", "Ki", "Kd", "b", "c"}:
            return {"recorded controller": [c.get(k, 0.0) for k in ("Kp", "Ki", "Kd")]}
        return {}

    @property
    def calibration(self):
        """The twin's calibration on this record (:class:`ehatools.Calibration`); None where there is none."""
        return self.twin.calibration if self.calibrated else None

    @property
    def orders(self) -> tuple:
        """``(na, nb, nk)`` of the model (``idn.orders``)."""
        return self.idn.orders

    @property
    def model(self):
        """The identified ARX model (``idn.model``)."""
        return self.idn.model

    def plants(self, on_model, on_twin) -> dict:
        """The plants a notebook's runs and slider panels offer, the twin only where there is one.

        Parameters
        ----------
        on_model, on_twin : callable
            ``(gains, reference) -> response``: a run on the identified model and one on the twin.

        Returns
        -------
        dict
            ``{"ARX model": on_model, "emulator": on_twin}``; ``{"ARX model": on_model}`` without a twin.
        """
        return {"ARX model": on_model} | ({"emulator": on_twin} if self.has_twin else {})

    def capabilities(self) -> str:
        """What a notebook can do on this record, in one line.

        Returns
        -------
        str
            The record (shipped or not), the twin (its label and Ts [s], or why there is none), the
            recorded controller and the kind of plant, e.g. ``"this record: the shipped one; twin: the
            shipped emulator, Ts = 0.05 s; no recorded controller (open loop); the plant: valve command -> position"``.
        """
        twin = (f"twin: the {self.twin.label}, Ts = {self.twin.Ts:g} s" if self.has_twin
                else f"no twin ({self.no_twin})")
        loop = ("a recorded controller (closed-loop record)" if self.recorded_controller
                else "no recorded controller (open loop)")
        plant = "the inner closed loop r -> y" if self.inner_loop else "valve command -> position"
        return (f"this record: {'the shipped one' if self.shipped else 'a user record'}; {twin}; {loop}; "
                f"the plant: {plant}")

    def end_unless(self, can: bool, why: str) -> None:
        """End the notebook here where it cannot go on on this record: the later cells then do nothing.

        Parameters
        ----------
        can : bool
            Whether the notebook can go on (a capability, e.g. ``setup.has_twin``).
        why : str
            Why the rest cannot run, printed with the end, e.g. ``setup.no_twin``.

        Notes
        -----
        Where ``can`` is False, ``END: <why>. The notebook ends here.`` is printed and every later
        cell of this run executes as an empty cell (an IPython input transformer, so the workbook
        runner, nbval and Jupyter's Run All see a complete run without errors); the cell that
        imports ehatools (the notebook's setup cell) lifts it for the next run.  Outside IPython
        the line is printed only.
        """
        if can:
            return
        print(f"END: {why}. The notebook ends here.")
        try:
            from IPython import get_ipython
        except ImportError:         # pragma: no cover - IPython comes with every notebook kernel
            return
        shell = get_ipython()
        if shell is not None and _skip_rest not in shell.input_transformers_cleanup:
            shell.input_transformers_cleanup.append(_skip_rest)

    def per_unit(self, gains_per_cm):
        """Gains (or gain bounds) given per cm, as the paper's, in the record's position unit.

        Parameters
        ----------
        gains_per_cm : array_like, shape (3,), (n, 3) or (3, 2)
            Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm], or a box of their bounds: every gain is per
            position unit, so all scale alike.

        Returns
        -------
        numpy.ndarray
            The same gains per the record's position unit (times cm per unit, e.g. 0.1 for mm); as
            they are where the unit is not a length (a record without units).  The command unit is
            taken as it is: exact for a command in V, a start only for one in another unit (no
            conversion is known).
        """
        g = np.asarray(gains_per_cm, dtype=float)
        unit = self.units[0]
        return g * cm_per_unit(unit) if unit in LENGTH_UNITS else g.copy()

    def io_in_record_units(self, io) -> dict:
        """A notebook's ``IO`` setting (notebook 10) with the sensor span's positions in the record's unit.

        Parameters
        ----------
        io : dict
            The notebook's ``IO``: ``{"sensor": [y_low, y_high, pv_low, pv_high], ...}`` with the
            positions ``y`` in cm [cm, cm, PV unit, PV unit], and the output span.

        Returns
        -------
        dict
            A copy with the sensor span's positions in the record's length unit [position unit];
            where the record's position unit is not a length, without the sensor span (``sensor``
            and ``pv_unit`` None: the block's PV is the record's output), with a printed ``NOTE``.
        """
        io = dict(io)
        span = io.get("sensor")
        unit = self.units[0]
        if span is not None and unit in LENGTH_UNITS:
            io["sensor"] = [span[0] / cm_per_unit(unit), span[1] / cm_per_unit(unit), span[2], span[3]]
        elif span is not None:
            io.update(sensor=None, pv_unit=None)
            print(f"NOTE: the record's position unit {unit!r} is not a length: IO's sensor span (in cm) is not used, "
                  f"the block's PV is the record's output in {unit}")
        return io

    def check_u_limits(self, u_limits) -> bool:
        """Warn where the command limits are the paper valve's +-10 V but the record's command is not in V.

        Parameters
        ----------
        u_limits : (float, float)
            The notebook's ``U_LIMITS`` [command unit].

        Returns
        -------
        bool
            True where the limits fit the record's unit as far as can be told (the command is in V, or
            the limits were set); otherwise False, with a printed ``WARNING`` (:func:`ehatools.notebook.finding`).
            For a record without a command the outer loop's command is the set point [position unit],
            so the default +-10 V limits are always flagged.
        """
        unit = self.units[1]
        default = tuple(float(v) for v in u_limits) == tuple(float(v) for v in U_LIMITS)
        if self.inner_loop:
            return finding(not default,
                           f"U_LIMITS = {tuple(u_limits)} is the paper valve's range in V, but this record has no "
                           f"command: the outer loop's command is the set point, in {unit!r}; set U_LIMITS to the "
                           f"set point's range (within the stroke)")
        return finding(unit == "V" or not default,
                       f"U_LIMITS = {tuple(u_limits)} is the paper valve's range in V, but this record's command is "
                       f"in {unit!r}: set U_LIMITS to the command's own range (the limits clip every simulated "
                       f"command and are drawn on the command axes)")

    def design(self, u_limits=U_LIMITS, references=None, box=None, controller=None):
        """Where this notebook designs: the paper's settings on the shipped record, proposed ones elsewhere.

        Parameters
        ----------
        u_limits : (float, float)
            The notebook's ``U_LIMITS`` [command unit], simulated on a user's record.
        references : dict, optional
            The notebook's ``REFERENCES`` [position unit, Hz]; None or the paper's: sized from the
            record on a user's record.
        box : array_like, shape (3, 2), optional
            The notebook's ``BOX`` per cm; None or notebook 06's default: proposed on a user's record.
        controller : dict or PID, optional
            The notebook's ``CONTROLLER``: the centre of the space of an open-loop-unstable plant.

        Returns
        -------
        DesignPlan
            :func:`ehatools.plan.design_plan` for this record, its model and units; the stroke of a
            calibrated twin (in the record's unit) caps and checks the references, and a reference
            that does not fit is printed as a ``WARNING`` line (:attr:`ehatools.plan.DesignPlan.warnings`).
        """
        from ..plan import design_plan

        unit = self.units[0]
        per_unit = cm_per_unit(unit) if unit in LENGTH_UNITS else 1.0
        reference = self.reference
        if reference is None and any(k.lower() == "r" for k in self.data.extra):   # a reference column, no CONTROLLER
            reference = reference_name(self.data)
        stroke = None
        if self.calibrated and unit in LENGTH_UNITS:
            stroke = self.twin.params.stroke / LENGTH_UNITS[unit]
        plan = design_plan(self.model, self.shipped, self.data, self.units, u_limits, references, box,
                           controller, reference, stroke, per_unit)
        for problem in plan.warnings:      # references beyond the record's range or the stroke
            finding(False, problem)
        return plan

    def summary(self) -> str:
        """One line on the model and the twin.

        Returns
        -------
        str
            The model's orders, its Ts [s] and the twin's label, e.g. ``"ARX331, Ts = 0.05 s; twin: shipped emulator"``;
            for a record without a command, ``"; model: the inner closed loop r -> y"`` after it.
        """
        return (f"ARX{''.join(map(str, self.orders))}, Ts = {self.model.Ts:g} s; "
                f"twin: {self.twin.label if self.has_twin else 'none'}"
                + ("; model: the inner closed loop r -> y" if self.inner_loop else ""))


def notebook_setup(path, columns=None, Ts=None, position_unit=None, orders=(3, 3, 1), estimation=None,
                   validation=None, offset="keep", controller=None, calibration=None, progress=None, *, read=None,
                   scale=None, time_tolerance=DEFAULT_TOLERANCE, resample=None):
    """The record, its model, units and twin from a notebook's parameters (notebooks 05-10).

    Parameters
    ----------
    path, columns, Ts, position_unit
        ``RECORD``, ``COLUMNS``, ``TS`` [s], ``POSITION_UNIT``: as :func:`ehatools.load_record`.
    orders, estimation, validation, offset
        ``ORDERS``, ``ESTIMATION``, ``VALIDATION`` (1-based inclusive samples), ``OFFSET``: as
        :func:`ehatools.identify`.
    controller, calibration
        ``CONTROLLER``, ``CALIBRATION``: as :func:`ehatools.twin.twin_of`.
    progress : bool or None
        A progress bar over a calibration's cost evaluations.
    read, scale, time_tolerance, resample
        ``READ``, ``SCALE``, ``TIME_TOLERANCE`` [fraction of Ts], ``RESAMPLE``: as
        :func:`ehatools.load_record`.

    Returns
    -------
    NotebookSetup

    Raises
    ------
    ValueError
        Everything :func:`ehatools.load_record`, :func:`ehatools.identify` and :func:`ehatools.twin.twin_of`
        reject, named by them; a ``controller`` with a record whose reference column is not found
        (:func:`ehatools.record.reference_name`: ``COLUMNS["reference"]``, else ``"r"`` or the only
        extra column).
    """
    data = load_record(path, columns, Ts=Ts, position_unit=position_unit, read=read, scale=scale,
                       time_tolerance=time_tolerance, resample=resample)
    idn = identify(data, orders, estimation, validation, offset=offset)
    weights = controller_weights(controller)
    if is_inner_loop(data):
        if controller is not None:
            raise ValueError("CONTROLLER is set, but the record has no command channel (COLUMNS names a reference and "
                             "no input): the rig's controller cannot be checked without its command; set "
                             "CONTROLLER = None")
        return NotebookSetup(data, idn, None, is_shipped(path), unit_labels(data), None, NO_COMMAND)
    # the key of the reference in data.extra (a headerless file's index becomes "column <index>"), so a
    # notebook reads it as data.extra[setup.reference]; None for an open-loop record
    reference = None if controller is None else reference_name(data, (columns or {}).get("reference"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        twin = twin_of(data, calibration, controller, reference=reference, progress=progress)
    for w in caught:                 # the calibration's caveats, printed as the notebook's findings
        if issubclass(w.category, CalibrationWarning):
            finding(False, str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    no_twin = "" if twin is not None else (f"this data has Ts = {data.Ts:.6g} s and no CALIBRATION; the shipped "
                                         f"emulator runs at Ts = {TS} s")
    return NotebookSetup(data, idn, twin, is_shipped(path), unit_labels(data), reference, no_twin, weights, controller)


def _skip_rest(lines):
    """IPython input transformer of :meth:`NotebookSetup.end_unless`: a cell after the end runs as an empty cell.

    The cell that imports ehatools (every notebook's setup cell) starts a new run: it removes this
    transformer and runs as written.
    """
    if any("import ehatools" in line for line in lines):
        from IPython import get_ipython
        get_ipython().input_transformers_cleanup.remove(_skip_rest)
        return lines
    return []


def controller_weights(controller) -> dict:
    """The set-point weights of a ``CONTROLLER`` setting, for the designs to keep.

    Parameters
    ----------
    controller : dict, PID, control.TransferFunction or None
        The notebook's ``CONTROLLER`` (a dict of gains may hold ``"b"`` and ``"c"`` [-]).

    Returns
    -------
    dict
        ``{"b": float, "c": float}`` for a 2-DOF PID (a weight not 1); ``{}`` otherwise.

    Raises
    ------
    ValueError
        A weight that is not a finite number >= 0 (as :class:`ehatools.pid.PID`).
    """
    if isinstance(controller, dict) and ({"b", "c"} & set(controller)):
        pid = PID(0.0, 0.0, 0.0, 1.0, b=controller.get("b", 1.0), c=controller.get("c", 1.0))
    elif isinstance(controller, PID):
        pid = controller
    else:
        return {}
    return {"b": pid.b, "c": pid.c} if pid.two_dof else {}
