"""rbfntsm-replay on recorded runs: golden bags replay exactly, a changed controller fails
with a readable diff, the pairing survives what a live run does, bad input is exit 2.

No middleware: the golden bags (tests/data/golden) were recorded by ``rbfntsm-run``
in lockstep mode; everything here reads or writes bags with rosbags.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from rbfntsm_controller.bags import (
    BagRecorder,
    bag_connections,
    bag_custom_data,
    bag_info,
    jazzy_typestore,
    read_bag,
    read_bag_raw,
)
from rbfntsm_controller.cli import rbfntsm_replay as replay_tool
from rbfntsm_controller.laws import Requirement, law_names, laws_requiring
from rbfntsm_controller.replay import load_recorded_run, recorded, replay_controller

from golden import GOLDEN_BAGS, GOLDEN_DIR, check_golden

TYPES = jazzy_typestore().types
NTSMC = GOLDEN_DIR / "paper_2dof_ntsmc"
COMMANDS = "/effort_controller/commands"
MB = 1_000_000


# -- golden bags ------------------------------------------------------------------------

@pytest.mark.parametrize("bag", GOLDEN_BAGS, ids=lambda path: path.name)
def test_golden_bag_replays_to_zero_deviation(bag):
    replay = check_golden(bag)
    # Exactly zero, not close: the same session code, the same integer-ns stamps and
    # float64 values (CDR carries them losslessly), the same order of operations.
    np.testing.assert_array_equal(replay.deviation.max_abs, 0.0)
    np.testing.assert_array_equal(replay.efforts, replay.recorded)
    run = replay.run
    custom = bag_custom_data(bag)
    assert run.params.law == custom["law"] and run.params.law in bag.name
    assert run.params_source == "topic /rbfntsm_controller/parameters"
    assert replay.paired == len(run.commands) - replay.trailing_zeros > 100
    assert replay.trailing_zeros >= 1  # the zero the controller sends when it stops
    assert not replay.skipped and not run.notes
    if custom["mode"] == "lockstep":
        assert replay.paired == run.state_count and replay.not_seen_live == 0
    else:
        # the plant ran before the controller saw its first state and after it stopped
        # (and the depth-1 queue may have dropped some): those states are not fed
        assert replay.paired + replay.not_seen_live == run.state_count
        assert replay.not_seen_live > 0


@pytest.mark.parametrize("bag", GOLDEN_BAGS[:2], ids=lambda path: path.name)
def test_replay_feeds_the_recorded_bytes_of_each_joint_state(bag):
    """The node reads its joint states raw: so does the replay (the golden bags replay
    to zero through that reader)."""
    run = load_recorded_run(bag)
    states = [item for item in run.inputs if item.kind is recorded.InputKind.STATE]
    assert states and all(isinstance(item.raw, bytes) for item in states)
    assert len(list(read_bag(bag, ["/joint_states"]))) == len(states)
    first = jazzy_typestore().deserialize_cdr(states[0].raw, "sensor_msgs/msg/JointState")
    assert first.header.stamp == states[0].message.header.stamp


def test_golden_bags_cover_every_ros_law_and_the_ur5_and_are_small():
    names = {bag.name for bag in GOLDEN_BAGS}
    # ctc needs the robot model, which the controller node does not have: no ROS run
    assert names == {f"paper_2dof_{law}" for law in law_names()
                     if law not in laws_requiring(Requirement.MODEL)} | {
        "ur5_rbfntsmstw", "paper_2dof_rbfntsmstw_wallclock"}
    for bag in GOLDEN_BAGS:
        info = bag_info(bag)
        assert sum(f.stat().st_size for f in bag.iterdir()) < MB
        assert info.storage == "mcap"
        assert info.custom_data["mode"] == ("wallclock" if "wallclock" in bag.name
                                            else "lockstep")
        assert "golden" in info.custom_data and "plant_params" in info.custom_data


def test_a_changed_gain_fails_the_golden_check_with_a_readable_diff(monkeypatch):
    """What a developer sees when a change alters the controller's output."""
    stored = recorded.controller_params_from_yaml

    def changed(text, what, *args):
        return stored(text, what, *args).with_values({"ntsmc.k_sw": [10.5, 22.0]})

    monkeypatch.setattr(recorded, "controller_params_from_yaml", changed)
    with pytest.raises(AssertionError) as failure:
        check_golden(NTSMC)
    message = str(failure.value)
    assert "golden bag paper_2dof_ntsmc no longer replays to the recorded efforts" in message
    assert "python tests/data/regenerate.py" in message
    # step 0 holds the initial position (S = 0, no switching): they part at step 1
    found = re.search(r"PARTED at step 1, t = 0\.010 s \(stamp 1\.010000000 s\), joint "
                      r"(joint\d): recorded (\S+) N m, computed (\S+) N m", message)
    assert found, message
    joint, recorded_value, computed_value = found.groups()
    commands = [m.message.data for m in read_bag(NTSMC, [COMMANDS])]
    assert float(recorded_value) == commands[1][int(joint[-1]) - 1]
    assert float(computed_value) != float(recorded_value)
    # per-joint max/RMS lines and the table around the parting
    assert re.search(r"joint1\s+[\d.e+-]+\s+[\d.e+-]+\n", message)
    assert re.search(rf"recorded \(N m\)\s+computed \(N m\)\s+deviation\s+\[{joint}\]", message)
    assert re.search(r"->\s+1\s+t = 0\.010 s", message)
    assert re.search(r"\n\s+0\s+t = 0\.000 s \(stamp 1\.000000000 s\)\s+(\S+)\s+\1\s+0\n",
                     message), "step 0 is shown, equal"


