"""Bags whose recording did not finish: written out in bounded intervals, read, reindexed.

A crash is a copy of the bag directory taken while the recorder still holds it
open (what a ``kill -9`` leaves on disk: the process's memory is gone, the files
stay); the writer's clock is injected, so "0.5 s" is a count of messages, not a wait.
A full disk is real: the writer runs in a child process under ``RLIMIT_FSIZE``
(the kernel refuses the write with EFBIG, as a full disk refuses it with ENOSPC;
both reach the writer as the same OSError).
"""

from __future__ import annotations

import resource
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from rbfntsm_controller.bags import (
    BagRecorder,
    Storage,
    bag_custom_data,
    bag_info,
    bag_recovery,
    jazzy_typestore,
    read_bag,
    reindex_bag,
)
from rbfntsm_controller.bags.common import RECORDING_FILE
from rbfntsm_controller.bags.recovery import KEY_RECOVERED
from rbfntsm_controller.errors import BagError

from ros_processes import ros_env

TS = jazzy_typestore()
JointState = TS.types["sensor_msgs/msg/JointState"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]
STORAGES = [Storage.MCAP, Storage.SQLITE3]
PERIOD_NS = 1_000_000          # 1 kHz
FLUSH_INTERVAL = 0.5


def joint_state(i: int) -> object:
    return JointState(Header(Time(i // 1000, (i % 1000) * PERIOD_NS), ""),
                      [f"panda_joint{k}" for k in range(1, 8)], np.full(7, 0.001 * i),
                      np.full(7, float(i)), np.zeros(7))


class Recording:
    """A BagRecorder at 1 kHz on an injected clock: write ``count`` states."""

    def __init__(self, path: Path, storage: Storage, **kwargs: object) -> None:
        self.now_ns = 0
        self.bag = BagRecorder(path, storage=storage, custom_data={"law": "rbfntsmstw"},
                               clock=lambda: self.now_ns, **kwargs)  # type: ignore[arg-type]
        self.bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        self.written = 0

    def write(self, count: int) -> None:
        for _ in range(count):
            self.now_ns = self.written * PERIOD_NS
            self.bag.write("/joint_states", 10**9 + self.now_ns, joint_state(self.written))
            self.written += 1


def crash_copy(source: Path, target: Path) -> Path:
    """What a kill -9 leaves: the files as they are on disk now."""
    shutil.copytree(source, target)
    return target


def positions(bag: Path) -> list[int]:
    return [round(m.message.velocity[0]) for m in read_bag(bag, ["/joint_states"])]


@pytest.mark.parametrize("storage", STORAGES)
def test_a_crash_loses_at_most_the_flush_interval(tmp_path: Path, storage: Storage) -> None:
    recording = Recording(tmp_path / "live", storage, flush_interval=FLUSH_INTERVAL)
    recording.write(2750)                       # 2.75 s: flushed at 0.5, 1.0, ... 2.5 s
    crashed = crash_copy(tmp_path / "live", tmp_path / "crashed")
    recording.bag.close()

    assert not (crashed / "metadata.yaml").exists()
    recovery = bag_recovery(crashed)
    assert recovery is not None and "metadata.yaml" in recovery.missing
    kept = positions(crashed)
    # every message up to the last flush, in order, nothing after it, nothing garbled
    assert kept == list(range(len(kept)))
    assert recording.written - len(kept) <= FLUSH_INTERVAL * 1000
    assert len(kept) == 2501
    info = bag_info(crashed)
    assert info.recovery is not None and info.recovery.message_count == len(kept)
    assert info.counts == {"/joint_states": len(kept)}
    custom = bag_custom_data(crashed)           # from the recorder's recording.yaml
    assert custom["law"] == "rbfntsmstw" and "not closed" in custom[KEY_RECOVERED]
    # reading repaired a copy: the bag is as the crash left it
    assert not (crashed / "metadata.yaml").exists()


@pytest.mark.parametrize("storage", STORAGES)
def test_reindex_finishes_the_bag_for_any_reader(tmp_path: Path, storage: Storage) -> None:
    recording = Recording(tmp_path / "live", storage)
    recording.write(1800)
    crashed = crash_copy(tmp_path / "live", tmp_path / "crashed")
    recording.bag.close()
    before = positions(crashed)

    recovery = reindex_bag(crashed)
    assert recovery is not None and recovery.message_count == len(before) == 1501
    assert (crashed / "metadata.yaml").is_file() and not (crashed / RECORDING_FILE).exists()
    assert bag_recovery(crashed) is None and reindex_bag(crashed) is None   # finished now
    with Reader(crashed) as reader:             # rosbags itself, no recovery in between
        assert reader.message_count == len(before)
        assert [c.msgcount for c in reader.connections] == [len(before)]
    assert positions(crashed) == before
    meta = yaml.safe_load((crashed / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == storage.value
    assert meta["custom_data"]["law"] == "rbfntsmstw"
    assert meta["topics_with_message_count"][0]["topic_metadata"]["type_description_hash"]


@pytest.mark.parametrize("cut", [0.999, 0.9, 0.5, 0.2])
def test_an_mcap_file_cut_anywhere_reads_its_complete_chunks(tmp_path: Path, cut: float) -> None:
    """A power cut can end the file in the middle of a chunk (or its indexes)."""
    recording = Recording(tmp_path / "whole", Storage.MCAP)
    recording.write(3000)
    recording.bag.close()
    whole = positions(tmp_path / "whole")
    bag = tmp_path / "cut"
    bag.mkdir()
    data = (tmp_path / "whole" / "whole.mcap").read_bytes()
    (bag / "cut.mcap").write_bytes(data[:round(len(data) * cut)])

    kept = positions(bag)
    assert kept == whole[:len(kept)]
    recovery = bag_recovery(bag)
    assert recovery is not None and "mcap footer" in recovery.missing
    assert recovery.message_count == len(kept)
    assert reindex_bag(bag) is not None
    with Reader(bag) as reader:
        assert reader.message_count == len(kept)


def test_a_bare_mcap_file_without_footer_is_read_and_reindexed(tmp_path: Path) -> None:
    recording = Recording(tmp_path / "live", Storage.MCAP)
    recording.write(1200)
    bare = tmp_path / "bare.mcap"
    shutil.copyfile(tmp_path / "live" / "live.mcap", bare)
    recording.bag.close()
    assert positions(bare) == list(range(1001))
    assert reindex_bag(bare) is not None and bag_recovery(bare) is None
    with Reader(bare) as reader:
        assert reader.message_count == 1001
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bare.mcap", "live"]


def test_a_finished_bag_needs_no_recovery(tmp_path: Path) -> None:
    recording = Recording(tmp_path / "bag", Storage.MCAP)
    recording.write(10)
    recording.bag.close()
    assert bag_recovery(tmp_path / "bag") is None and bag_info(tmp_path / "bag").recovery is None
    assert reindex_bag(tmp_path / "bag") is None
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match=r"no metadata\.yaml and no \.mcap or \.db3"):
        bag_recovery(empty)


def test_sqlite3_rolls_back_the_open_transaction(tmp_path: Path) -> None:
    """Killed mid-transaction: a hot journal; what it covers is not read (nor garbled)."""
    recording = Recording(tmp_path / "live", Storage.SQLITE3, flush_interval=None)
    recording.write(200)
    recording.bag.flush()                       # committed: 200
    recording.write(3000)                       # in the open transaction (pages spill)
    crashed = crash_copy(tmp_path / "live", tmp_path / "crashed")
    recording.bag.close()
    assert positions(crashed) == list(range(200))
    assert (crashed / "live.db3-journal").exists()   # read from a copy: left as it was
    reindex_bag(crashed)
    assert not (crashed / "live.db3-journal").exists()
    with Reader(crashed) as reader:
        assert reader.message_count == 200


DISK_FULL_WRITER = textwrap.dedent("""
    import itertools, sys, numpy as np
    from rbfntsm_controller.bags import BagRecorder, jazzy_typestore
    from rbfntsm_controller.errors import BagError
    ts = jazzy_typestore()
    data = ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="x" * 1000), "std_msgs/msg/String")
    # a clock that advances 1 ms per reading: a flush every 10 writes, however fast the
    # machine (on the steady clock a fast one hit the limit before the first flush)
    bag = BagRecorder(sys.argv[1], storage=sys.argv[2], flush_interval=0.01,
                      clock=itertools.count(0, 1_000_000).__next__)
    bag.add_topic("/chatter", "std_msgs/msg/String")
    written = 0
    try:
        for written in range(100_000):
            bag.write_raw("/chatter", 1 + written, data)
    except BagError as exc:
        print("WRITE", written, exc)
    try:
        bag.close()
        print("CLOSED")
    except BagError as exc:
        print("CLOSE", exc)
""")


@pytest.mark.parametrize("storage", STORAGES)
def test_a_full_disk_is_a_bag_error_and_keeps_what_was_written(tmp_path: Path,
                                                               storage: Storage) -> None:
    limit = 2_500_000                                  # two 1 MiB mcap chunks and a bit

    def file_size_limit() -> None:  # in the child: the kernel refuses writes past it
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / "bag"
    result = subprocess.run([sys.executable, "-c", DISK_FULL_WRITER, str(bag), storage.value],
                            env=ros_env(), capture_output=True, text=True, timeout=120,
                            preexec_fn=file_size_limit)
    assert result.returncode == 0, result.stderr      # a BagError, not a crash
    write_line = next(line for line in result.stdout.splitlines() if line.startswith("WRITE"))
    # mcap: the OSError itself; sqlite3 reports EFBIG as "disk I/O error" (ENOSPC: "full")
    assert "cannot write bag" in write_line, write_line
    assert any(why in write_line for why in ("File too large", "disk I/O error")), write_line
    kept = list(read_bag(bag))                        # closed or not: readable
    assert 0 < len(kept) <= int(write_line.split()[1])
    assert [m.timestamp_ns for m in kept] == list(range(1, len(kept) + 1))
