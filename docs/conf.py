"""Sphinx configuration of the ehatools documentation site.

Build offline, warnings as errors: ``sphinx-build -W --keep-going -n docs build/docs``.

- The API reference (``api/``) is generated before every build from the package's ``__all__``
  lists by ``docs/apigen.py``; it is not committed.
- The notebooks are rendered from their committed outputs (myst-nb, never executed): they are copied
  from ``notebooks/`` into ``docs/notebooks/`` (not committed) before every build.
- No intersphinx (it fetches inventories from the network). External types in signatures and
  docstrings are listed once, in ``nitpick_ignore_regex``, so that ``-n`` reports every broken
  reference inside the package.
- MathJax 2.7 is served from the copy of the ``jupyter-server-mathjax`` package, installed into the
  site by :func:`ehatools.notebook.render.install_mathjax`, as the workbook's HTML does.
"""

from __future__ import annotations

import importlib
import inspect
import re
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
REPO = DOCS.parent
sys.path.insert(0, str(REPO))          # this clone's ehatools, not an installed copy
sys.path.insert(0, str(DOCS))

import apigen                          # noqa: E402
import quoted                          # noqa: E402
import ehatools                        # noqa: E402
from ehatools.notebook.render import MATHJAX_CONFIG, MATHJAX_FOLDER, install_mathjax   # noqa: E402

project = "ehatools"
author = "the ehatools developers"
copyright = "the ehatools developers, BSD-3-Clause"
release = version = ehatools.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]

# -- sources -------------------------------------------------------------------------------------------
apigen.write(DOCS / "api")
quoted.write_fragments(DOCS / "_quoted")
NOTEBOOK_COPIES = DOCS / "notebooks"


def _copy_notebooks():
    """The committed notebooks, copied beside the pages (a copy whose bytes are unchanged is kept)."""
    NOTEBOOK_COPIES.mkdir(exist_ok=True)
    wanted = sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    for old in NOTEBOOK_COPIES.glob("*.ipynb"):
        if old.name not in {nb.name for nb in wanted}:
            old.unlink()
    for nb in wanted:
        copy = NOTEBOOK_COPIES / nb.name
        if not copy.is_file() or copy.read_bytes() != nb.read_bytes():
            shutil.copyfile(nb, copy)


_copy_notebooks()

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["apigen.py", "quoted.py", "_quoted", "README*", "**/.ipynb_checkpoints"]
templates_path = []

# -- myst / myst-nb --------------------------------------------------------------------------------------
nb_execution_mode = "off"                       # the committed outputs, as they are
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "substitution"]
myst_heading_anchors = 3
myst_substitutions = quoted.substitutions()     # numbers quoted in the guide, read from committed files
nb_output_stderr = "show"
# The notebooks' slider panels are live widgets, saved without their state: the site loads no widget
# JavaScript from a CDN (it is built and read offline) and shows their text form; the figures that
# follow them are the panels' headless runs.
nb_ipywidgets_js = {}
nb_mime_priority_overrides = [("html", "application/vnd.jupyter.widget-view+json", None)]

# -- autodoc / numpydoc ------------------------------------------------------------------------------------
autodoc_typehints = "signature"
autodoc_member_order = "bysource"
autodoc_default_options = {"exclude-members": "__init__, __new__"}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- references -----------------------------------------------------------------------------------------
nitpicky = True
# Types from other packages (no intersphinx offline) and the standard library; the package's own
# private names, which are not documented on purpose. Every other unresolved reference is an error.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|pandas|pd|control|ct|scipy|matplotlib|mpl|plt|numba|tqdm|ipywidgets|nbformat"
               r"|nbclient|concurrent|pathlib|os|typing|collections|dataclasses|enum|abc|types|json"
               r"|threading|asyncio|warnings|numpy\.typing|npt)(\..*)?"),
    (r"py:.*", r"(Path|PathLike|ArrayLike|NDArray|Callable|Iterable|Iterator|Mapping|Sequence|Any|Self"
               r"|Executor|Future|Literal|Optional|Union|TextIO|IO|Figure|Axes|DataFrame|Series)"),
    (r"py:.*", r"(int|float|str|bool|bytes|dict|list|tuple|set|frozenset|object|type|complex|None"
               r"|Exception|ValueError|RuntimeError|UserWarning|Warning|slice|range|callable)"),
    (r"py:.*", r"ehatools(\.\w+)*\._\w+.*"),
]

