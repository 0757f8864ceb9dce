"""Shared defaults of the workbook, in one place that every module reads.

* :data:`TS` -- the paper's sampling time, 0.05 s (20 Hz; the identification
  record and the emulator's loop).
* :data:`HORIZON` -- the closed-loop horizon of the sweeps and emulator runs, 10 s
  (the paper's step responses, Figs. 8-13).
* :data:`U_MAX` and :data:`U_LIMITS` -- the valve command range, +-10 V
  (Bosch Rexroth 4WREE6, data sheet RE 29105; NI PCI-6221 output range).
* :data:`POSITION_UNIT` and :data:`COMMAND_UNIT` -- the paper's units, cm and V, which a plant
  takes when it names none (:func:`plant_position_unit`, :func:`plant_command_unit`).
"""

__all__ = ["TS", "HORIZON", "U_MAX", "U_LIMITS", "POSITION_UNIT", "COMMAND_UNIT", "plant_position_unit",
           "plant_command_unit"]

TS = 0.05                   # [s] the paper's sampling time
HORIZON = 10.0              # [s] closed-loop horizon
U_MAX = 10.0                # [V] valve command magnitude
U_LIMITS = (-U_MAX, U_MAX)  # [V] command saturation (lo, hi)
POSITION_UNIT = "cm"        # the paper's position unit
COMMAND_UNIT = "V"          # the paper's command unit


def plant_position_unit(plant):
    """The position unit of a plant: its ``output_unit`` (an ARX model's), else :data:`POSITION_UNIT`.

    Parameters
    ----------
    plant : object
        A linear model; an :class:`ehatools.arxmodel.ARXModel` carries ``output_unit``.

    Returns
    -------
    str
        The unit name, e.g. ``"cm"`` or ``"mm"``.
    """
    return getattr(plant, "output_unit", "") or POSITION_UNIT


def plant_command_unit(plant):
    """The command unit of a plant: an ARX model's ``input_unit``, else a default.

    Where ``input_unit`` is empty: ``"command unit"`` if the model has a position unit (a record
    that named only that), else :data:`COMMAND_UNIT` (as :func:`plant_position_unit` takes
    :data:`POSITION_UNIT`: the paper's units; also a transfer function such as eq. (18)).

    Parameters
    ----------
    plant : object
        A linear model; an :class:`ehatools.arxmodel.ARXModel` carries ``input_unit`` and
        ``output_unit``.

    Returns
    -------
    str
        The unit name, e.g. ``"V"``.
    """
    unit = getattr(plant, "input_unit", "") or ""
    if unit:
        return unit
    return "command unit" if getattr(plant, "output_unit", "") else COMMAND_UNIT
