"""The run description both readers produce (:mod:`cosim.description.run`)."""

from cosim.description.run import (
    FORMATS,
    NAME_PATTERN,
    PROFILE_KINDS,
    ConnectionSpec,
    ParticipantSpec,
    RunSpec,
    SignalSpec,
    TimeSpec,
)

__all__ = ["FORMATS", "NAME_PATTERN", "PROFILE_KINDS", "ConnectionSpec", "ParticipantSpec", "RunSpec",
           "SignalSpec", "TimeSpec"]
