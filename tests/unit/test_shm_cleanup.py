"""Fast DDS shared-memory clean-up (process_supervision.remove_stale_shm_files) spares live ports."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from od_grasp_planner.ros.process_supervision import MIN_SHM_AGE_S, _shm_family, remove_stale_shm_files, stale_shm_files

SHM = Path("/dev/shm")


def _age(*paths: Path, seconds: float = 60.0) -> None:
    """Files made ``seconds`` ago (the clean-up spares what is being created)."""
    then = time.time() - seconds
    for path in paths:
        os.utime(path, (then, then))


def test_a_port_its_lock_files_and_its_mutex_are_one_family():
    names = ["fastrtps_port99931", "fastrtps_port99931_el", "fastrtps_port99931_sl", "sem.fastrtps_port99931_mutex"]
    assert {_shm_family(n) for n in names} == {"fastrtps_port99931"}
    assert _shm_family("fastrtps_3449e520ff38792f_el") == "fastrtps_3449e520ff38792f"


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_the_mutex_of_a_live_port_survives_and_a_dead_port_goes():
    # Regression: the mutex of a live port is open only while the port is opened, so it looked
    # stale; a bring-up deleted it, and service replies to a client started earlier never arrived.
    # A mutex left locked by a process killed while opening a live port is stuck for good: it goes.
    pid = os.getpid() % 10000
    live, stuck, dead = (f"fastrtps_port9{pid:04d}{k}" for k in (1, 3, 2))
    files = [SHM / f"{port}{suffix}" for port in (live, stuck, dead) for suffix in ("", "_el")]
    for f in files:
        f.write_bytes(b"x")
    mutexes = {port: SHM / f"sem.{port}_mutex" for port in (live, stuck, dead)}
    for port, mutex in mutexes.items():  # glibc's struct new_sem: the count first (1 = free, 0 = locked)
        mutex.write_bytes((0 if port == stuck else 1).to_bytes(8, "little") + bytes(24))
    _age(*files, *mutexes.values())
    owners = [open(SHM / f"{port}_el", "rb") for port in (live, stuck)]  # noqa: SIM115 - the owners' listener locks
    writer = open(SHM / dead, "rb")  # noqa: SIM115 - a writer still maps the dead port's segment
    try:
        removed = set(remove_stale_shm_files())
        assert all((SHM / n).exists() for n in (live, f"{live}_el", f"sem.{live}_mutex", stuck, f"{stuck}_el"))
        assert f"sem.{stuck}_mutex" in removed and f"sem.{live}_mutex" not in removed
        assert {f"{dead}_el", f"sem.{dead}_mutex"} <= removed  # the owner is gone: its lock and mutex go
        assert (SHM / dead).exists()  # what a live process has open stays
    finally:
        for f in (*owners, writer):
            f.close()
        for f in (*files, *mutexes.values()):
            f.unlink(missing_ok=True)


# A node's port: the segment mapped and the listener lock held, made after the node's first 50 files;
# then the node opens and closes files on 3 threads (a Python node starting up, or any busy one).
_BUSY_OWNER = """
import mmap, sys, threading
first = [open("/proc/self/stat") for _ in range(50)]
segment = open(sys.argv[1], "r+b")
mapped = mmap.mmap(segment.fileno(), 0)
segment.close()
lock = open(sys.argv[1] + "_el", "rb")
for f in first:
    f.close()  # the churn below reuses these lower descriptor numbers, listed before the port's

def churn():
    while True:
        files = [open("/proc/self/stat") for _ in range(50)]
        for f in files:
            f.close()

for _ in range(3):
    threading.Thread(target=churn, daemon=True).start()
print("ready", flush=True)
threading.Event().wait()
"""


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_a_live_port_whose_owner_opens_and_closes_files_is_never_stale():
    """Regression (soak, 2026-12-16): a descriptor closed between the listing of a process's fds and
    its readlink skipped the whole process, maps included; a live port then looked unowned and its
    segment and mutex were deleted: the restarted planner_node never heard another request.
    Measured with this owner: 22 of 100 scans called its port stale."""
    port = f"fastrtps_port8{os.getpid() % 10000:04d}7"
    files = [SHM / port, SHM / f"{port}_el", SHM / f"sem.{port}_mutex"]
    files[0].write_bytes(bytes(4096))
    files[1].write_bytes(b"")
    files[2].write_bytes((1).to_bytes(8, "little") + bytes(24))
    _age(*files)
    owner = subprocess.Popen([sys.executable, "-c", _BUSY_OWNER, str(files[0])], stdout=subprocess.PIPE, text=True)
    try:
        assert owner.stdout.readline().strip() == "ready"
        judged_stale = sum(any(p.name.startswith(port) for p in stale_shm_files()) for _ in range(60))
        assert judged_stale == 0, f"the live port was called stale in {judged_stale} of 60 scans"
    finally:
        owner.kill()
        owner.wait()
        for f in files:
            f.unlink(missing_ok=True)


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_an_object_being_created_is_kept_whole():
    """A participant creates a port's mutex, segment and listener lock one after the other; in
    between the port looks unowned. A family with a file younger than MIN_SHM_AGE_S is kept."""
    port = f"fastrtps_port7{os.getpid() % 10000:04d}5"
    files = [SHM / f"sem.{port}_mutex", SHM / port]  # the lock is not there yet
    for f in files:
        f.write_bytes(b"x")
    try:
        _age(files[0])  # one file old, the other just made: the family is kept
        assert not any(p.name.startswith(("sem." + port, port)) for p in stale_shm_files())
        _age(files[1], seconds=MIN_SHM_AGE_S + 1.0)  # nobody took it up: a dead owner's, it goes
        assert set(remove_stale_shm_files()) >= {f.name for f in files}
    finally:
        for f in files:
            f.unlink(missing_ok=True)
