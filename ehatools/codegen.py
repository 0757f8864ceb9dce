"""C99 and IEC 61131-3 Structured Text code of a PID, printed from one description of its arithmetic.

:func:`pid_program` turns a :class:`ehatools.pid.PID` into a :class:`Program`: three short lists of
statements (``init``, ``preset`` and ``step``) over a handful of expression nodes.  :func:`emit_c`
and :func:`emit_st` print the same statements, fully parenthesised, so both languages evaluate the
same operations in the same order as :meth:`ehatools.pid.PIDBank.step`; :func:`write_code` writes
the files.  The step's operation order (the law of :class:`ehatools.pid.PIDBank`, see its Notes)::

    fault guard:  r or y not finite, y outside [y_min, y_max], or the fault flag set
                  -> fault = 1, u = u_last, no state changes
    after preset: x_d at its steady value for e, x_i = u_hold - (the P and D terms), u = u_hold
    e   = r - y
    v   = (Kp + d_d) e + x_i + c_d x_d           (1-DOF; 2-DOF: Kp e_p + x_i + c_d x_d + d_d e_d)
    x_d = a_d x_d + b_d e                        (2-DOF: e_d)
    di  = Ki Ts e
    u   = clip(v, lo, hi); x_i += di unless clamped (or x_i += di without limits)
    u   = clip(u, u_last - du_max, u_last + du_max)   (optional rate limit)
    u_last = u

Constants are printed with 17 significant digits (``%.16e``; whole numbers exactly, as ``-10.0``),
so they read back to the same binary64 number; compile the C with ``-ffp-contract=off`` (no fused multiply-add) for results
bit-identical to :class:`~ehatools.pid.PIDBank`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ._checks import finite_real

__all__ = ["Program", "pid_program", "emit_c", "emit_st", "write_code", "GeneratedCode", "STATE"]

#: The controller's state, in the C struct's order: integrator [command unit], derivative state
#: (last error [position unit] or filter state [command unit]), last output [command unit], fault flag,
#: preset pending (the next step engages bumplessly).
STATE = ("x_i", "x_d", "u_last", "fault", "pending")
_LOCALS = ("e", "e_p", "e_d", "v", "u", "di")
_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,30}$")


# Expression nodes: ("num", float) | ("var", name) | ("bin", op, a, b) | ("nonfinite", a) | ("true",) | ("false",)
# op in "+ - * < > or and".  Statements: ("set", name, expr) | ("if", cond, [then], [else]).
def _num(x):
    return ("num", float(x))


def _var(name):
    return ("var", name)


def _bin(op, a, b):
    return ("bin", op, a, b)


def _add(a, b):
    return _bin("+", a, b)


def _mul(a, b):
    return _bin("*", a, b)


@dataclass(frozen=True)
class Program:
    """The arithmetic of one controller, as statements both emitters print.

    Attributes
    ----------
    name : str
        The C prefix / ST function block name (a C identifier).
    init, preset, step : tuple
        Statements of ``NAME_init`` (all states zero), ``NAME_preset`` (holding command ``u_hold``
        [command unit] stored, fault cleared, engagement pending) and ``NAME_step`` (output ``u``
        [command unit] from inputs ``r``, ``y`` [position unit]).  The first step after a preset
        outputs ``u_hold`` exactly: it sets the derivative state to its steady value for the
        present error (no derivative kick) and the integrator to ``u_hold`` minus the
        proportional and derivative terms, so the command does not jump when the loop engages
        with any r and y (a hanging load does not drop).
    constants : dict
        Name -> value of every constant the step uses (gains [command unit per position unit],
        limits [command unit], measurement range [position unit]), for the files' comments.
    pid : PID
        The controller the program implements.
    measurement_range : (float, float) or None
        Valid measurement (lo, hi) [position unit]; outside it the fault guard holds the output.
    rate_limit : float or None
        Largest output change per sample [command unit].
    units : (str, str)
        The names of the position (input) and command (output) units, for the files' comments.
    """

    name: str
    init: tuple
    preset: tuple
    step: tuple
    constants: dict
    pid: object
    measurement_range: tuple | None
    rate_limit: float | None
    units: tuple = ("position unit", "command unit")


def pid_program(pid, name="eha_pid", measurement_range=None, rate_limit=None,
                units=("position unit", "command unit")) -> Program:
    """The statements of ``pid``'s law with bumpless preset, fault guard and optional rate limit.

    Parameters
    ----------
    pid : PID
        The controller (gains per the units its code will see: [command unit per position unit]).
    name : str
        C prefix and ST function block name: a letter, then letters, digits or ``_`` (at most 31).
    measurement_range : (float, float), optional
        Valid measurement (lo, hi) [position unit, as ``y``]; a sample outside it (or not finite)
        holds the last output and sets the fault flag.  None: only non-finite samples are faults.
    rate_limit : float, optional
        Largest change of the output per sample [command unit] (> 0); None: none.
    units : (str, str)
        Names of the input (r, y) and output units, e.g. ``("mm", "%")``, for the comments.

    Returns
    -------
    Program

    Raises
    ------
    ValueError
        A name that is not an identifier; a range with lo >= hi or not finite; a rate limit <= 0.
    """
    if not isinstance(name, str) or not _IDENT.match(name):
        raise ValueError(f"code name must be a C/ST identifier (a letter, then letters, digits or _; at most 31), "
                         f"got {name!r}")
    if measurement_range is not None:
        lo, hi = (finite_real(v, "measurement_range", "position unit") for v in measurement_range)
        if not lo < hi:
            raise ValueError(f"measurement_range must be (lo, hi) with lo < hi [position unit], got {measurement_range!r}")
        measurement_range = (lo, hi)
    if rate_limit is not None:
        rate_limit = finite_real(rate_limit, "rate_limit", "command unit per sample")
        if rate_limit <= 0:
            raise ValueError(f"rate_limit must be > 0 [command unit per sample], got {rate_limit!r}")
    bank = pid.bank()
    k = {"KITS": float(bank.ki_ts[0]), "A_D": float(bank.a_d), "B_D": float(bank.b_d[0]),
         "C_D": float(bank.c_d[0]), "XSS": float(bank.b_d[0]) / (1.0 - float(bank.a_d))}
    e, x_i, x_d, r, y = _var("e"), _var("x_i"), _var("x_d"), _var("r"), _var("y")
    errors = [("set", "e", _bin("-", r, y))]
    if bank.two_dof:
        k |= {"KP": float(bank.kp[0]), "D_D": float(bank.d_d[0]), "OMB": 1.0 - bank.b, "OMC": 1.0 - bank.c}
        errors += [("set", "e_p", _bin("-", e, _mul(_num(k["OMB"]), r))),
                   ("set", "e_d", _bin("-", e, _mul(_num(k["OMC"]), r)))]
        e_d = _var("e_d")

        def command(xi):
            return _add(_add(_add(_mul(_num(k["KP"]), _var("e_p")), xi), _mul(_num(k["C_D"]), x_d)),
                        _mul(_num(k["D_D"]), e_d))
    else:
        k["FT"] = float(bank.feedthrough[0])
        e_d = e

        def command(xi):
            return _add(_add(_mul(_num(k["FT"]), e), xi), _mul(_num(k["C_D"]), x_d))
    body = errors + [("set", "v", command(x_i)),
                     ("set", "x_d", _add(_mul(_num(k["A_D"]), x_d), _mul(_num(k["B_D"]), e_d))),
                     ("set", "di", _mul(_num(k["KITS"]), e))]
    u, v, di = _var("u"), _var("v"), _var("di")
    if bank.u_limits is None:
        body += [("set", "x_i", _add(x_i, di)), ("set", "u", v)]
    else:
        lo, hi = bank.u_limits
        k |= {"U_LO": lo, "U_HI": hi}
        body += [("set", "u", v),
                 ("if", _bin("<", u, _num(lo)), [("set", "u", _num(lo))], []),     # np.clip: max(v, lo) ...
                 ("if", _bin(">", u, _num(hi)), [("set", "u", _num(hi))], []),     # ... then min(., hi)
                 ("if", _bin("or", _bin("and", _bin(">", v, _num(hi)), _bin(">", di, _num(0.0))),
                             _bin("and", _bin("<", v, _num(lo)), _bin("<", di, _num(0.0)))),
                  [("set", "x_i", _add(x_i, _num(0.0)))], [("set", "x_i", _add(x_i, di))])]
    if rate_limit is not None:
        k["DU"] = rate_limit
        up, down = _add(_var("u_last"), _num(rate_limit)), _bin("-", _var("u_last"), _num(rate_limit))
        body += [("if", _bin(">", u, up), [("set", "u", up)], []),
                 ("if", _bin("<", u, down), [("set", "u", down)], [])]
    body.append(("set", "u_last", u))
    # the first step after a preset: the derivative state at its steady value for this error (no
    # derivative kick) and the integrator such that the command is the holding command u_last
    engage = errors + [("set", "x_d", _mul(_num(k["XSS"]), e_d)), ("set", "v", command(_num(0.0))),
                       ("set", "x_i", _bin("-", _var("u_last"), v)), ("set", "u", _var("u_last")),
                       ("set", "pending", ("false",))]
    bad = _bin("or", _bin("or", ("nonfinite", r), ("nonfinite", y)), _var("fault"))
    if measurement_range is not None:
        k |= {"Y_MIN": measurement_range[0], "Y_MAX": measurement_range[1]}
        bad = _bin("or", bad, _bin("or", _bin("<", y, _num(measurement_range[0])),
                                   _bin(">", y, _num(measurement_range[1]))))
    step = (("if", bad, [("set", "fault", ("true",)), ("set", "u", _var("u_last"))],
             [("if", _var("pending"), engage, body)]),)
    init = tuple(("set", st, ("false",) if st in ("fault", "pending") else _num(0.0)) for st in STATE)
    preset = (("set", "x_i", _num(0.0)), ("set", "x_d", _num(0.0)), ("set", "u_last", _var("u_hold")),
              ("set", "fault", ("false",)), ("set", "pending", ("true",)))
    return Program(name=name, init=init, preset=preset, step=step, constants=k, pid=pid,
                   measurement_range=measurement_range, rate_limit=rate_limit, units=tuple(units))


def _num_text(x):
    """A binary64 constant as text that reads back to the same number: whole numbers below 2**53
    exactly (``-10.0``), every other value with 17 significant digits (``%.16e``)."""
    text = f"{x:.1f}" if x.is_integer() and abs(x) < 2.0 ** 53 else f"{x:.16e}"
    return f"({text})" if text.startswith("-") else text


_PRECEDENCE = {"or": 1, "and": 2, "<": 3, ">": 3, "<>": 3, "+": 4, "-": 4, "*": 5}


def _expr(node, lang, context=0, right=False):
    """``node`` printed with the parentheses that the languages' shared precedence needs.

    Both C and ST bind ``*`` before ``+ -``, these before comparisons, AND before OR, all left to
    right; a right operand of equal precedence keeps its parentheses, so ``a + (b + c)`` is never
    re-associated.
    """
    kind = node[0]
    if kind == "num":
        return _num_text(node[1])
    if kind == "var":
        name = node[1]
        return f"s->{name}" if lang == "c" and name in STATE else name
    if kind == "true":
        return "1" if lang == "c" else "TRUE"
    if kind == "false":
        return "0" if lang == "c" else "FALSE"
    if kind == "nonfinite":                # (a - a) is NaN exactly for a NaN or an infinite a
        a = _expr(node[1], lang, 4, True)
        text = f"{a} - {a} {'!=' if lang == 'c' else '<>'} {a} - {a}"
        prec = 3
    else:
        _, op, a, b = node
        prec = _PRECEDENCE[op]
        word = {"or": "||", "and": "&&"}.get(op, op) if lang == "c" else {"or": "OR", "and": "AND"}.get(op, op)
        inner = 2.5 if op == "or" else prec          # AND inside OR in parentheses, as compilers advise
        text = f"{_expr(a, lang, inner)} {word} {_expr(b, lang, inner, True)}"
    return f"({text})" if prec < context or (right and prec == context) else text


#: The words of an if statement per language: its head (the condition put in), its else and its end.
_IF_WORDS = {"c": ("if ({}) {{", "} else {", "}"), "st": ("IF {} THEN", "ELSE", "END_IF;")}


def _statements(stmts, lang, indent):
    pad = " " * indent
    lines = []
    if_, else_, end = _IF_WORDS[lang]
    for st in stmts:
        if st[0] == "set":
            _, name, value = st
            target = f"s->{name}" if lang == "c" and name in STATE else name
            lines.append(f"{pad}{target} {'=' if lang == 'c' else ':='} {_expr(value, lang)};")
            continue
        _, cond, then, orelse = st
        lines.append(pad + if_.format(_expr(cond, lang)))
        lines += _statements(then, lang, indent + 4)
        if orelse:
            lines.append(pad + else_)
            lines += _statements(orelse, lang, indent + 4)
        lines.append(pad + end)
    return lines


def _describe(program, comment):
    p = program.pid
    y, u = program.units
    form = f"derivative {p.derivative}" + (f", N = {p.N!r} 1/s" if p.N is not None else "")
    rate = f"rate limit {program.rate_limit!r} {u} per sample" if program.rate_limit is not None else "no rate limit"
    range_text = (f"measurement range {program.measurement_range} {y}" if program.measurement_range is not None
                  else "no measurement range")
    lines = [f"PID of ehatools: Kp = {p.Kp!r} {u}/{y}, Ki = {p.Ki!r} {u}/({y} s), Kd = {p.Kd!r} {u} s/{y}, "
             f"Ts = {p.Ts!r} s, {form}; r, y in {y}, output in {u}",
             f"set-point weights b = {p.b!r}, c = {p.c!r}; output limits {p.u_limits} {u} (clamping anti-windup); "
             f"{rate}; {range_text}",
             "The same operations in the same order as ehatools.pid.PIDBank.step (compile C with -ffp-contract=off).",
             "Bumpless start: after preset(u_hold) the next step outputs u_hold, its integrator taking up the rest.",
             "Fault: a non-finite r or y, or y outside the measurement range, holds the last output until init/preset."]
    return [comment.format(line) for line in lines]


@dataclass(frozen=True)
class GeneratedCode:
    """The text of the generated files.

    Attributes
    ----------
    name : str
        The code's name (C prefix, ST function block).
    files : dict
        File name -> text: ``NAME.h``, ``NAME.c`` (C99) and ``NAME.st`` (IEC 61131-3 ST).
    program : Program
        The description both were printed from.
    """

    name: str
    files: dict
    program: Program


def emit_c(program: Program) -> dict:
    """The C99 header and source of ``program``, free of any library but ``<stddef.h>``.

    Parameters
    ----------
    program : Program
        From :func:`pid_program`.

    Returns
    -------
    dict
        ``{"NAME.h": text, "NAME.c": text}``: a state struct ``NAME_state``, ``NAME_init``,
        ``NAME_preset(s, u_hold)``, ``double NAME_step(s, r, y)`` ([position unit] in, [command
        unit] out), ``int NAME_fault(s)`` and ``size_t NAME_state_size(void)``.
    """
    n = program.name
    _, u_unit = program.units
    guard = f"{n.upper()}_H"
    desc = "\n".join(_describe(program, " * {}"))
    header = f"""/*
{desc}
 */