# -- the command line -------------------------------------------------------------------

def run_tool(capsys, *argv: str) -> tuple[int, str, str]:
    code = replay_tool.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def write_config(tmp_path: Path, bag: Path, **changes) -> Path:
    params = load_recorded_run(bag).params.with_values(changes)
    path = tmp_path / "controller.yaml"
    path.write_text(params.to_yaml())
    return path


def test_cli_exit_status_and_json(capsys, tmp_path):
    code, out, _ = run_tool(capsys, NTSMC)
    assert code == 0 and "within tolerance (0 N m)" in out and "200 paired" in out
    changed = write_config(tmp_path, NTSMC, **{"ntsmc.k_sw": [10.5, 22.0]})
    code, out, _ = run_tool(capsys, NTSMC, "--config", changed, "--json", "--steps")
    assert code == 1
    document = json.loads(out)
    assert document["params_source"] == f"--config {changed}"
    assert not document["within_tolerance"]
    parting = document["first_parting"]
    assert (parting["step"], parting["stamp_ns"]) == (1, 1_010_000_000)
    assert parting["deviation"] == parting["computed"] - parting["recorded"] != 0
    steps = document["steps"]
    assert len(steps) == document["paired"] == 200
    assert steps[0]["computed"] == steps[0]["recorded"]
    assert steps[1]["computed"] != steps[1]["recorded"]
    # the same run within a tolerance wider than what the gain change makes
    code, out, _ = run_tool(capsys, NTSMC, "--config", changed, "--tolerance",
                            str(max(document["max_abs"]) * 1.01))
    assert code == 0, out


def bag_with(tmp_path: Path, topics: dict[str, str], messages=(), custom=None) -> Path:
    path = tmp_path / "made"
    with BagRecorder(path, custom_data=custom or {}) as bag:
        for topic, msgtype in topics.items():
            bag.add_topic(topic, msgtype)
        for topic, stamp, message in messages:
            bag.write(topic, stamp, message)
    return path


