"""Start, watch and stop ROS node processes; clean Fast DDS shared-memory leftovers.

Used by the bring-up command and the integration-test harness. Each node runs in its own
process group so that stopping it reaches its children too; stopping escalates SIGINT ->
SIGTERM -> SIGKILL with deadlines (a Jazzy node occasionally ignores the first SIGINT).
No rclpy import here: this is plain process management.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

LOG = logging.getLogger(__name__)
SHM_DIR = Path("/dev/shm")
SHM_PATTERNS = ("fastrtps_*", "sem.fastrtps_*")


def ros_environment(domain_id: int | None = None, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a ROS process: discovery on loopback unless ``base`` sets
    ROS_AUTOMATIC_DISCOVERY_RANGE, Fast DDS, optional domain id."""
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # the caller may choose SUBNET + ROS_STATIC_PEERS
    env.pop("RMW_IMPLEMENTATION", None)
    env.setdefault("PYTHONUNBUFFERED", "1")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


def _open_shm_files() -> set[str]:
    """Paths under /dev/shm that some live process has open or mapped.

    Each descriptor and each process's maps are read on their own: a descriptor closed between
    the listing and its readlink (any process opening and closing files, such as a node starting
    up) used to skip the whole process, maps included, so its live port looked unowned (2026-12-16:
    a restarted planner_node's port segment and mutex were deleted and it never heard a request)."""
    in_use: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            fds = list((proc / "fd").iterdir())
        except OSError:
            fds = []
        for fd in fds:
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("/dev/shm/"):
                in_use.add(target)
        try:
            maps = (proc / "maps").read_text()
        except (OSError, ValueError):
            continue
        for line in maps.splitlines():
            if "/dev/shm/" in line:
                in_use.add(line[line.index("/dev/shm/") :].split(" (deleted)")[0])
    return in_use


def _shm_family(name: str) -> str:
    """The Fast DDS object a /dev/shm file belongs to: 'fastrtps_port7021' for the port's segment,
    its lock files ('_el', '_sl') and its mutex ('sem.fastrtps_port7021_mutex')."""
    name = name.removeprefix("sem.")
    for suffix in ("_mutex", "_el", "_sl"):
        name = name.removesuffix(suffix)
    return name


def _semaphore_value(path: Path) -> int | None:
    """The count of a POSIX named semaphore file (glibc on 64-bit Linux: the first 32-bit word of
    ``struct new_sem``); None when it cannot be read."""
    try:
        head = path.read_bytes()[:4]
    except OSError:
        return None
    return int.from_bytes(head, "little") if len(head) == 4 else None


MIN_SHM_AGE_S = 5.0  # a shared-memory object with a file younger than this is being created: never stale


def stale_shm_files(min_age_s: float = MIN_SHM_AGE_S) -> list[Path]:
    """Fast DDS shared-memory files of objects whose owner is gone (what a killed process leaves).

    A port or segment is owned by the participant that holds its listener lock (``..._el``) open;
    writers to it map the segment too, so "mapped by someone" does not mean alive. A port's named
    mutex (``sem.fastrtps_portN_mutex``) is open only while a participant opens the port, so alone
    it looks free even when the port is alive: deleting it (the clean-up did until 2026-12-16, at
    every bring-up and every node restart) lost the service replies of a client started before a
    bring-up. So:

    - files of an object whose listener lock is held are kept, except a mutex left locked (count
      0) that no live process has open: its locker died in the few microseconds it holds it, and
      the port could never be opened again;
    - of the other objects (a killed node's port), every file nobody has open or mapped goes;
    - an object with a file modified less than ``min_age_s`` ago is kept whole: a participant
      creates its segment, mutex and lock one after the other, and in between the object looks
      unowned. The files are listed before the live processes are scanned, so a file created
      during the scan is not judged on a scan that predates it.
    """
    now = time.time()
    candidates, young = [], set()
    for pattern in SHM_PATTERNS:
        for path in SHM_DIR.glob(pattern):
            try:
                modified = path.stat().st_mtime
            except OSError:
                continue  # gone already
            candidates.append(path)
            if now - modified < min_age_s:
                young.add(_shm_family(path.name))
    in_use = _open_shm_files()
    names = {Path(path).name for path in in_use}
    owned = {_shm_family(n) for n in names if n.endswith("_el")}
    stale = []
    for path in candidates:
        family = _shm_family(path.name)
        if str(path) in in_use or family in young:
            continue
        stuck = path.name.endswith("_mutex") and _semaphore_value(path) == 0
        if family not in owned or stuck:
            stale.append(path)
    return stale


