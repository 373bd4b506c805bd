"""Crash-safe recording with rosbags: periodic checkpoints, and the reindex step after a crash.

rosbags writes ``metadata.yaml``, the MCAP summary and footer, and commits the sqlite3
transaction only in ``Writer.close()``; a recorder killed with SIGKILL (or by the OOM killer, or a
power cut) left a 0-byte MCAP file, or a database with no committed row, and no metadata.
:func:`checkpoint`, called by the recorder every ``flush_period`` seconds, makes everything
written so far durable the way rosbag2's own writers do between splits:

* MCAP: the pending chunk is closed (written as a complete chunk record with its message
  indexes) and the file flushed to the OS;
* sqlite3: the transaction is committed, without an fsync (:func:`prepare`: ``synchronous=OFF``, as
  rosbag2's default sqlite3 preset): a process crash needs the data in the OS, not on the disk, and
  an fsync per commit took up to 0.8 s on a machine writing other files, which delayed the
  checkpoints past the promised interval; the rollback journal stays a file, so a crash during a
  commit leaves a hot journal that :func:`reindex` rolls back;
* both: ``metadata.yaml`` is rewritten (atomically, by rename) with the connections and counts
  so far.

After a crash, a sqlite3 bag opens as it is unless the crash came during a commit (then
:func:`reindex` rolls the unfinished transaction back: rosbags opens the database as immutable and
would not); an MCAP file still lacks its footer, which :func:`reindex`
(``constrained-mocap reindex BAG``) adds after the last complete record (a record cut by the crash
is dropped). The reader then scans the chunks (rosbags reads an MCAP file without summary by
scanning). At most the last ``flush_period`` seconds are lost. A power cut or kernel crash may lose
more: nothing is fsynced (neither is it by rosbag2's default presets).

These functions use rosbags' writer internals of the pinned version (rosbags 0.11.9:
``Writer.storage``, ``McapWriter.chunk``/``close_chunk``/``bio``, ``Sqlite3Writer.conn``).
"""
from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from .errors import BagError

__all__ = ['ReindexResult', 'checkpoint', 'prepare', 'reindex']

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_FOOTER = 0x02
_OP_DATA_END = 0x0F


class ReindexResult(NamedTuple):
    """What :func:`reindex` did.

    Attributes:
        storage_file: the MCAP or sqlite3 file.
        repaired: True if a footer was added (MCAP) or an unfinished transaction rolled back
            (sqlite3); False: the file was complete.
        dropped_bytes: bytes of a record cut by the crash, removed from the end (MCAP).
    """

    storage_file: Path
    repaired: bool
    dropped_bytes: int


def _metadata_text(writer: Any) -> str:
    """``metadata.yaml`` of the messages written so far, in the layout ``Writer.close()`` writes."""
    from rosbags.rosbag2.metadata import dump_qos_v8, dump_qos_v9
    from rosbags.rosbag2.writer import ConnectionExtRosbag2

    path = writer.storage.path
    count = sum(writer.counts.values())
    start = writer.min_timestamp if count else 0
    duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    dump_qos = dump_qos_v9 if writer.version >= 9 else dump_qos_v8
    info = {
        'version': writer.version,
        'storage_identifier': writer.storage_plugin.name.lower(),
        'relative_file_paths': [path.name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': c.topic,
                    'type': c.msgtype,
                    'serialization_format': c.ext.serialization_format,
                    'offered_qos_profiles': dump_qos(c.ext.offered_qos_profiles),
                    'type_description_hash': c.digest,
                },
                'message_count': writer.counts[c.id],
            }
            for c in writer.connections
            if isinstance(c.ext, ConnectionExtRosbag2)
        ],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': path.name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': None,
        'ros_distro': 'rosbags',
    }
    # libyaml's dumper where PyYAML has it: the recorder checkpoints every flush_period s, and the
    # pure-Python dumper holds the interpreter lock ~10x longer, delaying the subscription callbacks.
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    return yaml.dump({'rosbag2_bagfile_information': info}, Dumper=dumper, sort_keys=False, default_flow_style=False)


