"""The command line's messages through the standard ``logging`` module.

Results (tables, explanations, the status list) go to stdout by ``print``; what a command
says about its work (files written, counts, warnings) goes through the logger ``soilbin``:
INFO and DEBUG to stdout, WARNING and above to stderr, at the chosen level; ``--log-file``
gets the same messages, and INFO ones even under ``-q``. ``-q`` keeps warnings and errors
only and turns the progress bars off (tqdm's ``TQDM_DISABLE``, inherited by worker
processes); ``-v`` adds the debug messages (a resumed checkpoint, say); ``--log-level`` sets
the level by name. Each run's own log file (``<run>.log``) is kept as before.
"""
import logging
import os
import sys

LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
log = logging.getLogger("soilbin")


class _Below(logging.Filter):
    def __init__(self, level):
        super().__init__()
        self.level = level

    def filter(self, record):
        return record.levelno < self.level


def configure(verbose=0, quiet=False, level=None, log_file=None):
    """Set the logger ``soilbin`` up for one command (replacing an earlier set-up)."""
    if level is None:
        level = "WARNING" if quiet else "DEBUG" if verbose else "INFO"
    for handler in list(log.handlers):
        log.removeHandler(handler)
        handler.close()
    console = logging.getLevelName(level)
    out = logging.StreamHandler(sys.stdout)
    out.setLevel(console)
    out.addFilter(_Below(logging.WARNING))
    err = logging.StreamHandler(sys.stderr)
    err.setLevel(max(console, logging.WARNING))
    for handler in (out, err):
        handler.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(handler)
    if log_file is not None:
        file = logging.FileHandler(log_file)
        file.setLevel(min(console, logging.INFO))
        file.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        log.addHandler(file)
    log.setLevel(min(console, logging.INFO) if log_file is not None else console)
    if quiet:
        os.environ["TQDM_DISABLE"] = "1"
    else:
        os.environ.pop("TQDM_DISABLE", None)
