"""A notebook's ``parameters`` cell: the settings it makes, and the cell of overrides injected after it.

The cell tagged ``parameters`` sets a notebook's settings (``RECORD``, ``ORDERS``, ...).
:func:`parameter_defaults` reads what it sets without running it; :func:`inject_parameters` puts a
cell of overrides, tagged ``injected-parameters``, right after it, as papermill does.
"""

from __future__ import annotations

import ast

__all__ = ["NOT_LITERAL", "check_names", "parameter_defaults", "inject_parameters"]

#: The value :func:`parameter_defaults` gives a setting that is not a Python literal (``range(1, 5)``).
NOT_LITERAL = object()


def check_names(names, source=None) -> None:
    """Refuse a parameter name that is not a Python identifier.

    Parameters
    ----------
    names : iterable of str
        The parameter names.
    source : dict, optional
        ``{name: where}`` (the params file) for the message; a name not in it came from ``-p``.

    Raises
    ------
    ValueError
        Naming the first bad name and where it came from (``-p NAME`` or the file).
    """
    bad = next((k for k in names if not str(k).isidentifier()), None)
    if bad is not None:
        where = (source or {}).get(bad, f"-p {bad}")
        raise ValueError(f"{where}: parameter name {bad!r} is not a Python identifier")


def _parameters_cell(nb):
    idx = [i for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])]
    return idx[0] if idx else None


def parameter_defaults(nb) -> dict:
    """The names a notebook's ``parameters`` cell sets, with their values where they are literals.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The notebook.

    Returns
    -------
    dict
        ``{name: value}``; a value that is not a Python literal (``range(1, 5)``) is
        :data:`NOT_LITERAL`.  Empty if there is no cell tagged ``parameters``.
    """
    i = _parameters_cell(nb)
    if i is None:
        return {}
    out = {}
    for node in ast.walk(ast.parse(nb.cells[i].source)):
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name):
                    try:
                        out[t.id] = ast.literal_eval(node.value) if node.value is not None else NOT_LITERAL
                    except (ValueError, SyntaxError, TypeError):
                        out[t.id] = NOT_LITERAL
                else:
                    for n in ast.walk(t):
                        if isinstance(n, ast.Name):
                            out[n.id] = NOT_LITERAL
    return out


def inject_parameters(nb, parameters: dict) -> None:
    """Insert a cell setting ``parameters`` right after the cell tagged ``parameters``.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The notebook, changed in place.
    parameters : dict
        ``{name: value}``; each value is written with ``repr``.

    Raises
    ------
    ValueError
        If a name is not an identifier, the notebook has no cell tagged ``parameters``, or
        its parameters cell does not set a name.
    """
    import nbformat

    if not parameters:
        return
    check_names(parameters)
    idx = _parameters_cell(nb)
    if idx is None:
        raise ValueError("the notebook has no cell tagged 'parameters' to override")
    known = parameter_defaults(nb)
    unknown = [k for k in parameters if k not in known]
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}: the parameters cell sets {sorted(known)}")
    src = "# Parameters injected by ehatools.workbook\n" + "\n".join(f"{k} = {v!r}" for k, v in parameters.items())
    cell = nbformat.v4.new_code_cell(src, metadata={"tags": ["injected-parameters"]})
    nb.cells.insert(idx + 1, cell)
