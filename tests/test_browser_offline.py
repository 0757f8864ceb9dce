"""The rendered workbook in a real browser, offline: figures load and no equation is left as raw LaTeX.

Run with ``pytest -m browser`` (with ``tests/test_browser.py``, whose requirements and skip it shares:
importing it skips this module too when Playwright, Voila or a Chromium is missing).  It opens the main
job's HTML page of every notebook from disk (``EHATOOLS_WORKBOOK_HTML``: the folder
``python -m ehatools.workbook`` wrote; default: the committed notebooks rendered with the main job's
:func:`ehatools.notebook.render.render_html`) with every request that is not to localhost blocked, and
checks that every figure loads and that no equation is left as raw LaTeX.  Its findings go to
``build/browser/report_offline.json``.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from test_browser import NOTEBOOKS, OUT, Page, browser, report_fixture   # noqa: F401  (browser: the fixture; skips as it does)

from ehatools.notebook.render import render_html

pytestmark = pytest.mark.browser


report = report_fixture("report_offline.json")


def _html_folder():
    given = os.environ.get("EHATOOLS_WORKBOOK_HTML")
    if given:
        return Path(given).resolve(), "the main job's output folder (EHATOOLS_WORKBOOK_HTML)"
    import nbformat

    folder = OUT / "workbook"
    folder.mkdir(parents=True, exist_ok=True)
    for nb in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        shutil.copy(nb, folder / nb.name)
        render_html(nbformat.read(nb, as_version=4), folder / f"{nb.stem}.html")
    return folder, "the committed notebooks rendered with ehatools.notebook.render.render_html"


RAW_TEX = re.compile(r"\$[^$\n]+\$|\\\(.+?\\\)|\\\[.+?\\\]")


def test_rendered_workbook_offline(browser, report):
    """Every notebook's HTML from disk, no network: figures load, no equation left as raw LaTeX."""
    import nbformat

    folder, source = _html_folder()
    pages = [folder / f"{nb.stem}.html" for nb in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))]
    missing = [p.name for p in pages if not p.exists()]
    assert not missing, f"{folder} lacks the pages of {missing}"
    found = {"source": source, "pages": {}}
    p = Page(browser)
    try:
        for html in pages:
            executed = nbformat.read(folder / f"{html.stem}.ipynb", as_version=4)
            n_png = sum("image/png" in o.get("data", {}) for c in executed.cells if c.cell_type == "code"
                        for o in c.outputs)
            n_tex = sum(bool(re.search(r"\$|\\\(", c.source)) for c in executed.cells if c.cell_type == "markdown")
            p.page.goto(html.as_uri(), wait_until="load", timeout=30_000)
            p.page.wait_for_function("() => window.MathJax && MathJax.isReady", timeout=30_000)
            p.page.evaluate("() => new Promise(done => MathJax.Hub.Queue(done))")   # after the queued typeset
            got = p.page.evaluate("""() => {
                const imgs = [...document.querySelectorAll('.jp-OutputArea-output img')];
                const md = [...document.querySelectorAll('.jp-MarkdownOutput')].map(e => e.innerText);
                return {imgs: imgs.length, loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
                        text: md.join('\\n'), math: document.querySelectorAll('.MathJax, .MathJax_Display').length,
                        errors: document.querySelectorAll('.MathJax_Error, merror, .merror').length};
            }""")
            raw = RAW_TEX.findall(got["text"])
            found["pages"][html.name] = {"figures": got["imgs"], "loaded": got["loaded"], "png outputs": n_png,
                                         "math": got["math"], "raw": raw[:5]}
            assert got["imgs"] == n_png and got["loaded"] == n_png, (html.name, got["imgs"], got["loaded"], n_png)
            assert not raw, f"{html.name}: equations left as raw LaTeX: {raw[:5]}"
            assert got["errors"] == 0, f"{html.name}: {got['errors']} MathJax errors"
            assert (got["math"] > 0) == (n_tex > 0), (html.name, got["math"], n_tex)
        found["blocked"] = sorted(set(p.blocked))
    finally:
        p.context.close()
        report["rendered workbook"] = found
