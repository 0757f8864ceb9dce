"""``python -m ehatools.workbook``: the headless workbook runner's command line.

The runner is :mod:`ehatools.notebook` (its command line :func:`ehatools.notebook.cli.main`, also
the ``ehatools-workbook`` command); this module only gives it the short ``-m`` name the README,
the guides and the params files in ``examples/`` use.
"""

import sys

from .notebook.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
