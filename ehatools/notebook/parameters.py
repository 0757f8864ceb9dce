"""The settings of the notebooks' ``parameters`` cells: read, checked and injected.

``-p NAME VALUE`` (:func:`parse_value`) and a TOML file (``--params FILE``, :func:`read_params`)
override a setting of the notebooks' ``parameters`` cell for the whole workbook: a cell
``NAME = VALUE`` is injected right after that cell (as papermill does) in every notebook whose
parameters cell sets NAME (:func:`ehatools.notebook.cells.inject_parameters`); the others run unchanged.  ``-p`` given
alongside a file overrides it.  Everything is checked before any kernel starts
(:func:`gather_parameters`), and a bad setting is one line of error:

* a NAME (or file key) that no notebook's parameters cell sets, or that is not a
  Python identifier;
* a VALUE that is not a Python literal (``2``, ``0.05``, ``(3, 3, 1)``,
  ``{"Kp": 3.0}``, ``None``, ``'text'``).  An unquoted word is taken as a string
  where the notebooks set NAME to a string or to None (``-p RECORD my_rig.mat``,
  ``-p POSITION_UNIT mm``); elsewhere, or where it looks like a broken literal
  (brackets, quotes, commas, a leading digit: ``-p ORDERS "(3, 3"``), it is an error naming the parameter;
* a VALUE of another kind than the notebooks' setting (a number for a tuple, ...;
  ``None`` is always accepted, and so is anything where the setting is ``None``).

Paths: a ``*_PATH`` or ``RECORD`` value given with ``-p`` that exists relative to the current
folder is made absolute (kernels run in ``notebooks/``); in a params file a relative one is
relative to the file's folder.  TOML arrays become tuples.
"""

from __future__ import annotations

import ast
from pathlib import Path

from .cells import NOT_LITERAL, check_names, parameter_defaults
from .locate import workbook_notebooks

__all__ = ["UPDATE_WITH_PARAMETERS", "parse_value", "read_params", "plan_parameters", "gather_parameters",
           "workbook_parameters", "check_run_options"]

#: The error of a run asked both to write its outputs back and to override parameters.
UPDATE_WITH_PARAMETERS = "--update-notebooks cannot be combined with parameter overrides"


def check_run_options(parameters=None, update: bool = False, jobs: int = 1, option: str = "") -> None:
    """Refuse a run that writes its outputs back with parameter overrides, or runs no notebook at once.

    Parameters
    ----------
    parameters : dict, optional
        The overrides ``{name: value}``.
    update : bool
        Whether the run writes the executed notebooks back over their sources.
    jobs : int
        Notebooks run at once [-].
    option : str
        Prefix of the option names in the message: ``"--"`` on the command line, ``""`` in the API.

    Raises
    ------
    ValueError
        :data:`UPDATE_WITH_PARAMETERS`, or ``jobs < 1``.
    """
    if parameters and update:
        raise ValueError(UPDATE_WITH_PARAMETERS)
    if jobs < 1:
        raise ValueError(f"{option}jobs must be >= 1, got {jobs}")


def _is_path(name):
    """Whether a parameter holds a file path (made absolute for the kernels)."""
    return name.endswith("_PATH") or name == "RECORD"


def _kind(value):
    if value is None or value is NOT_LITERAL:
        return None
    if isinstance(value, bool):
        return "a bool"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, (tuple, list)):
        return "a tuple"
    if isinstance(value, dict):
        return "a dict"
    if isinstance(value, str):
        return "a string"
    return None


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def parse_value(name: str, text: str, defaults: dict):
    """Read a ``-p NAME VALUE`` value as the notebooks expect it.

    Parameters
    ----------
    name : str
        The parameter name.
    text : str
        The value as typed.
    defaults : dict
        ``{notebook name: value}`` of NAME in the notebooks that set it (see
        :func:`~ehatools.notebook.cells.parameter_defaults`).

    Returns
    -------
    object
        The Python literal; an unquoted non-literal word (no brackets, quotes or commas, no
        leading digit) is returned as a string where a notebook sets NAME to a string or None.  An existing relative ``*_PATH`` is made absolute.

    Raises
    ------
    ValueError
        A non-literal where no notebook sets NAME to a string, or a literal of another kind
        than the notebooks' setting (the message names the parameter and the notebook).
    """
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        bare = not any(c in text for c in "()[]{}'\",") and not text[:1].isdigit()
        if not (bare and any(isinstance(v, str) or v is None for v in defaults.values())):
            nb, v = next(iter(defaults.items()))
            shown = "a non-literal expression" if v is NOT_LITERAL else repr(v)
            raise ValueError(f"-p {name} {text!r}: not a Python literal (e.g. 2, 0.05, (3, 3, 1), 'text'); "
                             f"{nb} sets {name} = {shown}") from None
        value = text
    value = _check_kind(name, value, defaults, f"-p {name}")
    if isinstance(value, str) and _is_path(name) and not Path(value).is_absolute() and Path(value).exists():
        value = str(Path(value).resolve())     # kernels run in notebooks/
    return value


