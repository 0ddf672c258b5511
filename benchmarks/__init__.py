"""rabc's benchmarks, grouped by the question each answers: ``speed`` (against SciPy and
python-control), ``scaling`` (the order), ``export`` (the C step, the FMU), ``campaigns``,
``robustness`` (bad input), ``designs`` (adaptation, CF-RABC).

Run ``python -m benchmarks`` (or ``python benchmarks/run.py``) from the repository root; see
:mod:`benchmarks.run`. Not part of the test suite; ``python -m benchmarks --quick`` is its
smoke run in CI. Nothing here imports from ``tests/``.
"""