@pytest.mark.parametrize("case, reason", [
    ("missing", "does not exist"),
    ("directory", "not a rosbag2 bag"),
    ("no joint states", "has no /joint_states topic, so no joint states"),
    ("no commands", "has no /effort_controller/commands topic, so no recorded commands"),
    ("no parameters", "stores no controller parameters (no /rbfntsm_controller/parameters "
                      "messages, no 'controller_params' custom data): give them with "
                      "--config FILE"),
    ("bad tolerance", "tolerance must be >= 0, got -1"),
])
def test_cli_bad_input_is_exit_2_with_a_clear_message(capsys, tmp_path, case, reason):
    params = {"controller_params": load_recorded_run(NTSMC).params.to_yaml()}
    states = {"/joint_states": "sensor_msgs/msg/JointState"}
    commands = {COMMANDS: "std_msgs/msg/Float64MultiArray"}
    argv = {
        "missing": lambda: [tmp_path / "nothing"],
        "directory": lambda: [tmp_path],
        "no joint states": lambda: [bag_with(tmp_path, commands, custom=params)],
        "no commands": lambda: [bag_with(tmp_path, states, custom=params)],
        "no parameters": lambda: [bag_with(tmp_path, {**states, **commands})],
        "bad tolerance": lambda: [NTSMC, "--tolerance", "-1"],
    }[case]()
    code, out, err = run_tool(capsys, *argv)
    assert code == 2 and reason in err and out == ""
    assert "Traceback" not in err


# -- pairing: what live runs do that a lockstep run does not -----------------------------

def rewrite(source: Path, target: Path, insert=(), drop: tuple[str, ...] = (),
            delay_from: int | None = None, delay: int = 0, thin: tuple[str, int] | None = None
            ) -> Path:
    """``source`` copied raw into ``target`` without the topics ``drop``, plus ``insert``:
    (topic, stamp, rosbags message); messages stamped from ``delay_from`` on are
    stamped ``delay`` ns later; ``thin`` (topic, k): only every k-th message of topic."""
    extra = sorted(insert, key=lambda item: item[1])
    typestore = jazzy_typestore()
    keep = [topic for topic in bag_connections(source) if topic.topic not in drop]
    with BagRecorder(target, custom_data=bag_custom_data(source)) as bag:
        for topic in keep:
            bag.add_topic(topic.topic, topic.msgtype, qos=topic.offered_qos)
        seen: dict[str, int] = {}
        for message in read_bag_raw(source, [topic.topic for topic in keep]):
            if thin is not None and message.topic == thin[0]:
                seen[message.topic] = count = seen.get(message.topic, 0) + 1
                if (count - 1) % thin[1]:
                    continue
            while extra and extra[0][1] <= message.timestamp_ns:
                topic, stamp, msg = extra.pop(0)
                bag.write_raw(topic, stamp, typestore.serialize_cdr(msg, bag.topics[topic]))
            late = delay_from is not None and message.timestamp_ns >= delay_from
            bag.write_raw(message.topic, message.timestamp_ns + (delay if late else 0),
                          message.data)
    return target


def recorded_states(bag: Path) -> list:
    return list(read_bag(bag, ["/joint_states"]))


def shifted(state, ns: int, dq: float):
    """A copy of a rosbags JointState stamped ``ns`` later, positions moved by ``dq``."""
    Header, Time = TYPES["std_msgs/msg/Header"], TYPES["builtin_interfaces/msg/Time"]
    sec, nanosec = divmod(state.header.stamp.sec * 10**9 + state.header.stamp.nanosec + ns,
                          10**9)
    return type(state)(header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""),
                       name=state.name, position=state.position + dq,
                       velocity=state.velocity, effort=state.effort)