def _check_kind(name, value, defaults, where):
    want = {nb: _kind(v) for nb, v in defaults.items() if _kind(v) is not None}
    got = _kind(value)
    if got is None or not want or got in want.values():
        return value
    nb, kind = next(iter(want.items()))
    raise ValueError(f"{where}: {value!r} is {got}, but {nb} sets {name} to {kind} ({defaults[nb]!r})")


def read_params(path) -> dict:
    """Read a parameters file (TOML, standard library ``tomllib``).

    Parameters
    ----------
    path : path-like
        The file: top-level ``NAME = value`` pairs and ``[NAME]`` tables (dicts, e.g.
        ``[COLUMNS]``, ``[CONTROLLER]``).

    Returns
    -------
    dict
        ``{NAME: value}`` with arrays as tuples and relative ``*_PATH`` and ``RECORD`` strings made absolute
        from the file's folder.

    Raises
    ------
    ValueError
        A missing or malformed file (the file and the parser's message are named).
    """
    import tomllib

    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"--params {path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"--params {path}: not valid TOML ({exc})") from None
    out = {}
    for k, v in raw.items():
        v = _tuples(v)
        if isinstance(v, str) and _is_path(k) and not Path(v).is_absolute():
            v = str((path.resolve().parent / v).resolve())
        out[k] = v
    return out


def plan_parameters(notebooks, parameters: dict, source: dict | None = None) -> dict:
    """Which notebook gets which override; every name must be set by some notebook.

    Parameters
    ----------
    notebooks : dict
        ``{path: {name: default}}`` (see :func:`~ehatools.notebook.cells.parameter_defaults`).
    parameters : dict
        ``{name: value}``, all overrides.
    source : dict, optional
        ``{name: where}`` (``"-p"`` or the params file) for the messages.

    Returns
    -------
    dict
        ``{path: {name: value}}``: each notebook gets the names its parameters cell sets.

    Raises
    ------
    ValueError
        A name that is not an identifier or that no notebook sets (named with where it came
        from and the names the notebooks do set).
    """
    source = source or {}
    check_names(parameters, source)
    known = set().union(*[set(d) for d in notebooks.values()]) if notebooks else set()
    unknown = [k for k in parameters if k not in known]
    if unknown:
        where = source.get(unknown[0], "-p")
        what = f"unknown key {unknown[0]!r} in {where}" if where != "-p" else f"-p {unknown[0]}: unknown parameter"
        raise ValueError(f"{what}: no notebook's parameters cell sets it (they set {', '.join(sorted(known))})")
    return {p: {k: v for k, v in parameters.items() if k in d} for p, d in notebooks.items()}


def _workbook_defaults(paths):
    """``{path: parameter_defaults}`` of the selected notebooks and the other numbered ones beside them."""
    import nbformat

    return {p: parameter_defaults(nbformat.read(p, as_version=4)) for p in workbook_notebooks(paths)}


def workbook_parameters(paths, parameters: dict) -> dict:
    """The overrides each selected notebook gets, checked against the whole workbook.

    Parameters
    ----------
    paths : list of pathlib.Path
        The notebooks to run.
    parameters : dict
        ``{name: value}``.

    Returns
    -------
    dict
        ``{path: {name: value}}`` for every path and the other numbered notebooks of their folders
        (:func:`plan_parameters`).

    Raises
    ------
    ValueError
        As :func:`plan_parameters`.
    """
    return plan_parameters(_workbook_defaults(paths), dict(parameters))


def gather_parameters(paths, pairs, params_file=None, note=None) -> dict:
    """All overrides of a command line, checked: the params file first, then ``-p`` pairs over it.

    A name is checked against every numbered notebook beside the selected ones, so a params file
    written for the whole workbook also runs a few of its notebooks; the names only notebooks left
    out set are dropped, and ``note`` is told which.

    Parameters
    ----------
    paths : list of pathlib.Path
        The notebooks to run.
    pairs : list of (str, str)
        The ``-p NAME VALUE`` pairs, as typed.
    params_file : path-like, optional
        The ``--params`` TOML file (:func:`read_params`).
    note : callable, optional
        Called with one line naming the overrides that no selected notebook sets.

    Returns
    -------
    dict
        ``{name: value}`` of the overrides the selected notebooks set.

    Raises
    ------
    ValueError
        Any bad name, value or file (one line: see the module docstring).
    """
    defaults = _workbook_defaults(paths)
    by_name = {}
    for p, d in defaults.items():
        for k, v in d.items():
            by_name.setdefault(k, {})[p.name] = v
    params, source = {}, {}
    if params_file:
        for k, v in read_params(params_file).items():
            params[k], source[k] = v, f"{params_file}"
    for name, text in pairs:
        check_names([name])
        if name not in by_name:
            plan_parameters(defaults, {name: None}, {name: "-p"})   # raises the unknown-name line
        params[name], source[name] = parse_value(name, text, by_name[name]), "-p"
    plan_parameters(defaults, params, source)
    for k, v in params.items():
        if source[k] != "-p":
            _check_kind(k, v, by_name[k], f"{source[k]}: {k}")
    used = {k for p in paths for k in defaults[p]}       # the names the selected notebooks set
    unused = sorted(k for k in params if k not in used)
    if unused and note is not None:
        note(f"not used by the notebooks run here (their other notebooks set them): {', '.join(unused)}")
    return {k: v for k, v in params.items() if k in used}
