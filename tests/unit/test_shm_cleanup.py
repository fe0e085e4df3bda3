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
    # Regression: the mutex of a live port is open only while a message is pushed, so it looked
    # stale; a bring-up deleted it and every later writer failed to open that port
    # ("open_and_lock_file failed"): service replies to a client started earlier never arrived.
    pid = os.getpid() % 10000
    live, dead = f"fastrtps_port9{pid:04d}1", f"fastrtps_port9{pid:04d}2"
    files = [SHM / live, SHM / f"{live}_el", SHM / f"sem.{live}_mutex", SHM / dead, SHM / f"{dead}_el",
             SHM / f"sem.{dead}_mutex"]
    for f in files:
        f.write_bytes(b"x")
    owner = open(SHM / f"{live}_el", "rb")  # noqa: SIM115 - the live port's listener lock, as its owner holds it
    writer = open(SHM / dead, "rb")  # noqa: SIM115 - a writer still maps the dead port's segment
    try:
        removed = set(remove_stale_shm_files())
        assert all((SHM / n).exists() for n in (live, f"{live}_el", f"sem.{live}_mutex"))
        assert {f"{dead}_el", f"sem.{dead}_mutex"} <= removed  # the owner is gone: its lock and mutex go
        assert (SHM / dead).exists()  # what a live process has open stays
    finally:
        owner.close()
        writer.close()
        for f in files:
            f.unlink(missing_ok=True)
