"""The workbook's HTML pages: rendered with their equations offline, and the index that links them.

Each executed notebook becomes a page of nbconvert's lab template with its figures embedded
(:func:`render_html`).  The pages draw their equations offline: MathJax is copied beside them
(``mathjax/``, from the ``jupyter-server-mathjax`` package, :func:`install_mathjax`) instead of
being loaded from a CDN.  :func:`write_index` writes the ``index.html`` that links them.
"""

from __future__ import annotations

import threading
from pathlib import Path

__all__ = ["MATHJAX_FOLDER", "MATHJAX_CONFIG", "mathjax_source", "install_mathjax", "render_html", "write_index"]

MATHJAX_FOLDER = "mathjax"                              # beside the HTML pages
MATHJAX_CONFIG = "TeX-AMS-MML_HTMLorMML-full,Safe,local/ehatools"   # the shipped copy's configuration + ours
# The copy ships the STIX-Web web fonts only (as classic Jupyter configured it); MathJax's default TeX fonts
# would be fetched from files it does not have, and every formula with such a glyph would be a processing error.
_MATHJAX_LOCAL = """MathJax.Hub.Config({"HTML-CSS": {availableFonts: [], preferredFont: null, webFont: "STIX-Web",
                                  imageFont: null}});
MathJax.Ajax.loadComplete("[MathJax]/config/local/ehatools.js");
"""
_MATHJAX_LOCK = threading.Lock()                        # two notebooks render into one folder at once


def mathjax_source() -> Path | None:
    """The MathJax 2.7 copy that the ``jupyter-server-mathjax`` package ships, if it is installed.

    Returns
    -------
    pathlib.Path or None
        Its folder (holding ``MathJax.js``), or None without that package.
    """
    import importlib.util

    spec = importlib.util.find_spec("jupyter_server_mathjax")
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = Path(list(spec.submodule_search_locations)[0]) / "static"
    return folder if (folder / "MathJax.js").is_file() else None


def install_mathjax(out_dir: Path | str) -> str | None:
    """Copy MathJax beside the HTML pages in ``out_dir``, so their equations render offline.

    The copy (``out_dir/mathjax/``, about 10 MB) is made once and replaced if it is not the
    installed version; a small configuration of ours (``config/local/ehatools.js``) makes it use
    the web fonts it ships (STIX-Web).

    Parameters
    ----------
    out_dir : path-like
        The folder of the HTML pages (created if needed).

    Returns
    -------
    str or None
        The URL of ``MathJax.js`` relative to the pages, with its configuration; None (and a
        warning) if ``jupyter-server-mathjax`` is not installed: the pages then load MathJax from
        nbconvert's default CDN and show raw LaTeX without internet.
    """
    import filecmp
    import shutil
    import warnings

    source = mathjax_source()
    if source is None:
        warnings.warn("jupyter-server-mathjax is not installed: the HTML pages load MathJax from a CDN, so "
                      "their equations need internet (pip install jupyter-server-mathjax)", stacklevel=2)
        return None
    out_dir = Path(out_dir)
    target = out_dir / MATHJAX_FOLDER
    with _MATHJAX_LOCK:
        if not (target / "MathJax.js").is_file() or not filecmp.cmp(source / "MathJax.js", target / "MathJax.js",
                                                                      shallow=False):
            shutil.rmtree(target, ignore_errors=True)
            out_dir.mkdir(parents=True, exist_ok=True)
            shutil.copytree(source, target)
        local = target / "config" / "local" / "ehatools.js"
        if not local.is_file() or local.read_text(encoding="utf-8") != _MATHJAX_LOCAL:
            local.parent.mkdir(parents=True, exist_ok=True)
            local.write_text(_MATHJAX_LOCAL, encoding="utf-8")
    return f"{MATHJAX_FOLDER}/MathJax.js?config={MATHJAX_CONFIG}"


def render_html(nb, html: Path | str) -> Path:
    """Render an (executed) notebook to an HTML page whose equations render offline.

    The page is nbconvert's lab template with the figures embedded; MathJax is loaded from the
    copy :func:`install_mathjax` puts beside it, not from a CDN.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The notebook.
    html : path-like
        The page to write.

    Returns
    -------
    pathlib.Path
        ``html``.
    """
    from nbconvert import HTMLExporter

    html = Path(html)
    url = install_mathjax(html.parent)
    exporter = HTMLExporter() if url is None else HTMLExporter(mathjax_url=url)
    body, _ = exporter.from_notebook_node(nb)
    html.write_text(body, encoding="utf-8")
    return html


def write_index(out_dir: Path, runs) -> Path:
    """Write the ``index.html`` that links the rendered pages, with each notebook's run time.

    Parameters
    ----------
    out_dir : pathlib.Path
        The folder of the pages.
    runs : list of ehatools.notebook.kernels.NotebookRun
        The runs, in the order they are listed.

    Returns
    -------
    pathlib.Path
        ``out_dir/index.html``.
    """
    rows = "\n".join(
        f'<li><a href="{r.html.name}">{r.source.stem}</a> ({r.seconds:.1f} s)</li>' for r in runs)
    index = out_dir / "index.html"
    index.write_text(f"<!doctype html><title>ehatools workbook</title><h1>ehatools workbook</h1>\n"
                     f"<ol>\n{rows}\n</ol>\n", encoding="utf-8")
    return index
