"""The control loop's shutdown figures (nodes/control_loop.py StepTimer): the step time,
and how old each joint state was when its callback began, by 50 us bins.
"""

from __future__ import annotations

from rbfntsm_controller.nodes.control_loop import StepTimer


def test_the_state_ages_give_median_p99_and_max_in_the_log_line():
    timer = StepTimer()
    for k in range(100):  # 98 states 0.1 ms old, one 2 ms, one 7.3 ms
        age = {98: 2_000_000, 99: 7_300_000}.get(k, 100_000)
        timer.add(20_000, age)
    assert timer.age_percentile_us(50) == 150.0  # the 100-150 us bin's upper edge
    assert timer.age_percentile_us(99) == 2050.0
    line = timer.summary()
    assert line.startswith("100 control steps, joint state -> command mean 20 us, max 20 us")
    assert line.endswith("state age at the callback median 150 us, p99 2050 us, max 7300 us, "
                         "over 1 ms 2 of 100")


def test_a_state_is_late_from_1_ms_old_on():
    timer = StepTimer()
    for age in (999_999, 1_000_000, 30_000_000):
        timer.add(20_000, age)
    assert timer.summary().endswith("over 1 ms 2 of 3")


def test_without_wall_clock_stamps_no_age_is_claimed():
    timer = StepTimer()
    timer.add(30_000, None)  # sim time
    timer.add(30_000, -5)  # a stamp from the future
    timer.add(30_000, 50_000_000_000)  # 50 s: another clock
    assert timer.age_percentile_us(99) is None
    assert timer.summary() == "3 control steps, joint state -> command mean 30 us, max 30 us"
    assert StepTimer().summary() == "no control steps"
