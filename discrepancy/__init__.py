"""Measured-data workflow: show what the simulation gets wrong, name the cause, extend the model.

``discrepancy.cli.main(["diagnose", "DATA.csv", "--out", "DIR", ...])`` is the entry point.
"""


class DataError(ValueError):
    """A measured log, a parameter file or a command-line option is unusable; the message
    names the file, column and row at fault.  The CLI prints it without a traceback."""
