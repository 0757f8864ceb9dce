"""Where the workbook's notebooks are, and a notebook named on the command line.

The workbook is the numbered notebooks ``NN_*.ipynb`` of one folder: ``notebooks/`` beside the
package in a checkout (or an editable install), else ``notebooks/`` in the current folder
(:func:`default_notebooks_dir`).  A notebook is named by a path or, in that folder, by its
number, stem or file name (:func:`resolve_notebooks`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE_ROOT", "NOTEBOOKS", "find_notebooks", "default_notebooks_dir", "resolve_notebooks",
           "workbook_notebooks"]

#: The folder holding the ``ehatools`` package.
PACKAGE_ROOT = Path(__file__).resolve().parent.parent.parent
#: The workbook's notebooks in a checkout (or an editable install): ``notebooks/`` beside the package.
NOTEBOOKS = PACKAGE_ROOT / "notebooks"


def find_notebooks(folder: Path = NOTEBOOKS) -> list[Path]:
    """The numbered notebooks (``NN_*.ipynb``) in ``folder``, in order.

    Parameters
    ----------
    folder : pathlib.Path or str
        Folder to search (default: the repository's ``notebooks/``).

    Returns
    -------
    list of pathlib.Path
        Paths of the ``NN_*.ipynb`` files, sorted by name (file paths, no unit).

    Raises
    ------
    ValueError
        If ``folder`` holds no numbered notebook.
    """
    found = sorted(p for p in Path(folder).glob("[0-9][0-9]_*.ipynb"))
    if not found:
        raise ValueError(f"no numbered notebooks (NN_*.ipynb) found in {folder}")
    return found


def default_notebooks_dir(package_root: Path | str = PACKAGE_ROOT, cwd: Path | str | None = None) -> Path:
    """Where the workbook's notebooks are when none are named on the command line.

    In a checkout (and an editable install) they are ``notebooks/`` beside the package.
    A normal install puts the package in ``site-packages`` without the notebooks (they
    need the repository's ``data/`` too), so ``notebooks/`` in the current folder is
    tried next, i.e. running from a clone works with any install.

    Parameters
    ----------
    package_root : path-like
        The folder holding the ``ehatools`` package (default: this package's parent).
    cwd : path-like, optional
        The current folder (default ``Path.cwd()``).

    Returns
    -------
    pathlib.Path
        The first of ``package_root/notebooks`` and ``cwd/notebooks`` that holds numbered
        notebooks.

    Raises
    ------
    ValueError
        If neither does; the message names both places and what to pass instead.
    """
    cwd = Path.cwd() if cwd is None else Path(cwd)
    tried = []
    for folder in (Path(package_root) / "notebooks", cwd / "notebooks"):
        if folder in tried:
            continue
        tried.append(folder)
        if any(folder.glob("[0-9][0-9]_*.ipynb")):
            return folder
    raise ValueError(f"no workbook notebooks found (looked in {' and '.join(str(t) for t in tried)}): "
                     "this ehatools is installed outside a checkout; run from a clone of the repository "
                     "or name the notebooks, e.g. ehatools-workbook path/to/notebooks/*.ipynb")


def _resolve_one(name):
    """A notebook given as a path, or by its name in the workbook's folder: ``03``,
    ``03_design_space_sweep`` or ``03_design_space_sweep.ipynb``."""
    path = Path(name)
    if path.is_file():
        return path.resolve()
    if path.parent != Path("."):
        raise ValueError(f"notebook not found: {name}")
    try:
        folder = default_notebooks_dir()
        numbered = find_notebooks(folder)
    except ValueError:
        raise ValueError(f"notebook not found: {name}") from None
    stem = path.name[:-len(".ipynb")] if path.name.endswith(".ipynb") else path.name
    hits = [p for p in numbered if p.stem == stem or p.stem.split("_", 1)[0] == stem]
    if len(hits) != 1:
        known = ", ".join(p.stem for p in numbered)
        raise ValueError(f"notebook not found: {name} (neither a file nor a notebook of {folder}: {known})")
    return hits[0].resolve()


def resolve_notebooks(notebooks=None) -> list[Path]:
    """The notebooks to run: the named ones, or the whole workbook.

    Parameters
    ----------
    notebooks : list of path-like or str, optional
        Paths, or names in the workbook's folder: ``03``, ``03_design_space_sweep`` or
        ``03_design_space_sweep.ipynb``; default all numbered notebooks (:func:`default_notebooks_dir`).

    Returns
    -------
    list of pathlib.Path
        Absolute paths of the named notebooks, in the order given (file paths, no unit).

    Raises
    ------
    ValueError
        A notebook that is neither a file nor a notebook of the workbook's folder (those are listed).
    """
    if not notebooks:
        return find_notebooks(default_notebooks_dir())
    return [_resolve_one(p) for p in notebooks]


def workbook_notebooks(paths) -> list[Path]:
    """The selected notebooks, then the other numbered notebooks of their folders.

    The settings of a params file are written for the whole workbook, so they are checked against
    these.

    Parameters
    ----------
    paths : list of pathlib.Path
        The selected notebooks.

    Returns
    -------
    list of pathlib.Path
        ``paths``, then every numbered notebook of their folders not among them (file paths, no unit).
    """
    out = list(paths)
    seen = {p.resolve() for p in paths}
    for folder in dict.fromkeys(p.parent for p in paths):
        try:
            siblings = find_notebooks(folder)
        except ValueError:          # selected notebooks in a folder without numbered ones
            siblings = []
        for q in siblings:
            if q.resolve() not in seen:
                seen.add(q.resolve())
                out.append(q)
    return out
