"""Sub-commands of the ``rabc`` command line, one module each (see :mod:`rabc.cli`)."""
