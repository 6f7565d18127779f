"""
The node's lifecycle state as it reports it, and why a transition failed (ROS-free).

A transition fails one of two ways. A configure (or activate) refused by the parameters
FAILS: :meth:`TransitionRecord.failed` keeps the ConfigError, and the node stays where it was.
A transition that raises returns ERROR with the exception kept (:meth:`TransitionRecord.raised`;
rclpy would turn it into ERROR too, but drop it): rcl then runs on_error, which drops the inputs
and the pipeline, and :meth:`TransitionRecord.recovered` (or :meth:`TransitionRecord.lost` if
even that raised) says so. The node's state, rcl's and /diagnostics (ERROR: the transition, the
exception, the state) then agree.
"""
from __future__ import annotations

from collections.abc import Callable
import os
import traceback

from ..config import ConfigError

#: where a log line goes: (text) -> None
Log = Callable[[str], None]


class TransitionRecord:
    """The state the node reports, and why its last transition failed ('' if it did not)."""

    def __init__(self) -> None:
        #: unconfigured, inactive, active or finalized
        self.state = 'unconfigured'
        #: why the last configure (or activate) failed; None after one succeeded
        self.config_error: ConfigError | None = None
        #: "<transition> failed: <reason>" for /diagnostics, '' when the last one succeeded
        self.failure = ''
        self._raised = ''  # why the transition that raised failed, for on_error

    def succeeded(self, state: str) -> None:
        """Record a transition to ``state`` that succeeded: no failure to report."""
        self.state = state
        self.config_error, self.failure = None, ''

    def failed(self, transition: str, err: ConfigError, error: Log) -> None:
        """Record ``transition`` refused (FAILURE): the reason kept and logged."""
        self.config_error = err
        self.failure = f'{transition} failed: {err}'
        error(self.failure)

    def raised(self, transition: str, err: Exception, error: Log) -> None:
        """Record why ``transition`` threw (ERROR), for on_error; logged with where it threw."""
        frame = traceback.extract_tb(err.__traceback__)[-1] if err.__traceback__ else None
        where = f' (at {os.path.basename(frame.filename)}:{frame.lineno})' if frame else ''
        self._raised = f"{transition} failed: {type(err).__name__}: {' '.join(str(err).split())}"
        error(self._raised + where)

    def _reason(self, label: str) -> str:
        reason = self._raised or f'a transition from {label} raised'
        self._raised = ''
        return reason

    def recovered(self, label: str, error: Log) -> None:
        """Record on_error's drop of what was built: unconfigured, the reason kept."""
        self.state = 'unconfigured'
        self.failure = (f'{self._reason(label)}; on_error: pipeline dropped '
                        '(configure to start again)')
        error(f'{self.failure}; state unconfigured (was {label})')

    def lost(self, label: str, err: Exception, error: Log) -> None:
        """Record on_error's teardown raising too: rcl finalizes the node."""
        self.state = 'finalized'
        self.failure = (f'{self._reason(label)}; on_error: teardown failed '
                        f'({type(err).__name__}: {err})')
        error(f'{self.failure}: finalized')
