"""Logging of the apps: one line per record on stderr, INFO by default, DEBUG with an app's
``--verbose`` (:func:`vhdrake.core.cli.add_standard_arguments`). Library modules log through
``logging.getLogger(__name__)`` and set up nothing themselves."""

from __future__ import annotations

import copy
import logging
import sys
from pathlib import Path

__all__ = ["APP_LOGGERS", "LOG_DATE_FORMAT", "LOG_FORMAT", "configure_logging"]

LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"  # one line per record
LOG_DATE_FORMAT = "%H:%M:%S"
APP_LOGGERS = ("vhdrake", "__main__")  # the package's modules and the running app


class _StderrHandler(logging.StreamHandler):
    """Writes to the current ``sys.stderr`` (not the one at creation: tests swap it)."""

    vhdrake = True  # marks the handler configure_logging added

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value):
        pass


class _AppFormatter(logging.Formatter):
    """Names the running app (``bench_gpis``) instead of ``__main__``."""

    def format(self, record):
        if record.name == "__main__":
            record = copy.copy(record)
            record.name = Path(sys.argv[0]).stem or "app"
        return super().format(record)


def configure_logging(verbose: bool = False) -> None:
    """Log records of ``vhdrake.*`` and the app (``logging.getLogger(__name__)``) to stderr,
    one line each (time, level, logger, message): INFO and above, DEBUG too with ``verbose``.
    Other libraries stay at WARNING. Idempotent (one handler, however often called); records
    logged inside Ray actors go to the actor's own output, not through this handler."""
    root = logging.getLogger()
    if not any(getattr(h, "vhdrake", False) for h in root.handlers):
        handler = _StderrHandler()
        handler.setFormatter(_AppFormatter(LOG_FORMAT, LOG_DATE_FORMAT))
        root.addHandler(handler)
    for name in APP_LOGGERS:
        logging.getLogger(name).setLevel(logging.DEBUG if verbose else logging.INFO)
