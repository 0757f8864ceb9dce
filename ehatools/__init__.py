"""ehatools: identification and PID tuning of an electro-hydraulic actuator.

The support package of the ehatools workbook (``notebooks/``).  See the
README for the public API.
"""

__version__ = "0.1.0"