#ifndef {guard}
#define {guard}

#include <stddef.h>

typedef struct {{
    double x_i;     /* integrator [{u_unit}] */
    double x_d;     /* derivative state */
    double u_last;  /* last output [{u_unit}] */
    int fault;      /* 1 after a fault, until {n}_init or {n}_preset */
    int pending;    /* 1 after {n}_preset: the next step engages at u_last */
}} {n}_state;

void {n}_init({n}_state *s);
void {n}_preset({n}_state *s, double u_hold);
double {n}_step({n}_state *s, double r, double y);
int {n}_fault(const {n}_state *s);
size_t {n}_state_size(void);

#endif
"""
    step = "\n".join(_statements(program.step, "c", 4))
    source = f"""/* Generated by ehatools.codegen from the description that also prints {n}.st. */
#include "{n}.h"

void {n}_init({n}_state *s)
{{
{chr(10).join(_statements(program.init, "c", 4))}
}}

void {n}_preset({n}_state *s, double u_hold)
{{
{chr(10).join(_statements(program.preset, "c", 4))}
}}

double {n}_step({n}_state *s, double r, double y)
{{
    double e, e_p, e_d, v, u, di;
    (void)e_p; (void)e_d; (void)di;
{step}
    return u;
}}

int {n}_fault(const {n}_state *s)
{{
    return s->fault;
}}

