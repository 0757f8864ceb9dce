"""The design a notebook runs: the paper's on the shipped record, one proposed from the plant on any other.

The decision is made once, here, for every design step of notebooks 03-08 (the sweep, Steps 1-7,
the constrained box, the start of the few-experiment tuner, the robust grid):

* the shipped record (:func:`ehatools.notebook.is_shipped`): the paper's Table 1 spaces, notebook 06's wide
  box, Table 2's gains as the start, the linear loop without command limits and the references
  the notebook gives (the paper's reproduction, unchanged);
* any other record: a space proposed from the identified plant (:func:`ehatools.propose_space`:
  SIMC for an integrating or a self-regulating plant, with the tight tau_c = theta made slower
  (doubled) until the centre's loop has a gain margin of at least 2 on the model; the recorded
  controller's gains for an open-loop-unstable one), in the record's units, the loop simulated with the record's command
  limits (``U_LIMITS``), and references sized from the record's own range
  (:func:`record_references`).  The paper's spaces stay a labelled reference, converted where the
  position unit is a length (:meth:`DesignPlan.paper_space`).

A notebook setting left at its default (``BOX``, ``REFERENCES``, the ``ROBUST_*`` grid) is the
paper's and is replaced by the proposal on a user's record; one the user changed is taken as given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .design import DesignSpace, SIMCProposal, propose_space

__all__ = ["PAPER_REFERENCES", "ROBUST_GRID", "BOX_FACTORS", "DesignPlan", "design_plan", "record_references",
           "check_references"]

#: The paper's references (notebooks 03-06): a 1 cm step and a 1 cm, 0.1 Hz sine.
PAPER_REFERENCES = {"step": {"amplitude": 1.0}, "sine": {"amplitude": 1.0, "frequency": 0.1}}

#: Notebook 08's grid on the shipped rig, per cm: Kp geometric (from [V/cm], to [V/cm], points),
#: Ki values [V/(cm s)], Kd values [V s/cm].
ROBUST_GRID = ((0.5, 8.0, 13), (0.0, 0.04), (0.0, 0.005, 0.01, 0.015))

#: The proposed wide box (notebooks 06-07) as multiples of the proposal's centre (Kp, Ki, Kd):
#: Kp 0.02-2 Kc, Ki 0-1 x the centre's, Kd 0-4 x the centre's (on the shipped model the
#: paper-scale box [0.1, 6] V/cm is 0.02-1.1 Kc).
BOX_FACTORS = ((0.02, 2.0), (0.0, 1.0), (0.0, 4.0))


def _peak_to_peak(x):
    """max - min of the finite values of ``x`` [its unit]; 0 for none."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.max() - x.min()) if x.size else 0.0


def _record_range(data, reference):
    """``(which, extent)``: the peak-to-peak range [position unit] of the record's reference, or of its
    positions where it has none or holds it over the record (a set-point step logged from its first sample)."""
    if reference is not None:
        extent = _peak_to_peak(data.extra[reference])
        if extent > 0:
            return "reference", extent
    return "position", _peak_to_peak(data.y)


def record_references(data, reference=None, stroke=None, fraction=0.1, frequency=0.1):
    """Step and sine references sized from a record's own range.

    Parameters
    ----------
    data : IOData
        The record (positions in ``data.output_unit``).
    reference : str, optional
        The key in ``data.extra`` of its reference; None, or a reference that is constant over the
        record (a set-point step logged from its first sample): the positions' range is used.
    stroke : float, optional
        The axis' stroke [position unit] where it is known; the amplitude is capped at half of it.
    fraction : float
        Share of the range taken as the amplitude [-] (default 10 %).
    frequency : float
        Sine frequency [Hz] (the paper's 0.1 Hz).

    Returns
    -------
    dict
        ``{"step": {"amplitude": a}, "sine": {"amplitude": a, "frequency": frequency}}``, ``a`` in
        the record's position unit.

    Raises
    ------
    ValueError
        A record whose range is zero (nothing moved), a ``fraction`` outside (0, 1], a stroke <= 0.
    """
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    which, extent = _record_range(data, reference)
    if not extent > 0:
        raise ValueError(f"the record's {which} range is 0 {data.output_unit or 'position unit'}: nothing to size "
                         "the references from; set REFERENCES")
    amp = fraction * extent
    if stroke is not None:
        if not stroke > 0:
            raise ValueError(f"stroke must be > 0 [position unit], got {stroke}")
        amp = min(amp, stroke / 2)
    return {"step": {"amplitude": amp}, "sine": {"amplitude": amp, "frequency": float(frequency)}}