# -- HTML -----------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"ehatools {release}"
html_static_path = []
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "collapse_navigation": True,
    "navigation_depth": 2,
    "icon_links": [],
}
html_show_sourcelink = False
html_context = {"default_mode": "light"}   # a page from disk has no stored theme mode
# No left-hand navigation: every page is one level below the root, so the theme's section navigation
# would be empty, and with a page per public name rendering the site's toctree beside each would take
# most of the build's time; the header bar and the "on this page" column navigate.
html_sidebars = {"**": []}
html_last_updated_fmt = None
# MathJax 2.7 from the site's own copy (relative to _static/), configured as the workbook's pages are
mathjax_path = f"{MATHJAX_FOLDER}/MathJax.js?config={MATHJAX_CONFIG}"
# MyST marks the pages' sections tex2jax_ignore and its math "math"; MathJax 2 (not the 3 that MyST
# configures by default) is told the same: typeset the math elements, nothing else.
myst_update_mathjax = False
mathjax2_config = {"tex2jax": {"inlineMath": [["\\(", "\\)"]], "displayMath": [["\\[", "\\]"]],
                               "processEscapes": True, "processEnvironments": True,
                               "ignoreClass": "tex2jax_ignore|mathjax_ignore",
                               "processClass": "tex2jax_process|mathjax_process|math|output_area"}}


def _install_mathjax(app, exception):
    if exception is None and app.builder.format == "html":
        if install_mathjax(Path(app.outdir) / "_static") is None:
            raise RuntimeError("jupyter-server-mathjax is not installed: the site's equations would need "
                               "internet (pip install -e \".[docs]\")")


def _plain_bars(app, what, name, obj, options, lines):
    """``|x|`` in a docstring written for ``help()`` is an absolute value, not a substitution reference
    (:func:`apigen.plain_bars`)."""
    lines[:] = [apigen.plain_bars(line) for line in lines]


class _Field:
    """A dataclass field or annotated attribute, which has no class attribute to look up."""

    def __init__(self, owner):
        self.owner = owner


def _lookup(path):
    """The object at dotted ``path`` (a module, then attributes), or raise LookupError."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            if isinstance(obj, _Field):
                raise LookupError(path)
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
            elif inspect.isclass(obj) and attr in getattr(obj, "__annotations__", {}):
                obj = _Field(obj)
            else:
                raise LookupError(path)
        return obj
    raise LookupError(path)


def _package_reference(app, env, node, contnode):
    """Resolve the package's own shorthand in docstrings to the documented entry.

    The target is looked up as an object: relative to the current module, then to ``ehatools``
    (whose lazy top-level names are aliases). It links to the documented entry that is that very
    object (a name that several modules list: the current module's). A name that exists but has no
    entry of its own (a dataclass field in a numpydoc Attributes section, a module constant outside
    ``__all__``) links to its class's or module's entry. A name that does not exist stays
    unresolved, and ``-n`` reports it.
    """
    if node.get("refdomain") != "py":
        return None
    from sphinx.util.nodes import make_refnode

    objects = env.get_domain("py").objects
    here = node.get("py:module") or ""
    target = node["reftarget"].lstrip("~.")
    cls = node.get("py:class")
    bases = [target] if target.startswith("ehatools.") else (
        ([f"{here}.{cls}.{target}"] if cls else []) + [f"{here}.{target}", f"ehatools.{target}"])
    for path in bases:
        try:
            obj = _lookup(path)
        except LookupError:
            continue
        while True:
            if isinstance(obj, _Field):
                obj = obj.owner
                path = path.rpartition(".")[0]
                continue
            last = path.rpartition(".")[2]
            hits = [n for n in objects if n.startswith("ehatools.") and (n == path or n.endswith(f".{last}"))]
            same = []
            for n in hits:
                try:
                    if _lookup(n) is obj:
                        same.append(n)
                except LookupError:
                    pass
            if same:
                name = path if path in same else ([n for n in same if n.startswith(f"{here}.")] or same)[0]
                entry = objects[name]
                return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name)
            owner = path.rpartition(".")[0]
            if owner in ("", "ehatools"):
                return None
            path, obj = owner, _lookup(owner)
    return None


def setup(app):
    app.connect("build-finished", _install_mathjax)
    app.connect("autodoc-process-docstring", _plain_bars, priority=100)   # before numpydoc's
    app.connect("missing-reference", _package_reference)