def remove_stale_shm_files(min_age_s: float = MIN_SHM_AGE_S) -> list[str]:
    """Delete the files ``stale_shm_files`` names; return their names."""
    removed = []
    for path in stale_shm_files(min_age_s):
        try:
            path.unlink()
            removed.append(path.name)
        except OSError:
            pass
    return removed


@dataclass
class NodeProcess:
    """One node process: command line, log file, and its Popen handle once started."""

    name: str
    command: list[str]
    env: dict[str, str]
    log_path: Path
    popen: subprocess.Popen | None = field(default=None, repr=False)

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "ab")  # noqa: SIM115 - owned by the child for its lifetime
        self.popen = subprocess.Popen(
            self.command, env=self.env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        log.close()
        LOG.info("started %s (pid %d): %s", self.name, self.popen.pid, " ".join(self.command))

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    def returncode(self) -> int | None:
        """Exit code if the process has ended, else None."""
        return self.popen.poll() if self.popen else None

    def is_running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def stop(self, sigint_timeout_s: float = 5.0, sigterm_timeout_s: float = 3.0) -> int | None:
        """Stop the process group: SIGINT, then SIGTERM, then SIGKILL. Returns the exit code."""
        if self.popen is None:
            return None
        steps = ((signal.SIGINT, sigint_timeout_s), (signal.SIGTERM, sigterm_timeout_s), (signal.SIGKILL, 5.0))
        for sig, timeout in steps:
            if self.popen.poll() is not None:
                break
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                LOG.warning("%s did not exit after %s; escalating", self.name, signal.Signals(sig).name)
        # Reap anything left in the group (children of the node).
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return self.popen.wait()


def wait_until(predicate, timeout_s: float, poll_s: float = 0.02) -> bool:
    """Poll ``predicate`` until it returns true or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return bool(predicate())


@dataclass(frozen=True)
class RestartPolicy:
    """When a node that died is started again.

    The k-th restart of a node (k = 1, 2, ...) waits ``min(backoff_initial_s * backoff_factor **
    (k - 1), backoff_max_s)`` seconds after the death was seen; after ``max_restarts`` restarts the
    node is given up (``max_restarts = 0``: fail fast, the first death stops the graph).
    """

    max_restarts: int = 5
    backoff_initial_s: float = 0.5
    backoff_factor: float = 2.0
    backoff_max_s: float = 10.0

    def delay_s(self, restart_number: int) -> float:
        """Seconds to wait before restart number ``restart_number`` (from 1)."""
        return min(self.backoff_initial_s * self.backoff_factor ** max(0, restart_number - 1), self.backoff_max_s)


RUNNING, RESTARTING, FAILED = "running", "restarting", "failed"


@dataclass
class NodeHealth:
    """What the supervisor knows of one node: state (running / restarting / failed), restarts
    done, the exit code of its last death, and when the pending restart is due (monotonic s)."""

    name: str
    state: str = RUNNING
    restarts: int = 0
    last_exit_code: int | None = None
    restart_due_s: float | None = None
    pid: int | None = None


class RestartSupervisor:
    """The restart decisions, without processes (the bring-up applies them).

    ``observe(name, running, exit_code, now_s)`` -> "restart" when a pending restart is due now,
    "give_up" when a node died with no restart left (once), else None. A death schedules a restart
    after the policy's backoff; the caller reports ``restarted(name, pid)`` or ``restart_failed``.
    """

    def __init__(self, names, policy: RestartPolicy = RestartPolicy()):
        self.policy = policy
        self.health = {name: NodeHealth(name) for name in names}

    def observe(self, name: str, running: bool, exit_code: int | None, now_s: float) -> str | None:
        h = self.health[name]
        if h.state == RUNNING and not running:
            h.last_exit_code = exit_code
            if h.restarts >= self.policy.max_restarts:
                h.state = FAILED
                return "give_up"
            h.state, h.restart_due_s = RESTARTING, now_s + self.policy.delay_s(h.restarts + 1)
            return None
        if h.state == RESTARTING and h.restart_due_s is not None and now_s >= h.restart_due_s:
            return "restart"
        return None

    def restarted(self, name: str, pid: int | None) -> None:
        h = self.health[name]
        h.restarts += 1
        h.state, h.restart_due_s, h.pid = RUNNING, None, pid

    def restart_failed(self, name: str, now_s: float) -> bool:
        """A restart attempt did not come up: counts as a restart; True when another is scheduled."""
        h = self.health[name]
        h.restarts += 1
        if h.restarts >= self.policy.max_restarts:
            h.state, h.restart_due_s = FAILED, None
            return False
        h.restart_due_s = now_s + self.policy.delay_s(h.restarts + 1)
        return True

    def failed(self) -> list[str]:
        return [h.name for h in self.health.values() if h.state == FAILED]
