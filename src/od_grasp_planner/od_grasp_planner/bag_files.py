"""rosbag2 directories (MCAP or sqlite3 storage, metadata version 9) written and read with rosbags.

Writing (``BagWriter``) never leaves a half-written directory that looks finished: a bag ``OUT``
is written as ``OUT.partial/OUT/`` and renamed to ``OUT`` only when it is closed; an existing
``OUT`` (or a ``OUT.partial`` left by an interrupted run) is refused, never overwritten. With
``flush_period_s`` the writer makes what it has written durable at that period (MCAP: closes the
pending chunk and flushes the file; sqlite3: commits), so a writer killed with SIGKILL leaves a
storage file readable up to its last flush.

Reading (``open_bag``): a finished bag through rosbags' reader; an unfinished one (a directory
with a storage file but no ``metadata.yaml``, e.g. ``OUT.partial`` after a SIGKILL) is recovered
on read by ``bag_recovery``: every complete record before the damage. Every problem (missing,
empty, truncated or corrupt bag, a message type this build does not know, a type whose hash
differs from this build's) raises ``BagError`` with one line naming the path (and topic).
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer

from od_grasp_planner.bag_types import TOPICS, deserialize, load_typestore, serialize

STORAGES = ("mcap", "sqlite3")
STORAGE_SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3"}
PARTIAL_SUFFIX = ".partial"
# What a damaged storage file makes rosbags' reader raise.
READ_ERRORS = (ReaderError, OSError, ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError,
               sqlite3.DatabaseError, AssertionError)


class BagError(ValueError):
    """A bag that cannot be written or read; the message (one line) names the path (and topic)."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


def partial_path(path: Path) -> Path:
    """The temporary sibling a bag is written in before it is renamed to ``path``."""
    return path.with_name(path.name + PARTIAL_SUFFIX)


@dataclass
class BagTopic:
    """One topic of a bag: type, message count, offered QoS profiles and RIHS01 type hash."""

    name: str
    msgtype: str
    count: int
    qos: list[Qos] = field(default_factory=list)
    digest: str = ""


def check_new_bag(path: Path, temporary: Path | None = None) -> None:
    """BagError unless a new bag can be written at ``path`` (never over anything that exists)."""
    temporary = temporary if temporary is not None else partial_path(path)
    if path.exists() or path.is_symlink():
        raise BagError(f"{path}: already exists; refusing to overwrite it")
    if temporary.exists():
        raise BagError(f"{temporary}: left by an interrupted run; recover it with "
                       f"'od-bag reindex {temporary}' or delete it")
    if not path.parent.is_dir():
        raise BagError(f"{path}: parent directory {path.parent} does not exist")


class BagWriter:
    """Write a rosbag2 directory (context manager; an exception inside removes the partial bag).

    Args:
        path: the bag directory to create (refused if it, or its ``.partial`` sibling, exists).
        storage: "mcap" (Jazzy's default) or "sqlite3".
        flush_period_s: make written messages durable at least this often, s (None: only at close).
        temporary: the temporary sibling to write in (default ``path.partial``).
    """

    def __init__(self, path: str | Path, storage: str = "mcap", flush_period_s: float | None = None,
                 temporary: Path | None = None):
        if storage not in STORAGES:
            raise BagError(f"{path}: unknown storage {storage!r}; expected one of {', '.join(STORAGES)}")
        self.path = Path(path)
        self.partial = Path(temporary) if temporary is not None else partial_path(self.path)
        check_new_bag(self.path, self.partial)
        self.storage = storage
        self.flush_period_s = flush_period_s
        self.counts: dict[str, int] = {}
        self._connections: dict[str, object] = {}
        self._last_flush = time.monotonic()
        self._writer: Writer | None = None

    def open(self) -> BagWriter:
        self.partial.mkdir()
        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self.partial / self.path.name, version=9, storage_plugin=plugin)
        self._writer.open()
        return self

    def add_topic(self, topic: str, msgtype: str | None = None, qos: list[Qos] | None = None) -> None:
        """Declare a topic (type and offered QoS default to ``bag_types.TOPICS``'s)."""
        spec = TOPICS.get(topic)
        msgtype = msgtype or (spec.msgtype if spec else None)
        if msgtype is None:
            raise BagError(f"{self.path}: topic {topic}: no message type given and not a known od-grasp topic")
        if msgtype not in load_typestore().types:
            raise BagError(f"{self.path}: topic {topic}: unknown message type {msgtype}")
        offered = list(qos) if qos is not None else ([spec.qos] if spec else [])
        self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=load_typestore(),
                                                               offered_qos_profiles=offered)
        self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Append one serialised (CDR) message received or stamped at ``stamp_ns`` (ns since the epoch)."""
        self._writer.write(self._connections[topic], int(stamp_ns), data)
        self.counts[topic] += 1
        self.flush_if_due()

    def write_message(self, topic: str, stamp_ns: int, msg) -> None:
        """Serialise a typestore message of the topic's type and append it."""
        self.write(topic, stamp_ns, serialize(msg, self._connections[topic].msgtype))

    def flush_if_due(self) -> None:
        """``flush`` when ``flush_period_s`` has passed since the last one (a recorder's timer calls it)."""
        if self.flush_period_s is not None and time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Make everything written so far durable on disk (readable after a SIGKILL)."""
        storage = self._writer.storage
        if self.storage == "mcap":
            if storage.chunk.msgs:  # a chunk without messages (only schemas, channels) waits for its first one
                storage.close_chunk()
            storage.bio.flush()
        else:
            storage.conn.commit()
        self._last_flush = time.monotonic()

    def close(self) -> Path:
        """Finish the bag (summary, metadata.yaml) and rename it into place; returns its path."""
        self._writer.close()
        (self.partial / self.path.name).rename(self.path)
        self.partial.rmdir()
        return self.path

    def abort(self) -> None:
        """Drop the partial bag."""
        if self._writer is not None and self._writer.storage is not None:
            self._writer.abort()
        shutil.rmtree(self.partial, ignore_errors=True)

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class Bag:
    """An opened bag: topics, time range and raw messages in time order (see ``open_bag``)."""

    def __init__(self, path: Path, storage: str, topics: dict[str, BagTopic], start_ns: int, end_ns: int,
                 messages_fn, close_fn=None, finished: bool = True):
        self.path, self.storage, self.topics = path, storage, topics
        self.start_ns, self.end_ns, self.finished = start_ns, end_ns, finished
        self._messages_fn, self._close_fn = messages_fn, close_fn

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def messages(self, topics: tuple[str, ...] | list[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, int, bytes]]:
        """(topic, time ns, CDR bytes) in time order, optionally only ``topics`` and ``[start_ns, stop_ns)``.

        Raises:
            BagError: the storage is damaged past the index (the message names the file).
        """
        try:
            yield from self._messages_fn(None if topics is None else set(topics), start_ns, stop_ns)
        except READ_ERRORS as exc:
            raise BagError(f"{self.path}: damaged storage while reading messages: {exc}") from exc

    def decode(self, topic: str, data: bytes):
        """Typestore message of ``topic``'s type from CDR bytes (BagError naming the topic if malformed)."""
        try:
            return deserialize(data, self.topics[topic].msgtype)
        except (*READ_ERRORS, TypeError) as exc:
            raise BagError(f"{self.path}: topic {topic}: a message does not decode as "
                           f"{self.topics[topic].msgtype}: {exc}") from exc

    def close(self) -> None:
        if self._close_fn is not None:
            self._close_fn()
            self._close_fn = None

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _storage_files(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if p.suffix in STORAGE_SUFFIX.values()) if path.is_dir() else []


