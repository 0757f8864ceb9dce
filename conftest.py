"""pytest configuration shared by the tests, the doctests and the notebooks (nbval).

The notebooks' kernels inherit this process's environment: ``EHATOOLS_PROGRESS=0`` keeps
progress bars out of their outputs (:mod:`ehatools.progress`).
"""

import os

os.environ.setdefault("EHATOOLS_PROGRESS", "0")
