"""The paper's comparative study (§IV): its two examples, the runs, the claims and the report.

``example1`` and ``example2`` build the paper's loops from the shipped scenario files;
:func:`reproduce` runs them, certifies each run, and writes the figures, ``metrics.csv`` and
``report.md``.
"""

from . import example1, example2

__all__ = ["EXAMPLES", "example1", "example2"]

EXAMPLES = {1: example1, 2: example2}