def _unfinished_dir(path: Path) -> Path | None:
    """The directory holding an unfinished bag's storage: ``path`` itself or ``path/<name>`` (a .partial)."""
    if _storage_files(path):
        return path
    inner = [p for p in path.iterdir() if p.is_dir() and _storage_files(p)] if path.is_dir() else []
    return inner[0] if len(inner) == 1 else None


def open_bag(path: str | Path, require_known_types: bool = True) -> Bag:
    """Open a bag directory for reading (finished, or unfinished and recovered on read).

    Args:
        path: the bag directory.
        require_known_types: refuse a topic whose type this build does not know (players and
            replays need the type; ``info`` passes False and lists it).
    Raises:
        BagError: missing, empty, truncated or corrupt bag; an unknown type (when required); a
            type whose stored hash differs from this build's.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (a rosbag2 bag is a directory with metadata.yaml)")
    if (path / "metadata.yaml").exists():
        bag = _open_finished(path)
    else:
        inner = _unfinished_dir(path)
        if inner is None:
            raise BagError(f"{path}: not a bag: no metadata.yaml and no .mcap or .db3 storage file")
        from od_grasp_planner.bag_recovery import open_unfinished

        bag = open_unfinished(inner)
    try:
        _check_types(bag, require_known_types)
    except BagError:
        bag.close()
        raise
    return bag


def _open_finished(path: Path) -> Bag:
    reader = Reader(path)
    try:
        reader.open()
    except (*READ_ERRORS, FileNotFoundError) as exc:
        raise BagError(f"{path}: truncated or corrupt bag ({exc}); 'od-bag reindex' may recover the messages "
                       "written before the damage") from exc
    storage = "mcap" if any(p.suffix == ".mcap" for p in _storage_files(path)) else "sqlite3"
    topics: dict[str, BagTopic] = {}
    for c in reader.connections:
        t = topics.setdefault(c.topic, BagTopic(c.topic, c.msgtype, 0, list(c.ext.offered_qos_profiles), c.digest))
        t.count += c.msgcount

    def messages(wanted, start, stop):
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        for conn, stamp, data in reader.messages(conns, start, stop):
            yield conn.topic, stamp, bytes(data)

    start, end = (reader.start_time, reader.end_time - 1) if reader.message_count else (0, 0)
    return Bag(path, storage, topics, start, end, messages, reader.close)


def _check_types(bag: Bag, require_known_types: bool) -> None:
    store = load_typestore()
    for topic in bag.topics.values():
        if topic.msgtype not in store.types:
            if require_known_types:
                raise BagError(f"{bag.path}: topic {topic.name}: unknown message type {topic.msgtype}")
            continue
        expected = store.hash_rihs01(topic.msgtype)
        if topic.digest and topic.digest != expected:
            raise BagError(f"{bag.path}: topic {topic.name}: {topic.msgtype} was recorded with another definition "
                           f"(hash {topic.digest}, this build {expected})")


def scene_marks(bag: Bag) -> list[tuple[str, int]]:
    """(label, start ns) of every scene in the bag, in time order: one std_msgs/String on
    ``/od/scene`` opens each scene's stretch, which lasts until the next one (or the bag's end)."""
    from od_grasp_planner.bag_types import SCENE_TOPIC

    if SCENE_TOPIC not in bag.topics:
        return []
    return [(bag.decode(SCENE_TOPIC, data).data, t) for _, t, data in bag.messages([SCENE_TOPIC])]
