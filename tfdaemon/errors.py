"""The one small exception hierarchy of tfdaemon.

Every error a user can cause (bad config, bad DBC, unreadable log, missing
interface) is a :class:`TfdError` with a message that says what to fix. The CLI
prints it on one line and exits non-zero, never with a traceback.
"""

from __future__ import annotations


class TfdError(Exception):
    """Base class of every error tfdaemon reports to a user."""

    exit_code = 1


class ConfigError(TfdError):
    """The configuration is invalid. ``problems`` lists every problem found."""

    exit_code = 2

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class DesignError(TfdError):
    """Gains satisfying Theorem 1 could not be found; the message says why."""

    exit_code = 3


class LogFormatError(TfdError):
    """A log file could not be read; the message names the file and line."""

    exit_code = 4


class BusError(TfdError):
    """The CAN bus could not be opened or used."""

    exit_code = 5


class StateInUseError(TfdError):
    """Another tfdaemon process holds the state directory (its lock)."""

    exit_code = 6
