"""Fast DDS shared-memory clean-up (process_supervision.remove_stale_shm_files) spares live ports."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from od_grasp_planner.ros.process_supervision import _shm_family, remove_stale_shm_files

SHM = Path("/dev/shm")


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
