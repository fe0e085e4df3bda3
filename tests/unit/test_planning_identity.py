"""The speed work on the planning core keeps its results bit for bit (issue 15).

Digests (SHA-256) of every candidate field (poses as bytes), every OD value, the obstruction
matrices, T(P), the updated candidates and closing_region_clear's masks, as computed by the code of
474c1f2 (before this round of speed work), on the published scenes (skipped when ../shared is
absent) and on seeded random piles (6 objects, a third with unknown boxes; 20 objects, where the
matrix is checked against exact means instead: see that test).

The digests pin the floating-point results of this machine's numpy and OpenBLAS. A change that
alters any bit fails here; if numpy or OpenBLAS is upgraded and this fails, compare the new and the
old code in one process (old modules from ``git archive``) before renewing the digests.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from od_grasp_planner.candidates import closing_region_clear, select_candidates
from od_grasp_planner.core_benchmark import copied_catalogue, copied_database, random_pile
from od_grasp_planner.obstruction_analysis import analyse_obstruction
from od_grasp_planner.scene_files import Scene, load_scene_file
from tests.conftest import published_scene_files

# Where the digests were recorded: numpy's version and the SIMD targets its loops dispatch to
# (OpenBLAS picks its kernels by the same CPU features). Elsewhere the last bits may differ with no
# change of code, so the bit-for-bit tests skip and say why; the one-ulp test runs everywhere.
RECORDED_ON = ("2.4.6", ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR"))


def _platform() -> tuple[str, tuple[str, ...]]:
    return np.__version__, tuple(np.show_config(mode="dicts")["SIMD Extensions"]["found"])


bit_for_bit = pytest.mark.skipif(_platform() != RECORDED_ON, reason=(
    f"digests recorded with numpy {RECORDED_ON[0]} on SIMD {'/'.join(RECORDED_ON[1])}; here "
    f"{_platform()[0]} on {'/'.join(_platform()[1])}: compare old and new code in one process instead"))

PUBLISHED_DIGEST = "a5102d70896455e3347aea8d22c54f06ed8c1f443d1ae99e5fcebcefb2abddab"
RANDOM6_DIGEST = "e99ecaa6917eccb6027635525ef1639366bad524b89a165f421697e9e86e04bb"
RANDOM20_DIGEST = "50d13d966b766ce77df3e371989a756190c2b01b7e94a4a424059377070a90de"  # without the matrix


def _candidate_bytes(c) -> bytes:
    numbers = np.array([c.grasp_id, c.opening_m, c.roll_rad, c.quality, c.score, c.obstruction, c.approach_distance_m])
    return c.object_name.encode() + c.world_from_grasp.tobytes() + numbers.tobytes()


def _digest(scenes, catalogue, database, with_matrix: bool = True) -> str:
    h = hashlib.sha256()
    for scene in scenes:
        candidates = select_candidates(scene, catalogue, database)
        report = analyse_obstruction(scene, catalogue, candidates)
        for c in candidates:
            h.update(_candidate_bytes(c))
        for c in report.candidates:
            h.update(_candidate_bytes(c))
        arrays = [report.candidate_od, report.totals, closing_region_clear(report.candidates, scene, catalogue)]
        for array in [report.matrix] * with_matrix + arrays:
            h.update(np.ascontiguousarray(array).tobytes())
        h.update(repr((report.names, report.no_candidates, len(candidates))).encode())
    return h.hexdigest()


def _random6(catalogue, seed: int = 5) -> list[Scene]:
    rng = np.random.default_rng(seed)
    scenes = []
    for k in range(12):
        scene = random_pile(catalogue, rng)
        if k % 3 == 0:
            unknown = [(rng.uniform([0.55, -0.1, 0.52], [0.75, 0.1, 0.6]), rng.uniform(0.01, 0.05, 3))
                       for _ in range(2)]
            scene = Scene(scene.objects, unknown)
        scenes.append(scene)
    return scenes


@bit_for_bit
def test_published_scenes_give_todays_candidates_and_obstruction_bit_for_bit(catalogue, database):
    files = published_scene_files(3) + published_scene_files(4)
    scenes = [load_scene_file(p, catalogue) for p in files]
    assert _digest(scenes, catalogue, database) == PUBLISHED_DIGEST


@bit_for_bit
def test_random_piles_give_todays_candidates_and_obstruction_bit_for_bit(catalogue, database):
    assert _digest(_random6(catalogue), catalogue, database) == RANDOM6_DIGEST


@bit_for_bit
def test_twenty_object_piles_give_todays_candidates_and_obstruction_bit_for_bit(catalogue, database):
    """Candidates, OD, T(P) and the closing-region masks bit for bit. The matrix is not: 474c1f2's
    one BLAS product ran on two OpenBLAS threads at this size, and its last bits depended on the
    thread count (11 of 8400 entries, up to 2 units in the last place, between 1 and 2 threads);
    the product now runs in single-thread blocks, at most 7 units in the last place from 474c1f2's
    (20 piles), and the same whatever the thread count. Checked against exact means here."""
    catalogue20 = copied_catalogue(catalogue, 20)
    database20 = copied_database(database, catalogue20)
    rng = np.random.default_rng(3)
    scenes = [random_pile(catalogue20, rng, spread_xy_m=0.2) for _ in range(3)]
    assert _digest(scenes, catalogue20, database20, with_matrix=False) == RANDOM20_DIGEST
    for scene in scenes:
        report = analyse_obstruction(scene, catalogue20, select_candidates(scene, catalogue20, database20))
        owner = np.array([report.names.index(c.object_name) for c in report.candidates])
        for i in range(len(report.names)):
            rows = report.candidate_od[owner == i]
            exact = np.array([math.fsum(column) for column in rows.T]) / len(rows)
            assert np.all(np.abs(report.matrix[i] - exact) <= 8 * np.spacing(exact))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_digest_sees_a_one_ulp_change(catalogue, database, seed, monkeypatch):
    # The guard can fail: one OD value moved by one unit in the last place changes the digest.
    import od_grasp_planner.obstruction_analysis as oa

    scenes = _random6(catalogue, seed)[:2]
    before = _digest(scenes, catalogue, database)
    original = oa._pair_od

    def nudged(*args):
        od = original(*args)
        od[np.argmax(od)] = np.nextafter(od.max(), 2.0)
        return od

    monkeypatch.setattr(oa, "_pair_od", nudged)
    assert _digest(scenes, catalogue, database) != before
