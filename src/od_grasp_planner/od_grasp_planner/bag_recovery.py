"""Read an unfinished rosbag2 directory (no metadata.yaml: its writer was killed) up to the damage.

MCAP: the file is scanned record by record from its header (opcode u8, length u64, body; chunk
records hold the schema, channel and message records, see the MCAP specification); scanning stops
at the first incomplete or malformed record, so every message of every complete record before it
is recovered. sqlite3: the database (with its rollback journal, if any) is copied to a temporary
directory, where SQLite rolls back the transaction that was open, and read there: every committed
message. ``reindex`` writes the recovered messages into a new, finished bag.
"""

from __future__ import annotations

import shutil
import struct
import tempfile
from io import BytesIO
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.rosbag2.storage_mcap import get_qos

from od_grasp_planner.bag_files import READ_ERRORS, STORAGE_SUFFIX, Bag, BagError, BagTopic, BagWriter, open_bag

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06


def _string(bio: BytesIO) -> str:
    (n,) = struct.unpack("<I", bio.read(4))
    return bio.read(n).decode()


def _records(data: bytes, start: int):
    """(opcode, body) of every complete record of ``data`` from ``start``; stops at an incomplete one."""
    pos = start
    while pos + 9 <= len(data):
        op, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if pos + 9 + length > len(data):
            return
        yield op, data[pos + 9: pos + 9 + length]
        pos += 9 + length


def _scan_mcap(path: Path):
    """(schemas {id: name}, channels {id: (topic, schema id, metadata bytes)}, messages [(t, channel, data)])."""
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f"{path}: not an MCAP file (bad magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int, bytes]] = {}
    messages: list[tuple[int, int, bytes]] = []

    def visit(op: int, body: bytes) -> None:
        bio = BytesIO(body)
        if op == _OP_SCHEMA:
            (sid,) = struct.unpack("<H", bio.read(2))
            schemas[sid] = _string(bio)
        elif op == _OP_CHANNEL:
            cid, sid = struct.unpack("<HH", bio.read(4))
            topic, _encoding = _string(bio), _string(bio)
            (n,) = struct.unpack("<I", bio.read(4))
            channels[cid] = (topic, sid, bio.read(n))
        elif op == _OP_MESSAGE:
            cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", body)
            messages.append((log_time, cid, bytes(body[22:])))
        elif op == _OP_CHUNK:
            _start, _end, _size, _crc = struct.unpack("<QQQI", bio.read(28))
            compression = _string(bio)
            if compression:
                raise BagError(f"{path}: compressed chunks ({compression}) are not recovered")
            (n,) = struct.unpack("<Q", bio.read(8))
            records = bio.read(n)
            for inner_op, inner in _records(records, 0):
                visit(inner_op, inner)

    try:
        for op, body in _records(data, len(MCAP_MAGIC)):
            visit(op, body)
    except (struct.error, UnicodeDecodeError):
        pass  # a malformed record: everything before it is recovered
    return schemas, channels, messages


def _open_mcap(directory: Path, path: Path) -> Bag:
    schemas, channels, messages = _scan_mcap(path)
    messages.sort(key=lambda m: m[0])
    topics: dict[str, BagTopic] = {}
    by_channel: dict[int, str] = {}
    for cid, (topic, sid, metadata) in channels.items():
        topics[topic] = BagTopic(topic, schemas.get(sid, ""), 0, get_qos(metadata))
        by_channel[cid] = topic
    kept = [(t, by_channel[c], d) for t, c, d in messages if c in by_channel]
    for _, topic, _ in kept:
        topics[topic].count += 1

    def read(wanted, start, stop):
        for t, topic, d in kept:
            if (wanted is None or topic in wanted) and (start is None or t >= start) and (stop is None or t < stop):
                yield topic, t, d

    start, end = (kept[0][0], kept[-1][0]) if kept else (0, 0)
    return Bag(directory, "mcap", topics, start, end, read, finished=False)


def _open_sqlite(directory: Path, path: Path) -> Bag:
    tmp = Path(tempfile.mkdtemp(prefix="od-bag-recover-"))
    for source in (path, path.with_name(path.name + "-journal")):
        if source.exists():
            shutil.copy2(source, tmp / source.name)
    try:
        reader = Reader(tmp / path.name)
        reader.open()
    except READ_ERRORS as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BagError(f"{path}: unfinished sqlite3 bag that cannot be read: {exc}") from exc
    topics = {c.topic: BagTopic(c.topic, c.msgtype, c.msgcount, list(c.ext.offered_qos_profiles), c.digest)
              for c in reader.connections}

    def read(wanted, start, stop):
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if conns:
            for conn, t, d in reader.messages(conns, start, stop):
                yield conn.topic, t, bytes(d)

    def close():
        reader.close()
        shutil.rmtree(tmp, ignore_errors=True)

    count = reader.message_count
    start, end = (reader.start_time, reader.end_time - 1) if count else (0, 0)
    return Bag(directory, "sqlite3", topics, start, end, read, close, finished=False)


def open_unfinished(directory: Path) -> Bag:
    """Recover the bag in ``directory`` (one .mcap or .db3 file, no metadata.yaml) on read."""
    files = sorted(p for p in directory.iterdir() if p.suffix in STORAGE_SUFFIX.values())
    if len(files) != 1:
        raise BagError(f"{directory}: unfinished bag with {len(files)} storage files; expected one")
    try:
        return _open_mcap(directory, files[0]) if files[0].suffix == ".mcap" else _open_sqlite(directory, files[0])
    except OSError as exc:
        raise BagError(f"{files[0]}: cannot read: {exc}") from exc


def reindex(source: str | Path, out: str | Path) -> Bag:
    """Write every message ``source`` still holds (finished or not) into the new finished bag ``out``.

    Returns the reopened output bag (caller closes it). Raises BagError (``out`` is never overwritten).
    """
    with open_bag(source, require_known_types=True) as bag:
        out = Path(out)
        writer = BagWriter(out, bag.storage, temporary=out.with_name(out.name + ".reindexing"))
        with writer:
            for topic in bag.topics.values():
                writer.add_topic(topic.name, topic.msgtype, topic.qos)
            for topic, t, data in bag.messages():
                writer.write(topic, t, data)
    return open_bag(out)