size_t {n}_state_size(void)
{{
    return sizeof({n}_state);
}}
"""
    return {f"{n}.h": header, f"{n}.c": source}


def emit_st(program: Program, real="LREAL") -> dict:
    """The IEC 61131-3 Structured Text function block of ``program``.

    Parameters
    ----------
    program : Program
        From :func:`pid_program`.
    real : {"LREAL", "REAL"}
        The floating-point type of every variable: LREAL (binary64, as the C and PIDBank) or REAL
        (binary32, the PLC blocks' type; results then differ in the last digits).

    Returns
    -------
    dict
        ``{"NAME.st": text}``: ``FUNCTION_BLOCK NAME`` with inputs ``r``, ``y`` [position unit],
        ``init``, ``preset`` (BOOL, take precedence over the step in that order) and ``u_hold``
        [command unit]; outputs ``u`` [command unit] and ``fault``.

    Raises
    ------
    ValueError
        ``real`` neither LREAL nor REAL.
    """
    if real not in ("LREAL", "REAL"):
        raise ValueError(f"real must be 'LREAL' or 'REAL', got {real!r}")
    n = program.name
    y_u, u_u = program.units
    desc = "\n".join(_describe(program, "(* {} *)"))
    body = ["IF init THEN", *_statements(program.init, "st", 4), "ELSIF preset THEN",
            *_statements(program.preset, "st", 4), "ELSE", *_statements(program.step, "st", 4), "END_IF;"]
    text = f"""{desc}
FUNCTION_BLOCK {n}
VAR_INPUT
    r : {real};        (* reference [{y_u}] *)
    y : {real};        (* measurement [{y_u}] *)
    init : BOOL;       (* TRUE: zero every state *)
    preset : BOOL;     (* TRUE: bumpless start, the next output is u_hold *)
    u_hold : {real};   (* holding command [{u_u}] *)
END_VAR
VAR_OUTPUT
    u : {real};        (* command [{u_u}] *)
    fault : BOOL;      (* TRUE after a non-finite or out-of-range sample, until init or preset *)
END_VAR
VAR
    x_i : {real};
    x_d : {real};
    u_last : {real};
    pending : BOOL;
    e : {real};
    e_p : {real};
    e_d : {real};
    v : {real};
    di : {real};
END_VAR
{chr(10).join("    " + line for line in body)}
END_FUNCTION_BLOCK
"""
    return {f"{n}.st": text}


def write_code(program: Program, folder, force=False, real="LREAL") -> GeneratedCode:
    """Write ``NAME.h``, ``NAME.c`` and ``NAME.st`` of ``program`` into ``folder``.

    Parameters
    ----------
    program : Program
        From :func:`pid_program`.
    folder : str or os.PathLike
        The user's output folder (created if missing).
    force : bool
        Overwrite existing files of these names; False (default) refuses.
    real : {"LREAL", "REAL"}
        The ST's floating-point type (:func:`emit_st`).

    Returns
    -------
    GeneratedCode
        The texts written.

    Raises
    ------
    ValueError
        A file of these names exists and ``force`` is False (the file is named); ``folder`` is a file.
    """
    files = emit_c(program) | emit_st(program, real=real)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"output folder {folder} is a file")
    existing = [str(folder / f) for f in files if (folder / f).exists()]
    if existing and not force:
        raise ValueError(f"{', '.join(existing)} exist(s); pass force=True to overwrite")
    folder.mkdir(parents=True, exist_ok=True)
    for fname, text in files.items():
        (folder / fname).write_text(text, encoding="utf-8")
    return GeneratedCode(name=program.name, files=files, program=program)
