"""Exception types, one per pipeline phase (ASE-style).

Library code raises these; only :mod:`cotcal.cli` turns them into exit codes.
"""

from __future__ import annotations


class CotcalError(Exception):
    """Base of every error cotcal raises on purpose."""

    exit_code = 1


class ConfigError(CotcalError):
    """Bad input found before anything runs: case file, CLI option, CSV table."""

    exit_code = 2


class MissingExecutable(ConfigError):
    """The LIGGGHTS executable (or another external tool) is missing or unusable."""

    exit_code = 3


class RenderError(ConfigError):
    """A template could not be rendered (missing variable, bad template)."""


class SimulationFailed(CotcalError):
    """LIGGGHTS exited non-zero, timed out, or its log lacks the completion marker."""

    exit_code = 4

    def __init__(self, message: str, *, run_dir=None, returncode=None, log_tail: str = ""):
        super().__init__(message)
        self.run_dir = run_dir
        self.returncode = returncode
        self.log_tail = log_tail


class ParseError(CotcalError):
    """An output file does not have the format the parser relies on."""

    exit_code = 5


class MeasurementError(CotcalError):
    """A response is undefined for this run (e.g. the particle never bounced)."""

    exit_code = 5


class StatsError(CotcalError):
    """A fit or inversion is impossible with the data given (too few runs, singular design)."""

    exit_code = 2


class CampaignLocked(CotcalError):
    """Another cotcal process holds the campaign directory."""

    exit_code = 6
