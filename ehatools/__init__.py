"""ehatools: identification and PID tuning of an electro-hydraulic actuator.

The support package of the ehatools workbook (``notebooks/``).  Where things live:

- ``iodata``      validated input/output data, ``read_csv``
- ``filetype``    what a record file is, from its first bytes (``sniff``)
- ``formats``     MAT, HDF5, TDMS and MDF4 records channel by channel, ``list_channels``
- ``timeaxis``    logged time stamps checked against a uniform grid, multi-rate channels resampled
- ``arxmodel``    ARX least squares in MATLAB's conventions, ``ARXModel``
- ``validation``  ``compare`` (fit %), ``resid``, ``arxstruc``/``selstruc``, pole-zero facts and plots
- ``emulator``    the nonlinear model of the paper's EHA rig (eqs. 1-9): compiled Rosenbrock steps, RK4 reference
- ``measurement`` the rig's measurement chain: DAC command path, sensor noise, 16-bit ADC
- ``experiment``  the identification experiment that made ``data/eha_multisine.csv``
- ``pid``         the discrete PID (Simulink parallel form), vectorised
- ``record``      a rig's record: ``load_record``, ``identify`` (one call for every notebook)
- ``operating``   a closed-loop record's operating point and P law, ``reference_deviation``, ``p_law_fit``
- ``recordedloop`` a model validated in the loop of a closed-loop record, ``compare_closed_loop``
- ``loopalgebra`` the loop algebra: plant and loop polynomials, closed-loop poles, Schur-Cohn stability
- ``closedloop``  batch closed-loop simulation of many gain sets, ISE and step metrics, ``sweep``
- ``criteria``    the criteria of gain sets: names and units, ``Criteria`` (the per-gain-set table of every
                  result), the constraint check and the scaled violation
- ``margins``     Ms, Mt, gain/phase margins and the noise gain (H2 norm) of many gain sets
- ``evaluate``    the tuners' contract: ``Evaluator`` in (``evaluator`` on a model, from ``evaluate_criteria``),
                  ``TuningResult`` out
- ``baselines``   classical PID baselines (SIMC, PM 60 deg, Ziegler-Nichols, ...) and the constrained optimum
- ``design``      PID design spaces (the paper's Table 1, SIMC proposals)
- ``display``     numbers and tables as a notebook prints them (engineering notation, blanks)
- ``plan``        the design a notebook runs: the paper's on the shipped record, proposed on any other
- ``rbf``         the RBF network as MATLAB ``newrb`` builds it
- ``tuning``      the paper's Steps 1-7, ``tune``
- ``adaptive``    constrained tuning in few experiments with adaptive RBF surrogates, ``tune_adaptive``
- ``session``     the tuner's persistent, resumable JSON-lines session log
- ``faults``      records checked for saturation, spikes, stuck sensors and quantisation, ``check_record``
- ``peers``       its comparison tuners (COBYQA, Nelder-Mead, differential evolution, random search), budgeted
- ``emulated_loop`` the PID on the nonlinear emulator, many gain sets on one configuration: ``run_closed_loop``
- ``scenarios``   every gain set on many emulator scenarios, in chunks on an executor: ``run_scenarios``
- ``response``    the shared response protocol (time last, (..., n_sets, n_samples)), ``to_frame``, ``plot``
- ``uncertainty`` emulator parameter ranges and seeded scenario sampling
- ``twin``        the twin of a record (the shipped emulator, or the emulator calibrated on it) and the notebooks' setup
- ``linear``      per-scenario linear models (Jacobian of the emulator, ZOH)
- ``robust``      robust cost (mean, worst, CVaR) and constraints over scenarios, ``robust_sweep``; ``emulator_evaluator``
- ``metrics``     ISE/IAE/ITAE, step metrics (as ``control.step_info``), relative errors
- ``plots``       every plot helper (``ax=None`` in, axes out)
- ``paper``       the paper's published numbers, for comparison only
- ``export``      the PID in a target block's parameters and units (MATLAB, Siemens, Beckhoff, CODESYS), ``export_pid``
- ``targets``     the target blocks' documented discrete laws, as simulators
- ``loopcheck``   the target's law in the loop beside the design, ``check_in_loop``; ``resample`` (MATLAB d2d)
- ``codegen``     C99 and IEC 61131-3 Structured Text of a PID from one description of its arithmetic
- ``summary``     a notebook's key results (``report``, ``report_design``), gathered by the runner into ``summary.json``
- ``notebook``    the workbook's tooling, apart from the methods: the notebooks' setup, the assertion
                  policy, the sliders, the figure style and the headless runner (``python -m ehatools.workbook``)

See the README for the public API.
"""

__version__ = "0.1.0"

import importlib as _importlib
import pkgutil as _pkgutil

