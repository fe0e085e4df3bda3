"""What `od-bag info` prints about a bag: the lines of `ros2 bag info`, the QoS per topic, the scenes."""

from __future__ import annotations

import datetime

from rosbags.interfaces import Qos

from od_grasp_planner.bag_files import STORAGE_SUFFIX, Bag, scene_marks
from od_grasp_planner.bag_types import load_typestore


def _time_text(ns: int) -> str:
    stamp = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return f"{stamp.strftime('%b %d %Y %H:%M:%S')}.{(ns // 1_000_000) % 1000:03d} UTC ({ns / 1e9:.9f})"


def _size_text(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return str(n)


def qos_text(profiles: list[Qos]) -> str:
    """'reliable, transient_local, keep_last 1' per offered profile (joined by ' / '), or 'none recorded'."""
    if not profiles:
        return "none recorded"
    return " / ".join(f"{q.reliability.name.lower()}, {q.durability.name.lower()}, "
                      f"{q.history.name.lower()} {q.depth}" for q in profiles)


def info_lines(bag: Bag) -> list[str]:
    """The report as lines (files, size, storage, duration, start/end, messages, topics with QoS, scenes)."""
    files = sorted(p for p in bag.path.iterdir() if p.suffix in STORAGE_SUFFIX.values()) if bag.path.is_dir() else []
    size = sum(p.stat().st_size for p in bag.path.rglob("*") if p.is_file())
    lines = [
        f"Files:             {', '.join(p.name for p in files) or '-'}",
        f"Bag size:          {_size_text(size)}",
        f"Storage id:        {bag.storage}" + ("" if bag.finished else "  (unfinished: recovered on read; "
                                                "'od-bag reindex' writes a finished copy)"),
        f"Duration:          {bag.duration_ns / 1e9:.9f}s",
        f"Start:             {_time_text(bag.start_ns) if bag.message_count else '-'}",
        f"End:               {_time_text(bag.end_ns) if bag.message_count else '-'}",
        f"Messages:          {bag.message_count}",
    ]
    known = load_typestore().types
    for k, topic in enumerate(sorted(bag.topics.values(), key=lambda t: t.name)):
        head = "Topic information: " if k == 0 else " " * 19
        note = "" if topic.msgtype in known else " (type unknown to this build)"
        lines.append(f"{head}Topic: {topic.name} | Type: {topic.msgtype}{note} | Count: {topic.count} | "
                     f"Serialization Format: cdr")
        lines.append(f"{' ' * 19}  QoS: {qos_text(topic.qos)}")
    marks = scene_marks(bag) if "std_msgs/msg/String" == getattr(bag.topics.get("/od/scene"), "msgtype", "") else []
    lines.append(f"Scenes:            {len(marks)}")
    for label, t in marks:
        lines.append(f"{' ' * 19}{label} at +{(t - bag.start_ns) / 1e9:.3f} s")
    return lines