def check_references(references, data, reference=None, stroke=None) -> tuple:
    """The references that go beyond the record's range or beyond the stroke.

    A step's excursion is its amplitude, a sine's its peak-to-peak 2 x amplitude; the record's
    range is the peak-to-peak range of its reference (of its positions where there is none).

    Parameters
    ----------
    references : dict
        ``{"step": {"amplitude": a}, "sine": {"amplitude": a, ...}}`` [position unit].
    data : IOData
        The record.
    reference : str, optional
        The key in ``data.extra`` of its reference.
    stroke : float, optional
        The stroke [position unit] where known.

    Returns
    -------
    tuple of str
        One message per reference that does not fit, naming its excursion and the limit [position
        unit]; empty where every reference fits.  A notebook prints them as ``WARNING`` lines
        (:attr:`DesignPlan.warnings`).
    """
    unit = data.output_unit or "position unit"
    which, extent = _record_range(data, reference)
    problems = []
    for name, kw in references.items():
        amp = abs(float(kw.get("amplitude", 1.0)))
        excursion = amp * (2 if name == "sine" else 1)
        if excursion > extent:
            problems.append(f"the {name} reference moves {excursion:.4g} {unit}, beyond the record's {which} range "
                            f"of {extent:.4g} {unit}: the model was not identified there (set REFERENCES)")
        if stroke is not None and excursion > stroke:
            problems.append(f"the {name} reference moves {excursion:.4g} {unit}, beyond the stroke of "
                            f"{stroke:.4g} {unit} (set REFERENCES)")
    return tuple(problems)