# The public names and the modules that define them.  They are imported on first use, so that
# ``import ehatools`` (and ``python -m ehatools.workbook``, which runs this file first) does not
# load numba, scipy and python-control before a name needs them.
_PUBLIC = {
    "arxmodel": ("ARXModel", "arx", "fpe_current", "fpe_paper"),
    "closedloop": ("BatchResponse", "make_reference", "simulate_batch", "sweep"),
    "criteria": ("CRITERIA", "Criteria"),
    "evaluate": ("Evaluator", "TuningResult", "evaluate_criteria", "evaluator"),
    "margins": ("Margins", "gain_margin_notes", "loop_margins"),
    "baselines": ("classical_baselines", "constrained_optimum", "phase_margin_design", "ziegler_nichols"),
    "design": ("DesignSpace", "SIMCProposal", "colon_range", "propose_space"),
    "plan": ("DesignPlan", "check_references", "design_plan", "record_references"),
    "display": ("blank_missing", "engineering"),
    "params": ("EHAParams",),
    "iodata": ("IOData", "read_csv", "read_table"),
    "formats": ("ChannelInfo", "RecordFile", "list_channels", "open_record"),
    "timeaxis": ("TimeGrid", "check_grid"),
    "metrics": ("ErrorIntegrals", "RelativeErrors", "StepMetrics", "error_integrals", "fit_percent", "nrmse",
                "pareto_front", "relative_errors", "step_metrics"),
    "operating": ("PLawFit", "ReferenceDeviation", "p_law_fit", "reference_deviation"),
    "pid": ("PID", "PIDBank"),
    "plots": ("plot_compare", "plot_io", "plot_ise_maps", "plot_overlay", "plot_parity", "plot_pzmap", "plot_resid",
              "plot_response", "plot_tuning", "plot_pareto", "plot_loop", "plot_convergence"),
    "rbf": ("RBFConditioningWarning", "RBFNetwork", "minmax_scale"),
    "record": ("Identification", "identify", "load_record", "sample_range", "unit_labels"),
    "recordedloop": ("ClosedLoopCompare", "ControllerMismatchWarning", "compare_closed_loop"),
    "response": ("Response",),
    "linear": ("linearise",),
    "emulated_loop": ("EmulatedLoopResponse", "effects_study", "run_closed_loop"),
    "scenarios": ("ScenarioResponse", "run_scenarios"),
    "robust": ("RobustSweep", "emulator_evaluator", "robust_evaluator", "robust_sweep"),
    "uncertainty": ("UncertaintyModel", "sample_scenarios"),
    "tuning": ("tune",),
    "adaptive": ("AdaptiveTuner", "tune_adaptive"),
    "faults": ("RecordCheck", "RecordFaultWarning", "check_record"),
    "validation": ("CompareResult", "ModelFacts", "OrderTable", "ResidResult", "arxstruc", "compare", "model_facts",
                   "persistence_loss", "resid", "selstruc"),
    "calibration": ("Calibration", "CalibrationWarning", "calibrate"),
    "twin": ("Twin", "twin_of"),
    "export": ("Export", "IOScaling", "TARGETS", "export_pid", "resample_pid"),
    "loopcheck": ("ExportWarning", "LoopCheck", "check_in_loop", "resample"),
    "codegen": ("pid_program", "write_code"),
    "summary": ("report", "report_calibration", "report_design"),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}
_SUBMODULES = frozenset(m.name for m in _pkgutil.iter_modules(__path__))   # ehatools.experiment is run as a script


def __getattr__(name):
    if name in _WHERE:   # bound here on first use: later reads are plain attribute reads
        value = getattr(_importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES and not name.startswith("_"):
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__) | {m for m in _SUBMODULES if not m.startswith("_")})


__all__ = [
    "paper",
    "IOData", "read_csv", "read_table", "list_channels", "open_record", "ChannelInfo", "RecordFile",
    "TimeGrid", "check_grid",
    "ARXModel", "arx", "fpe_paper", "fpe_current",
    "CompareResult", "compare", "ResidResult", "resid", "OrderTable", "arxstruc", "selstruc",
    "ModelFacts", "model_facts", "persistence_loss", "plot_io", "plot_compare", "plot_resid", "plot_pzmap",
    "PID", "PIDBank",
    "Response", "make_reference", "simulate_batch", "BatchResponse", "sweep", "step_metrics", "error_integrals",
    "plot_ise_maps", "plot_response", "plot_overlay",
    "StepMetrics", "ErrorIntegrals", "relative_errors", "RelativeErrors", "nrmse", "fit_percent", "plot_parity",
    "DesignSpace", "colon_range", "propose_space", "SIMCProposal",
    "DesignPlan", "design_plan", "record_references", "check_references", "engineering", "blank_missing",
    "RBFNetwork", "RBFConditioningWarning", "minmax_scale",
    "tune", "TuningResult", "Evaluator", "evaluator", "emulator_evaluator", "plot_tuning",
    "tune_adaptive", "AdaptiveTuner", "peers",
    "check_record", "RecordCheck", "RecordFaultWarning",
    "emulator", "emulated_loop", "scenarios", "EHAParams", "run_closed_loop", "run_scenarios", "EmulatedLoopResponse",
    "effects_study",
    "uncertainty", "UncertaintyModel", "sample_scenarios", "ScenarioResponse", "linearise",
    "robust", "robust_evaluator", "robust_sweep", "RobustSweep",
    "load_record", "sample_range", "unit_labels", "identify", "Identification", "compare_closed_loop", "ClosedLoopCompare",
    "ControllerMismatchWarning",
    "margins", "loop_margins", "Margins", "gain_margin_notes", "evaluate_criteria", "Criteria", "CRITERIA", "pareto_front", "plot_pareto",
    "calibration", "calibrate", "Calibration", "CalibrationWarning", "paperrig", "twin", "twin_of", "Twin",
    "notebook",
    "plot_loop", "plot_convergence", "reference_deviation", "ReferenceDeviation",
    "p_law_fit", "PLawFit",
    "baselines", "classical_baselines", "constrained_optimum", "phase_margin_design", "ziegler_nichols",
    "export_pid", "resample_pid", "Export", "IOScaling", "TARGETS", "check_in_loop", "LoopCheck", "ExportWarning", "resample",
    "pid_program", "write_code",
    "report", "report_design", "report_calibration",
]
