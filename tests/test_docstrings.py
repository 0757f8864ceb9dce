"""Every public function, method, property and class of every ehatools module is documented.

A generic check in the spirit of python-control's ``control/tests/docstrings_test.py``: for each
public callable (listed in a module's ``__all__``, plus the public methods of the public classes)
the numpydoc ``Parameters`` section (a class: its own docstring) must name every parameter of the
signature, and a callable that returns something documents it under ``Returns`` (or ``Yields``).
Shared entries such as ``a, b : float`` count for each name; ``*args`` and ``**kw`` are matched
with or without their stars.  A public property of a public class takes no parameters and, in
numpydoc, has no ``Returns`` section: its docstring's summary line describes the value it returns,
so that docstring must be there.
"""

import functools
import importlib
import inspect
import pkgutil
import re

import pytest

import ehatools

MODULES = sorted(name for name in (m.name.removeprefix("ehatools.")    # the subpackages' modules too (notebook.cli)
                                   for m in pkgutil.walk_packages(ehatools.__path__, "ehatools."))
                 if not any(part.startswith("_") for part in name.split(".")))
SECTION = re.compile(r"^\s*([A-Z][A-Za-z ]+)\n\s*-{3,}\s*$", re.M)


def sections(doc):
    """{section title: body} of a numpydoc docstring."""
    doc = inspect.cleandoc(doc or "")
    heads = list(SECTION.finditer(doc))
    out = {}
    for h, nxt in zip(heads, heads[1:] + [None]):
        out[h.group(1).strip()] = doc[h.end():nxt.start() if nxt else len(doc)]
    return out


def documented_names(body):
    """Parameter names of a Parameters section: the unindented ``name : type`` / ``a, b`` lines."""
    names = set()
    for line in body.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ", 1)[0]
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def public_callables():
    for modname in MODULES:
        mod = importlib.import_module(f"ehatools.{modname}")
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                yield f"{modname}.{name}", obj, False
            elif inspect.isclass(obj) and obj.__module__ == mod.__name__:
                yield f"{modname}.{name}", obj, True
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    if isinstance(member, (staticmethod, classmethod)):
                        member = member.__func__
                    if inspect.isfunction(member):
                        yield f"{modname}.{name}.{attr}", member, False


CALLABLES = list(public_callables())


def public_properties():
    """(name, property) of every public property (or cached_property) of every public class."""
    for modname in MODULES:
        mod = importlib.import_module(f"ehatools.{modname}")
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if inspect.isclass(obj) and obj.__module__ == mod.__name__:
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and isinstance(member, (property, functools.cached_property)):
                        yield f"{modname}.{name}.{attr}", member


PROPERTIES = list(public_properties())


def property_problem(prop):
    """Why a property's docstring falls short, or None.

    Parameters
    ----------
    prop : property or functools.cached_property
        The class attribute.

    Returns
    -------
    str or None
        The problem, None for a documented property.
    """
    getter = prop.fget if isinstance(prop, property) else prop.func
    if not inspect.cleandoc(getter.__doc__ or ""):
        return "has no docstring describing the value it returns"
    return None


def signature_params(obj, is_class):
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


def inner_returns(func):
    """True if ``func`` itself (not a nested function) has a ``return <value>`` or yields."""
    import ast
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError):
        return False
    fn = tree.body[0]
    stack = list(ast.iter_child_nodes(fn))
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Return) and node.value is not None and not (
                isinstance(node.value, ast.Constant) and node.value.value is None):
            return True
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            return True
        stack.extend(ast.iter_child_nodes(node))
    return False


def test_the_walk_finds_the_public_api():
    names = {n for n, _, _ in CALLABLES}
    for expected in ("iodata.read_csv", "arxmodel.arx", "validation.compare", "design.DesignSpace",
                     "closedloop.sweep", "rbf.RBFNetwork", "rbf.RBFNetwork.fit", "tuning.tune",
                     "emulated_loop.run_closed_loop", "scenarios.run_scenarios", "criteria.Criteria.best", "margins.loop_margins",
                     "params.EHAParams.table", "pid.PID.bank"):
        assert expected in names
    assert len(names) > 80
    properties = {n for n, _ in PROPERTIES}
    for expected in ("arxmodel.ARXModel.fpe", "design.DesignSpace.gains", "iodata.IOData.t",
                     "response.Response.ise", "params.EHAParams.area", "criteria.Criteria.names"):
        assert expected in properties
    assert len(properties) > 35


@pytest.mark.parametrize("name, obj, is_class", CALLABLES, ids=[c[0] for c in CALLABLES])
def test_every_parameter_is_documented(name, obj, is_class):
    params = signature_params(obj, is_class)
    if is_class and params and getattr(obj, "__dataclass_fields__", None):
        # dataclass fields may be documented as Parameters or as Attributes, a field inherited from
        # a base dataclass in that base's docstring (shared fields are documented once)
        body = ""
        for klass in obj.__mro__:
            if getattr(klass, "__dataclass_fields__", None):
                secs = sections(klass.__doc__)
                body += "\n" + secs.get("Parameters", "") + "\n" + secs.get("Attributes", "")
    else:
        body = sections(obj.__doc__).get("Parameters", "")
    assert obj.__doc__, f"{name} has no docstring"
    missing = [p for p in params if p not in documented_names(body)]
    assert not missing, f"{name}: parameters not documented under 'Parameters': {missing}"


@pytest.mark.parametrize("name, prop", PROPERTIES, ids=[p[0] for p in PROPERTIES])
def test_every_property_is_documented(name, prop):
    problem = property_problem(prop)
    assert problem is None, f"{name} {problem}"


@pytest.mark.parametrize("name, obj, is_class", [c for c in CALLABLES if not c[2]],
                         ids=[c[0] for c in CALLABLES if not c[2]])
def test_every_return_value_is_documented(name, obj, is_class):
    if obj.__name__.startswith("__") or not inner_returns(obj):
        return
    secs = sections(obj.__doc__)
    assert secs.get("Returns", "").strip() or secs.get("Yields", "").strip(), \
        f"{name} returns a value but has no 'Returns' section"


def test_the_checks_can_fail():
    def f(a, b, *args, **kw):
        """Do.

        Parameters
        ----------
        a, b : float
            Values [m].
        *args
            More.
        """
        return a

    assert documented_names(sections(f.__doc__)["Parameters"]) == {"a", "b", "args"}
    assert "kw" not in documented_names(sections(f.__doc__)["Parameters"])
    assert inner_returns(f) and "Returns" not in sections(f.__doc__)

    class C:
        @property
        def bare(self):
            return 1

        @property
        def blank(self):
            """ """
            return 1

        @functools.cached_property
        def fine(self):
            """Value [m]."""
            return 1

    assert property_problem(C.bare) and property_problem(C.blank)
    assert property_problem(vars(C)["fine"]) is None
