"""Exit statuses of the ``rabc`` commands.

=====  ========================================================================================
0      Every run integrated to its horizon and every check that applies held (the gain
       condition (53), the certificate of Theorem 1). ``rabc campaign``: at least one run
       succeeded (failed runs are results of a robustness study, counted in its summary).
1      A run stopped early or a check did not hold; every output was still written.
       ``rabc campaign``: no run succeeded. ``rabc export-fmu``: the compiler did not build
       the FMU's library (nothing was written). An internal error of rabc (a bug): one line
       names the file that holds the traceback.
2      Bad input (a file, an option, a value): nothing was run and nothing was written.
130    Interrupted (Ctrl-C); a campaign keeps every finished run and resumes.
=====  ========================================================================================

A claim of the paper that ``rabc reproduce`` finds not reproduced is a finding of the study,
reported in ``report.md`` and on the terminal; it does not change the exit status.
"""

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
