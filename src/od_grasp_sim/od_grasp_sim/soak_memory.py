"""Memory growth of node processes over a soak, per process incarnation (issue 13).

A node killed and restarted during a soak is a new process: its memory is its own. After each
goal the soak samples the resident set size (VmRSS, KiB) of every node's current process; an
incarnation's growth is measured from its samples after ``warmup_goals`` goals of its own (caches,
lazily built models and DDS discovery settle in the first goals) to its last ones, each the median
of ``window`` samples (sim_node's RSS swings by a third from one reset to the next, as every reset
builds a fresh pybullet world): growth % = 100 * (last - baseline) / baseline, with baseline =
median(samples[warmup - 1 : warmup - 1 + window]) and last = median(samples[-window:]).
Incarnations that lived fewer than ``warmup_goals + min_goals`` goals give no figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from statistics import median


def rss_kib(pid: int) -> int | None:
    """VmRSS of ``pid`` in KiB (None when the process is gone)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


@dataclass
class Incarnation:
    node: str
    pid: int
    samples_kib: list[int] = field(default_factory=list)


class MemoryLog:
    def __init__(self, warmup_goals: int = 5, min_goals: int = 10, window: int = 5):
        self.warmup_goals, self.min_goals, self.window = warmup_goals, max(min_goals, window), window
        self.incarnations: dict[tuple[str, int], Incarnation] = {}

    def sample(self, node: str, pid: int | None, kib: int | None) -> None:
        """One sample after a goal (ignored when the process is gone)."""
        if pid is None or kib is None:
            return
        self.incarnations.setdefault((node, pid), Incarnation(node, pid)).samples_kib.append(int(kib))

    def report(self) -> dict[str, list[dict]]:
        """Per node, every incarnation: pid, goals sampled, baseline, last and peak KiB, growth %
        (None: too short)."""
        out: dict[str, list[dict]] = {}
        for inc in self.incarnations.values():
            s, w = inc.samples_kib, self.window
            base = last = growth = None
            if len(s) >= self.warmup_goals + self.min_goals:
                base = median(s[self.warmup_goals - 1:self.warmup_goals - 1 + w])
                last = median(s[-w:])
                growth = round(100.0 * (last - base) / base, 1)
            out.setdefault(inc.node, []).append({"pid": inc.pid, "goals": len(s), "baseline_kib": base,
                                                 "last_kib": last, "peak_kib": max(s), "growth_percent": growth})
        return out

    def growth_percent(self) -> dict[str, float | None]:
        """Per node, the growth of its longest-lived incarnation (None when none lived long enough)."""
        return {node: max(incs, key=lambda i: i["goals"])["growth_percent"] for node, incs in self.report().items()}
