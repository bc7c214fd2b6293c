"""The command line's messages through the standard ``logging`` module.

Results (tables, explanations, the status list) go to stdout by ``print``; what a command
says about its work (files written, counts, warnings) goes through the logger ``soilbin`` to
stderr, at the chosen level, beside the progress bars; ``--log-file`` gets the same messages,
and INFO ones even under ``-q``. ``-q`` keeps warnings and errors only and turns the progress
bars off (:attr:`~..campaign.progress.Progress.disable`); ``-v`` adds the debug messages
(each run's id and file); ``--log-level`` sets the level by name. Each run's own log file
(``<run>.log``) is kept as before.
"""
import logging
import sys

from ..campaign.progress import Progress

LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
log = logging.getLogger("soilbin")


def configure(verbose=0, quiet=False, level=None, log_file=None):
    """Set the logger ``soilbin`` up for one command (replacing an earlier set-up)."""
    if level is None:
        level = "WARNING" if quiet else "DEBUG" if verbose else "INFO"
    for handler in list(log.handlers):
        log.removeHandler(handler)
        handler.close()
    console = logging.getLevelName(level)
    err = logging.StreamHandler(sys.stderr)
    err.setLevel(console)
    err.setFormatter(logging.Formatter("%(message)s"))
    log.addHandler(err)
    if log_file is not None:
        file = logging.FileHandler(log_file)
        file.setLevel(min(console, logging.INFO))
        file.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        log.addHandler(file)
    log.setLevel(min(console, logging.INFO) if log_file is not None else console)
    Progress.disable = bool(quiet)