@dataclass(frozen=True, eq=False)
class DesignPlan:
    """Where and how a notebook designs: the paper's settings or those proposed from the plant.

    Attributes
    ----------
    source : str
        ``"paper"`` (the shipped record) or ``"proposed"`` (any other).
    space, large_space : DesignSpace
        D (simulated) and D' (the metamodel's) of the sweep and Steps 1-7 [record units].
    box : numpy.ndarray, shape (3, 2)
        (low, high) of Kp [command unit/position unit], Ki [.../s], Kd [... s] of the constrained
        design (notebooks 06-07).
    start : numpy.ndarray, shape (3,)
        The safe start of the few-experiment tuner (notebook 07): Table 2's sine gains (converted)
        on the shipped record, half the proposal's Kc as a P controller on any other (the recorded
        controller's gains on an open-loop-unstable plant).
    references : dict
        ``{"step": {"amplitude": ...}, "sine": {"amplitude": ..., "frequency": ...}}`` [position unit, Hz].
    u_limits : (float, float) or None
        The command limits the design simulates with [command unit]; None on the shipped record
        (the paper's unsaturated linear loop).
    proposal : SIMCProposal or None
        The proposal from the plant (None where it cannot be made on the shipped record).
    units : (str, str)
        Position and command units of every number.
    per_unit : float
        cm per position unit where the unit is a length (1 where it is not), the conversion of the
        paper's per-cm gains.
    notes : tuple of str
        What was decided and why, one line each (printed by :meth:`describe`).
    warnings : tuple of str
        References beyond the record's range or the stroke (:func:`check_references`), for the
        notebook to print as ``WARNING`` lines.
    """

    source: str
    space: DesignSpace
    large_space: DesignSpace
    box: np.ndarray
    start: np.ndarray
    references: dict
    u_limits: tuple | None
    proposal: SIMCProposal | None
    units: tuple
    per_unit: float = 1.0
    notes: tuple = field(default=())
    warnings: tuple = field(default=())

    @property
    def shipped(self) -> bool:
        """Whether these are the paper's settings (the shipped record)."""
        return self.source == "paper"

    @property
    def start_label(self) -> str:
        """What :attr:`start` is, for labels: ``"Table 2"`` (the paper's) or ``"proposed start"``."""
        return "Table 2" if self.shipped else "proposed start"

    def sim_kw(self, reference="step") -> dict:
        """Settings of :func:`ehatools.sweep` and :func:`ehatools.tune` for one reference.

        Parameters
        ----------
        reference : {"step", "sine"}
            The reference kind.

        Returns
        -------
        dict
            Its amplitude [position unit] (and frequency [Hz]), plus ``u_limits`` [command unit] on
            a user's record.
        """
        kw = dict(self.references[reference])
        if self.u_limits is not None:
            kw["u_limits"] = self.u_limits
        return kw

    def run_kw(self, reference="step") -> dict:
        """Settings of an emulator run (:func:`ehatools.run_closed_loop`, :func:`ehatools.emulator_evaluator`).

        Parameters
        ----------
        reference : {"step", "sine"}
            The reference kind.

        Returns
        -------
        dict
            Empty on the shipped record (the rig's defaults are the paper's); otherwise
            :meth:`sim_kw`: the reference's amplitude [position unit] (and frequency [Hz]) and
            ``u_limits`` [command unit].
        """
        return {} if self.shipped else self.sim_kw(reference)

    def criteria_kw(self) -> dict:
        """Settings of :func:`ehatools.evaluate_criteria` (and the tuners built on it).

        Returns
        -------
        dict
            Empty on the shipped record (the criteria's defaults are the paper's references);
            otherwise ``step_amplitude``, ``sine_amplitude`` [position unit], ``sine_frequency`` [Hz]
            and ``u_limits`` [command unit].
        """
        if self.shipped:
            return {}
        step, sine = self.references["step"], self.references["sine"]
        return {"step_amplitude": step["amplitude"], "sine_amplitude": sine["amplitude"],
                "sine_frequency": sine.get("frequency", 0.1), "u_limits": self.u_limits}

    def paper_space(self, space) -> DesignSpace:
        """One of the paper's spaces in the record's units, labelled as the paper's.

        Parameters
        ----------
        space : DesignSpace
            Table 1's D or D' (per cm).

        Returns
        -------
        DesignSpace
            The same gains times :attr:`per_unit`; named ``"<name>, the paper's, per <unit>"``
            where converted.
        """
        if self.per_unit == 1.0:
            return space
        k = self.per_unit
        return DesignSpace(space.kp * k, space.ki * k, space.kd * k,
                           name=f"{space.name}, the paper's, per {self.units[0]}")

    def robust_grid(self, kp=ROBUST_GRID[0], ki=ROBUST_GRID[1], kd=ROBUST_GRID[2]) -> np.ndarray:
        """Notebook 08's grid: the paper-scale one (per cm, converted) or one proposed from the plant.

        Parameters
        ----------
        kp : (float, float, int)
            Kp geometric from, to [V/cm], points (``ROBUST_KP``).
        ki, kd : sequence of float
            Ki [V/(cm s)] and Kd [V s/cm] values (``ROBUST_KI``, ``ROBUST_KD``).

        Returns
        -------
        numpy.ndarray, shape (n, 3)
            Kp, Ki, Kd [record units].  On a user's record with the default ``kp[:2]``, ``ki``
            and ``kd``: Kp geometric over 0.1-1.5 Kc (``kp[2]`` points), Ki in (0, the centre's/4),
            Kd in (0, 0.5, 1, 1.5) x the centre's.
        """
        default = (tuple(kp[:2]) == ROBUST_GRID[0][:2] and tuple(ki) == ROBUST_GRID[1]
                   and tuple(kd) == ROBUST_GRID[2])
        if self.shipped or not default or self.proposal is None:
            axes = (np.geomspace(*kp), np.asarray(ki, float), np.asarray(kd, float))
            k = self.per_unit
        else:
            c = self.proposal.centre
            axes = (np.geomspace(0.1 * c[0], 1.5 * c[0], int(kp[2])), np.array([0.0, c[1] / 4]),
                    c[2] * np.array([0.0, 0.5, 1.0, 1.5]))
            k = 1.0
        return np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T * k

    def describe(self) -> str:
        """The plan in a few lines, with units.

        Returns
        -------
        str
            The source, the spaces' ranges, the box, the start, the references and the limits.
        """
        pu, cu = self.units
        units = (f"{cu}/{pu}", f"{cu}/({pu} s)", f"{cu} s/{pu}")
        lines = list(self.notes)
        for sp in (self.space, self.large_space):
            lines.append(f"{sp.name}: {len(sp)} gain sets; " + ", ".join(
                f"{g} {v.min():.4g}..{v.max():.4g} {u}" for g, v, u in zip(("Kp", "Ki", "Kd"), (sp.kp, sp.ki, sp.kd),
                                                                          units)))
        lines.append("box: " + ", ".join(f"{g} {lo:.4g}..{hi:.4g} {u}" for g, (lo, hi), u in
                                         zip(("Kp", "Ki", "Kd"), self.box, units)))
        lines.append("references: " + "; ".join(
            f"{k} {v['amplitude']:.4g} {pu}" + (f" at {v['frequency']:g} Hz" if "frequency" in v else "")
            for k, v in self.references.items()))
        lines.append("command limits: " + ("none (the paper's linear loop)" if self.u_limits is None else
                                           f"{self.u_limits[0]:g}..{self.u_limits[1]:g} {cu}"))
        return "\n".join(lines)


