"""Shared defaults of the workbook, in one place that every module reads.

* :data:`TS` -- the paper's sampling time, 0.05 s (20 Hz; the identification
  record and the rig loop).
* :data:`HORIZON` -- the closed-loop horizon of the sweeps and rig runs, 10 s
  (the paper's step responses, Figs. 8-13).
* :data:`U_MAX` and :data:`U_LIMITS` -- the valve command range, +-10 V
  (Bosch Rexroth 4WREE6, data sheet RE 29105; NI PCI-6221 output range).
"""

__all__ = ["TS", "HORIZON", "U_MAX", "U_LIMITS"]

TS = 0.05                   # [s] the paper's sampling time
HORIZON = 10.0              # [s] closed-loop horizon
U_MAX = 10.0                # [V] valve command magnitude
U_LIMITS = (-U_MAX, U_MAX)  # [V] command saturation (lo, hi)
