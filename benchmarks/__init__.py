"""rabc's benchmark: speed against SciPy and python-control, order scaling and memory.

Run ``python -m benchmarks`` (or ``python benchmarks/run.py``) from the repository root; see
:mod:`benchmarks.run`. Not part of the test suite.
"""