def _same(a, b):
    try:
        return np.array_equal(np.asarray(a, float), np.asarray(b, float))
    except (TypeError, ValueError):
        return False


def _same_references(a, b):
    try:
        return a.keys() == b.keys() and all(
            {k: float(v) for k, v in a[r].items()} == {k: float(v) for k, v in b[r].items()} for r in a)
    except (AttributeError, TypeError, ValueError):
        return False


def _robust_proposal(plant, controller, min_gain_margin=2.0, max_doublings=10):
    """propose_space with the tight tau_c = theta, made slower where the centre has too little gain margin.

    A model with almost no effective delay (theta near Ts/2) gets a tight SIMC centre whose loop is
    unstable, or so close to it that most of the space (Kp up to twice the centre's) is: tau_c is
    doubled until the centre's gain margin on the model is at least ``min_gain_margin`` (6 dB).
    Where a slower centre turns a stable one unstable (a conditionally stable loop: a real pole just
    outside z = 1 needs a minimum gain), the last stable centre is kept.
    """
    from .margins import loop_margins

    proposal = propose_space(plant, controller=controller, name="proposed")
    if proposal.kind == "unstable":
        return proposal
    last_stable = None
    for _ in range(max_doublings):
        m = loop_margins(plant, [proposal.centre])
        if m.stable[0]:
            if m.gain_margin[0] >= min_gain_margin:
                return proposal
            last_stable = proposal
        elif last_stable is not None:   # slower made a stable centre unstable (a pole just outside z = 1 needs gain)
            return last_stable
        proposal = propose_space(plant, tau_c=2 * proposal.tau_c, controller=controller, name="proposed")
    return proposal if last_stable is None else last_stable