def test_states_the_live_controller_never_saw_or_skipped_do_not_shift_the_pairing(tmp_path):
    states = recorded_states(NTSMC)
    k = 50
    _, at, state = states[k]
    _, next_at, _ = states[k + 1]
    # (1) a state the recorder got but the controller's depth-1 queue dropped: stamped
    # between k and k + 1, never answered (no law state for it)
    dropped = shifted(state, 5_000_000, 0.01)
    # (2) a lockstep plant's republished state (same stamp): skipped, as live
    bag = rewrite(NTSMC, tmp_path / "bag", [("/joint_states", (at + next_at) // 2, dropped),
                                            ("/joint_states", next_at - 1, state)])
    replay = replay_controller(load_recorded_run(bag))
    assert replay.not_seen_live == 1
    assert replay.skipped == {f"joint state stamp {1_500_000_000} ns does not advance past "
                              f"{1_500_000_000} ns": 1}
    np.testing.assert_array_equal(replay.deviation.max_abs, 0.0)
    assert replay.paired == 200 and replay.deviation.within_tolerance


def test_without_law_or_controller_state_an_unseen_state_parts_them_where_it_was(tmp_path):
    """The pairing is only as good as what the bag says: without ~/law_state and
    ~/controller_state the dropped state is fed and the replay parts from it on, at the
    right step."""
    states = recorded_states(NTSMC)
    _, at, state = states[120]
    bag = rewrite(NTSMC, tmp_path / "bag",
                  [("/joint_states", at + 1, shifted(state, 5_000_000, 0.01))],
                  drop=(CONTROLLER_STATE, LAW_STATE))
    replay = replay_controller(load_recorded_run(bag))
    assert replay.run.answered_stamps is None and replay.not_seen_live == 0
    assert replay.deviation.first_parting.index == 121


WALLCLOCK = GOLDEN_DIR / "paper_2dof_rbfntsmstw_wallclock"
CONTROLLER_STATE = "/rbfntsm_controller/controller_state"
LAW_STATE = "/rbfntsm_controller/law_state"


@pytest.mark.parametrize("change", [
    {"thin": (CONTROLLER_STATE, 20)},  # a controller at state_publish_rate (50 Hz of 1 kHz)
    {"drop": (CONTROLLER_STATE,)},  # state_publish_rate of a rate the run never reached
    {"drop": (LAW_STATE,)},  # an older controller's bag, as a recorder that left it out
], ids=["controller_state thinned", "no controller_state", "no law_state"])
def test_the_answered_states_come_from_law_state_or_an_every_step_controller_state(
        tmp_path, change):
    """The golden bags are an older controller's: law_state and controller_state every
    step. Either one tells which states the live controller answered (the wall-clock
    bag has states it never saw): the replay stays exact without the other."""
    expected = replay_controller(load_recorded_run(WALLCLOCK))
    assert expected.not_seen_live > 0
    replay = replay_controller(load_recorded_run(rewrite(WALLCLOCK, tmp_path / "bag",
                                                         **change)))
    np.testing.assert_array_equal(replay.deviation.max_abs, 0.0)
    np.testing.assert_array_equal(replay.efforts, expected.efforts)
    assert replay.not_seen_live == expected.not_seen_live and not replay.run.notes
    np.testing.assert_array_equal(replay.run.answered_stamps, expected.run.answered_stamps)


def test_a_thinned_controller_state_without_law_state_tells_nothing(tmp_path):
    bag = rewrite(WALLCLOCK, tmp_path / "bag", drop=(LAW_STATE,), thin=(CONTROLLER_STATE, 20))
    run = load_recorded_run(bag)
    assert run.answered_stamps is None
    [note] = run.notes
    assert "no /rbfntsm_controller/law_state recorded" in note and "state_publish_rate" in note


def test_a_gap_longer_than_the_state_timeout_replays_the_timeout(tmp_path):
    """Bag timestamps on the wall clock (rbfntsm-run records system time): a 0.6 s gap
    before state 100 is a state timeout (0.5 s) for the replayed controller: zero
    effort, reset. The recording had none, so they part there, at the timeout."""
    _, at, _ = recorded_states(NTSMC)[100]
    bag = rewrite(NTSMC, tmp_path / "bag", delay_from=at, delay=600_000_000)
    replay = replay_controller(load_recorded_run(bag))
    assert replay.run.wall_clock_timestamps
    assert [c.kind for c in replay.computed].count("timeout") == 1
    assert replay.computed[100].kind == "timeout" and not replay.computed[100].effort.any()
    assert replay.deviation.first_parting.index == 100
    lines = "\n".join(replay_tool.report_lines(replay))
    assert "1 timeout zeros" in lines and re.search(r"->\s+100\s+t = 1\.000 s .* timeout", lines)
