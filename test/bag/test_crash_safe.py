"""A sqlite3 bag cut by a crash during a commit (issue 17): ``reindex`` rolls the half-written transaction back.

The recorder commits without fsync (``bag.crash_safe.prepare``) but keeps SQLite's rollback journal a
file, so a process killed while a commit writes its pages leaves a hot journal. rosbags opens the
database as immutable, which ignores the journal; ``reindex`` must roll it back first.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from rosbags.rosbag2 import Reader

from constrained_mocap_ros.bag.crash_safe import reindex

#: Records 20 messages with checkpoints, then, in an open transaction with a one-page cache (SQLite
#: writes the journal and spills changed pages into the database), exits without closing anything:
#: on disk that is what SIGKILL during a commit leaves.
CRASH_DURING_COMMIT = textwrap.dedent('''
    import os, sys
    from pathlib import Path
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from constrained_mocap_ros.bag.crash_safe import checkpoint, prepare
    writer = Writer(Path(sys.argv[1]), version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    prepare(writer)
    conn = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=get_typestore(Stores.ROS2_JAZZY))
    for i in range(20):
        writer.write(conn, i, bytes(200))
    checkpoint(writer)
    writer.storage.conn.execute('PRAGMA cache_size=1')
    for i in range(20, 60):
        writer.write(conn, i, bytes(20000))
    os._exit(0)
''')


def _count(bag: Path) -> int:
    with Reader(bag) as reader:
        return sum(1 for _ in reader.messages())


def test_reindex_rolls_back_the_transaction_a_crash_cut_during_its_commit(tmp_path: Path) -> None:
    bag = tmp_path / 'rec'
    subprocess.run([sys.executable, '-c', CRASH_DURING_COMMIT, str(bag)], check=True, timeout=120)
    database = bag / 'rec.db3'
    assert database.with_name('rec.db3-journal').stat().st_size > 0  # the crash left a hot journal

    result = reindex(bag)

    assert result.repaired and result.storage_file == database
    assert not database.with_name('rec.db3-journal').exists()
    assert _count(bag) == 20  # the committed messages, none of the cut transaction
    assert reindex(bag).repaired is False  # idempotent


def test_reindex_leaves_a_sqlite3_bag_killed_between_commits_as_it_is(tmp_path: Path) -> None:
    bag = tmp_path / 'rec'
    script = CRASH_DURING_COMMIT.replace("writer.storage.conn.execute('PRAGMA cache_size=1')", 'os._exit(0)')
    subprocess.run([sys.executable, '-c', script, str(bag)], check=True, timeout=120)

    result = reindex(bag)

    assert not result.repaired
    assert _count(bag) == 20