def design_plan(plant, shipped, data=None, units=("cm", "V"), u_limits=(-10.0, 10.0), references=None, box=None,
                controller=None, reference=None, stroke=None, per_unit=1.0) -> DesignPlan:
    """The design of a notebook: the paper's on the shipped record, proposed from ``plant`` on any other.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        The identified discrete model [command unit -> position unit].
    shipped : bool
        The record is the shipped one (:func:`ehatools.notebook.is_shipped`).
    data : IOData, optional
        The record; needed on a user's record to size the references.
    units : (str, str)
        Position and command units (:func:`ehatools.unit_labels`).
    u_limits : (float, float)
        The notebook's ``U_LIMITS`` [command unit]: simulated on a user's record.
    references : dict, optional
        The notebook's ``REFERENCES`` [position unit, Hz]; None or the paper's defaults
        (:data:`PAPER_REFERENCES`): on a user's record, sized from the record
        (:func:`record_references`).  Checked against the record's range and the stroke.
    box : array_like, shape (3, 2), optional
        The notebook's ``BOX``, per cm (converted by ``per_unit``); None or notebook 06's default
        (:data:`ehatools.baselines.WIDE_BOX`): on a user's record, :data:`BOX_FACTORS` times the
        proposal's centre.
    controller : PID or array_like of 3 floats, optional
        The recorded controller (``CONTROLLER``): the centre for an open-loop-unstable plant.
    reference : str, optional
        The key in ``data.extra`` of a closed-loop record's reference.
    stroke : float, optional
        The stroke [position unit] where known (a calibrated twin's).
    per_unit : float
        cm per position unit (1 where the unit is not a length) [cm/unit].

    Returns
    -------
    DesignPlan

    Raises
    ------
    ValueError
        On a user's record: everything :func:`ehatools.propose_space` refuses (an open-loop-unstable
        plant without ``controller`` names its pole), a record with a zero range and no REFERENCES.
    """
    from . import paper
    from .baselines import WIDE_BOX

    pu, cu = units
    refs_default = references is None or _same_references(references, PAPER_REFERENCES)
    box_default = box is None or _same(box, WIDE_BOX)
    if shipped:
        try:
            proposal = propose_space(plant)
        except ValueError:
            proposal = None
        refs = PAPER_REFERENCES if references is None else references
        return DesignPlan("paper", paper.D, paper.D_LARGE, np.asarray(WIDE_BOX if box is None else box, float)
                          * per_unit, np.asarray(paper.TABLE2["sine"], float) * per_unit,
                          {k: dict(v) for k, v in refs.items()}, None, proposal, tuple(units), float(per_unit),
                          ("the shipped record: the paper's Table 1 spaces, Table 2's gains and references, "
                           "the linear loop without command limits",))
    if isinstance(controller, dict):      # CONTROLLER as a PID's gains; a transfer function has none to centre on
        controller = ([float(controller.get(k, 0.0)) for k in ("Kp", "Ki", "Kd")] if "Kp" in controller else None)
    proposal = _robust_proposal(plant, controller)
    c = np.asarray(proposal.centre, float)
    if box_default:
        box_arr = np.array([[lo * v, hi * v] for (lo, hi), v in zip(BOX_FACTORS, c)])
        box_note = "proposed from the plant"
    else:
        box_arr = np.asarray(box, float) * per_unit
        box_note = "BOX as given (per cm, converted)"
    # the safe start: a gentle P loop (half Kc) on a stable or integrating plant; the recorded, stabilising
    # controller itself on an open-loop-unstable one (a P loop at half its gain may not stabilise it)
    start = c.copy() if proposal.kind == "unstable" else np.array([0.5 * c[0], 0.0, 0.0])
    start = np.clip(start, box_arr[:, 0], box_arr[:, 1])
    if refs_default:
        if data is None:
            raise ValueError("design_plan: the record (data=) is needed to size the references on a user's record")
        refs = record_references(data, reference, stroke)
        ref_note = (f"references: 10 % of the record's {_record_range(data, reference)[0]} range"
                    + (" (capped at half the stroke)" if stroke is not None else ""))
    else:
        refs = {k: dict(v) for k, v in references.items()}
        ref_note = "references: REFERENCES as given"
    warnings = check_references(refs, data, reference, stroke) if data is not None else ()
    kind = {"integrating": "an integrating plant: SIMC on k' e^(-theta s)/s",
            "self-regulating": "a self-regulating plant: SIMC on k e^(-theta s)/(tau1 s + 1)",
            "unstable": "an open-loop-unstable plant: around the recorded controller's gains"}[proposal.kind]
    tight = np.isclose(proposal.tau_c, proposal.theta) or proposal.kind == "unstable"
    tau_note = "" if tight else (f" (tau_c = {proposal.tau_c:.4g} s, slowed from the tight {proposal.theta:.4g} s for "
                                 "a gain margin of 2 at the centre)")
    notes = (f"a user's record: every design space proposed from the identified model, {kind}{tau_note}; "
             f"box {box_note}; {ref_note}; the loop simulated with U_LIMITS",
             f"proposal centre: Kp {c[0]:.4g} {cu}/{pu}, Ki {c[1]:.4g} {cu}/({pu} s), Kd {c[2]:.4g} {cu} s/{pu}")
    return DesignPlan("proposed", proposal.space, proposal.large_space, box_arr, start, refs,
                      tuple(float(v) for v in u_limits), proposal, tuple(units), float(per_unit), notes, warnings)