def prepare(writer: Any) -> None:
    """Set up an opened rosbags ``Writer`` for :func:`checkpoint`: sqlite3 commits without fsync.

    Args:
        writer: an open ``rosbags.rosbag2.Writer``; MCAP needs nothing.
    """
    storage = writer.storage
    if storage is not None and not hasattr(storage, 'close_chunk'):  # Sqlite3Writer
        storage.conn.execute('PRAGMA synchronous=OFF')


def checkpoint(writer: Any) -> None:
    """Make everything written to an open rosbags ``Writer`` survive a crash of this process.

    Args:
        writer: an open ``rosbags.rosbag2.Writer`` (mcap or sqlite3, no compression).
    """
    storage = writer.storage
    if storage is None:
        return
    if hasattr(storage, 'close_chunk'):  # McapWriter
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
    else:  # Sqlite3Writer
        storage.conn.commit()
    # Metadata after the data: it never counts a message the storage file does not hold.
    tmp = writer.metapath.with_name(f'.metadata.yaml.{os.getpid()}.tmp')
    tmp.write_text(_metadata_text(writer), encoding='utf-8')
    tmp.replace(writer.metapath)


def _complete_mcap_end(data: bytes) -> tuple[int, bool]:
    """Offset after the last complete record (after the header magic), and whether a footer exists."""
    pos = len(_MCAP_MAGIC)
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        end = pos + 9 + length
        if end > len(data):
            break
        if op == _OP_FOOTER:
            return end, True
        pos = end
    return pos, False


def _roll_back_hot_journal(database: Path) -> bool:
    """Roll back the transaction a crash cut during its commit (its rollback journal is left); True if one was.

    SQLite rolls a hot journal back when a writable connection first reads the database; rosbags
    reads it as immutable, which ignores the journal (and would read the half-written pages).
    """
    import sqlite3

    journal = database.with_name(database.name + '-journal')
    if not journal.is_file() or journal.stat().st_size == 0:
        return False
    try:
        with sqlite3.connect(f'file:{database}?mode=rw', uri=True) as conn:
            conn.execute('SELECT count(*) FROM sqlite_master').fetchone()
        conn.close()
    except sqlite3.Error as err:
        msg = f'bag {database.parent}: cannot roll back the unfinished transaction of {database.name}: {err}'
        raise BagError(msg) from err
    return not journal.exists()


def reindex(path: str | os.PathLike[str]) -> ReindexResult:
    """Repair a bag left by a crashed recorder so that rosbags opens it (idempotent).

    Args:
        path: the bag directory (with the ``metadata.yaml`` of the recorder's last checkpoint).

    Returns:
        What was done.

    Raises:
        BagError: no metadata.yaml (the recorder never reached a checkpoint) or no storage file.
    """
    bag = Path(path)
    meta = bag / 'metadata.yaml'
    if not meta.is_file():
        msg = f'bag {bag}: no metadata.yaml (the recorder died before its first checkpoint); nothing to reindex'
        raise BagError(msg)
    from constrained_mocap_ros.safe_yaml import load_yaml_file

    info = (load_yaml_file(meta, what='bag metadata', error=BagError) or {}).get('rosbag2_bagfile_information') or {}
    files = info.get('relative_file_paths') or []
    if len(files) != 1 or not (bag / str(files[0])).is_file() or '/' in str(files[0]):
        msg = f'bag {bag}: metadata.yaml names no single storage file in the bag ({files!r})'
        raise BagError(msg)
    storage_file = bag / str(files[0])
    if info.get('storage_identifier') != 'mcap':
        return ReindexResult(storage_file, _roll_back_hot_journal(storage_file), 0)
    data = storage_file.read_bytes()
    if not data.startswith(_MCAP_MAGIC):
        msg = f'bag {bag}: {storage_file.name} does not start with the MCAP magic'
        raise BagError(msg)
    end, has_footer = _complete_mcap_end(data)
    if has_footer:
        return ReindexResult(storage_file, False, 0)
    with storage_file.open('r+b') as fh:
        fh.truncate(end)
        fh.seek(end)
        fh.write(struct.pack('<BQI', _OP_DATA_END, 4, 0))
        # Footer: summary start 0 (none: readers scan the data), summary offset start 0, CRC 0.
        fh.write(struct.pack('<BQQQI', _OP_FOOTER, 20, 0, 0, 0))
        fh.write(_MCAP_MAGIC)
    return ReindexResult(storage_file, True, len(data) - end)
