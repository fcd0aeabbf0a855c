"""The FMU's log messages: routed to Python logging per participant, the last ones kept for errors.

FMI 2.0 loggers are variadic, so fmpy formats messages in a native proxy that forwards to one
process-wide Python function (the last one registered): cosim registers a single dispatcher and
routes each message by the instance name the FMU passes with it (the participant name). FMI 3.0
loggers take a formatted message and a per-instance environment.
"""

from __future__ import annotations

import logging
from collections import deque

from cosim.master.calls import callback

log = logging.getLogger("cosim.participants.fmu")

_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


def status_name(fmi_version: int, status: int) -> str:
    """``fmi2Error`` style name of an FMI status code."""
    label = _STATUS[status] if 0 <= status < len(_STATUS) else f"<illegal status {status}>"
    return f"fmi{fmi_version}{label}"


ERROR_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")

# FMI 2 loggers are variadic, so fmpy formats messages in a native proxy that forwards to ONE
# process-wide Python function (the last one registered). cosim registers a single dispatcher
# and routes each message by the instance name the FMU passes with it (the participant name).
FMI2_COLLECTORS: dict[str, LogCollector] = {}
_FMI2_LOGGER = None


@callback
def _fmi2_dispatch(env, instance, status, category, message) -> None:
    name = (instance or b"").decode("utf-8", "replace")
    collector = FMI2_COLLECTORS.get(name)
    if collector is not None:
        collector(status, category, message)
    else:
        log.getChild(name or "unknown").debug("%s", (message or b"").decode("utf-8", "replace"))


def fmi2_logger():
    global _FMI2_LOGGER
    if _FMI2_LOGGER is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _FMI2_LOGGER = fmi2CallbackLoggerTYPE(_fmi2_dispatch)
    return _FMI2_LOGGER


class LogCollector:
    """Receives the FMU's log messages: forwards them to Python logging and keeps the last ones."""

    def __init__(self, name: str):
        self.name = name
        self.recent: deque[tuple[int, str, str]] = deque(maxlen=20)
        self.error_count = 0  # messages with status Error or Fatal so far
        self.logger = log.getChild(name)

    @callback  # called from inside the FMU's calls: the run guard raises nothing here
    def __call__(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = (message or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        self.recent.append((status, cat, text))
        if status >= 3:
            self.error_count += 1
        # Errors travel with the FMICallError that follows them; log them below the default level.
        level = logging.INFO if status >= 2 else logging.WARNING if status == 1 else logging.DEBUG
        self.logger.log(level, "[%s] %s", cat, text)

    def errors(self) -> str:
        texts = [text for status, _, text in self.recent if status >= 2]
        return "; ".join(texts[-3:])
