"""ehatools: identification and PID tuning of an electro-hydraulic actuator.

The support package of the ehatools workbook (``notebooks/``).  Where things live:

- ``iodata``      validated input/output data, ``read_csv``
- ``arx``         ARX least squares in MATLAB's conventions, ``ARXModel``
- ``validation``  ``compare`` (fit %), ``resid``, ``arxstruc``/``selstruc``, pole-zero facts and plots
- ``emulator``    the nonlinear EHA rig model (paper eqs. 1-10), RK4 batch integrator
- ``measurement`` the rig's measurement chain: DAC command path, sensor noise, 16-bit ADC
- ``experiment``  the identification experiment that made ``data/eha_multisine.csv``
- ``pid``         the discrete PID (Simulink parallel form), vectorised
- ``record``      a rig's record: ``load_record``, ``identify`` (one call for every notebook)
- ``closedloop_validation``  a model validated in the loop of a closed-loop record, ``compare_closed_loop``
- ``loop``        the loop algebra: plant and loop polynomials, closed-loop poles, Schur-Cohn stability
- ``closedloop``  batch closed-loop simulation of many gain sets, ISE and step metrics, ``sweep``
- ``table``       ``Criteria``: the per-gain-set table of every result, criterion names and units
- ``margins``     Ms, Mt, gain/phase margins and the noise gain (H2 norm) of many gain sets
- ``criteria``    the objectives: all criteria of many gain sets, constraint violation
- ``evaluate``    the tuners' contract: ``Evaluator`` (``evaluator`` on a model) in, ``TuningResult`` out
- ``baselines``   classical PID baselines (SIMC, PM 60 deg, Ziegler-Nichols, ...) and the constrained optimum
- ``design``      PID design spaces (the paper's Table 1, SIMC proposals)
- ``rbf``         the RBF network as MATLAB ``newrb`` builds it
- ``tuning``      the paper's Steps 1-7, ``tune``
- ``adaptive``    constrained tuning in few experiments with adaptive RBF surrogates, ``tune_adaptive``
- ``session``     the tuner's persistent, resumable JSON-lines session log
- ``faults``      records checked for saturation, spikes, stuck sensors and quantisation, ``check_record``
- ``peers``       its comparison tuners (COBYQA, Nelder-Mead, differential evolution, random search), budgeted
- ``rig``         the PID on the nonlinear emulator: ``run_closed_loop`` (one rig), ``run_scenarios`` (gains x scenarios)
- ``response``    the shared response protocol (time last, (..., n_sets, n_samples)), ``to_frame``, ``plot``
- ``uncertainty`` rig parameter ranges and seeded scenario sampling
- ``twin``        the emulated rig of a notebook: the shipped one, or the emulator calibrated on the record
- ``linear``      per-scenario linear models (Jacobian of the emulator, ZOH)
- ``robust``      robust cost (mean, worst, CVaR) and constraints over scenarios; ``rig_evaluator``
- ``metrics``     ISE/IAE/ITAE, step metrics (as ``control.step_info``), relative errors
- ``plots``       every plot helper (``ax=None`` in, axes out)
- ``paper``       the paper's published numbers, for comparison only
- ``widgets``, ``style``, ``workbook``   sliders, figure style, the headless workbook runner

See the README for the public API.
"""

__version__ = "0.1.0"

from . import calibration, emulator, paper, peers, rig, robust, twin, uncertainty  # ehatools.experiment is run as a script: import it explicitly
from .arx import ARXModel, arx, fpe_current, fpe_paper
from .closedloop import BatchResponse, make_reference, simulate_batch, sweep
from .criteria import evaluate_criteria
from .evaluate import Evaluator, TuningResult, evaluator
from .margins import Margins, margins
from .table import CRITERIA, Criteria
from .baselines import baselines, constrained_optimum, phase_margin_design, ziegler_nichols
from .design import DesignSpace, SIMCProposal, colon_range, propose_space
from .params import EHAParams
from .iodata import IOData, read_csv
from .metrics import (ErrorIntegrals, RelativeErrors, StepMetrics, error_integrals, fit_percent, nrmse, pareto_front,
                      relative_errors, step_metrics)
from .pid import PID, PIDBank
from .plots import (plot_compare, plot_io, plot_ise_maps, plot_overlay, plot_parity, plot_pzmap, plot_resid,
                    plot_response, plot_tuning, plot_pareto, plot_loop)
from .rbf import RBFConditioningWarning, RBFNetwork, minmax_scale
from .record import Identification, finding, identify, is_shipped, load_record, sample_range, unit_labels
from .closedloop_validation import ClosedLoopCompare, ControllerMismatchWarning, compare_closed_loop
from .response import Response
from .linear import linearise
from .rig import RigResponse, ScenarioResponse, effects_study, run_closed_loop, run_scenarios
from .robust import RobustSweep, rig_evaluator, robust_evaluator, robust_sweep
from .uncertainty import UncertaintyModel, sample_scenarios
from .style import use_workbook_style
from .tuning import tune
from .adaptive import AdaptiveTuner, tune_adaptive
from .faults import RecordCheck, RecordFaultWarning, check_record
from .validation import (CompareResult, ModelFacts, OrderTable, ResidResult, arxstruc, compare, model_facts,
                         resid, selstruc)
from .widgets import gain_panel, gain_sliders
from .calibration import Calibration, CalibrationWarning, calibrate
from .twin import EmulatedRig, NotebookSetup, emulated_rig, notebook_setup

__all__ = [
    "paper",
    "IOData", "read_csv",
    "ARXModel", "arx", "fpe_paper", "fpe_current",
    "CompareResult", "compare", "ResidResult", "resid", "OrderTable", "arxstruc", "selstruc",
    "ModelFacts", "model_facts", "plot_io", "plot_compare", "plot_resid", "plot_pzmap",
    "PID", "PIDBank",
    "Response", "make_reference", "simulate_batch", "BatchResponse", "sweep", "step_metrics", "error_integrals",
    "plot_ise_maps", "plot_response", "plot_overlay",
    "StepMetrics", "ErrorIntegrals", "relative_errors", "RelativeErrors", "nrmse", "fit_percent", "plot_parity",
    "DesignSpace", "colon_range", "propose_space", "SIMCProposal",
    "RBFNetwork", "RBFConditioningWarning", "minmax_scale",
    "tune", "TuningResult", "Evaluator", "evaluator", "rig_evaluator", "plot_tuning",
    "tune_adaptive", "AdaptiveTuner", "peers",
    "check_record", "RecordCheck", "RecordFaultWarning",
    "emulator", "rig", "EHAParams", "run_closed_loop", "run_scenarios", "RigResponse", "effects_study",
    "uncertainty", "UncertaintyModel", "sample_scenarios", "ScenarioResponse", "linearise",
    "robust", "robust_evaluator", "robust_sweep", "RobustSweep",
    "gain_sliders", "gain_panel", "use_workbook_style",
    "load_record", "sample_range", "unit_labels", "identify", "Identification", "compare_closed_loop", "ClosedLoopCompare",
    "ControllerMismatchWarning",
    "margins", "Margins", "evaluate_criteria", "Criteria", "CRITERIA", "pareto_front", "plot_pareto",
    "calibration", "calibrate", "Calibration", "CalibrationWarning", "twin", "emulated_rig", "EmulatedRig",
    "notebook_setup", "NotebookSetup",
    "is_shipped", "finding", "plot_loop",
    "baselines", "constrained_optimum", "phase_margin_design", "ziegler_nichols",
]
