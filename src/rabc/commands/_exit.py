"""Exit statuses of the ``rabc`` commands.

=====  ========================================================================================
0      Every run integrated to its horizon and every check that applies held (the gain
       condition (53), the certificate of Theorem 1). ``rabc campaign``: at least one run
       succeeded (failed runs are results of a robustness study, counted in its summary).
1      A run stopped early or a check did not hold; every output was still written.
       ``rabc campaign``: no run succeeded. ``rabc export-fmu``: the compiler did not build
       the FMU's library (nothing was written). ``rabc simulate``: its timeout ended it while
       it was still building the controller (nothing was written). An internal error of rabc
       (a bug): one line names the file that holds the traceback.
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

_BUG = "an internal error of rabc (a bug): one line names the file that holds the traceback"


def exit_statuses(ok: str, failed: str | None = None, interrupted: str | None = None) -> str:
    """The exit statuses of one command, for the end of its ``--help`` (one line each).

    >>> print(exit_statuses("the file is valid"))
    exit status:
    0    the file is valid
    1    an internal error of rabc (a bug): one line names the file that holds the traceback
    2    bad input (a file, an option, a value): nothing was run and nothing was written
    130  interrupted (Ctrl-C)
    """
    rows = [(EXIT_OK, ok), (EXIT_CHECK_FAILED, f"{failed}; or {_BUG}" if failed else _BUG),
            (EXIT_BAD_INPUT, "bad input (a file, an option, a value): nothing was run and "
                             "nothing was written"),
            (EXIT_INTERRUPTED, "interrupted (Ctrl-C)" + (f"; {interrupted}" if interrupted
                                                         else ""))]
    return "exit status:\n" + "\n".join(f"{code:<4d} {text}" for code, text in rows)
