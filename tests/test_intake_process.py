"""The controller's intake process restarts: at once after a stable run, ever later when
it keeps exiting (nodes.intake_process).

The intake here is a module that exits at once (``json.tool`` refuses the intake's
arguments), on a clock the test moves; what the controller would see is ``lost()``
and the log.
"""

from __future__ import annotations

from rbfntsm_controller.nodes.intake_process import (
    RESTART_DELAY_MAX_S,
    STABLE_RUN_S,
    IntakeProcess,
)

from ros_processes import wait_for


class Log:
    def __init__(self) -> None:
        self.errors: list[str] = []

    def error(self, line: str) -> None:
        self.errors.append(line)


def test_an_intake_that_keeps_exiting_is_restarted_ever_later_then_at_once_again():
    now = [100.0]
    log = Log()
    intake = IntakeProcess({}, logger=log, module="json.tool",  # type: ignore[arg-type]
                           clock=lambda: now[0])
    try:
        delays = []
        for _ in range(7):
            wait_for(lambda: not intake.up, 10.0, message="the intake's exit")
            now[0] += 0.5  # it exited 0.5 s after its start
            assert not intake.lost()
            delays.append(intake.restart_delay)
            now[0] += intake.restart_delay - 0.25
            assert not intake.lost()
            now[0] += 0.25
            assert intake.lost()
        assert delays == [1.0, 2.0, 4.0, 8.0, 16.0, RESTART_DELAY_MAX_S, RESTART_DELAY_MAX_S]
        assert intake.restarts == 7
        assert "7 times in a row: the next start in 30 s" in log.errors[-2]
        # one that ran STABLE_RUN_S is restarted at once, and the delays start over
        wait_for(lambda: not intake.up, 10.0, message="the intake's exit")
        now[0] += STABLE_RUN_S
        assert intake.lost()
        assert intake.restart_delay == 0.0 and intake.restarts == 8
    finally:
        intake.stop()
    assert not intake.up
