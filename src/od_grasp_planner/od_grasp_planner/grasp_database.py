"""Offline grasp database: per-object parallel-gripper grasps sampled on the object's skeleton.

After Zhao et al. 2021 (Algorithm 1 in spirit). For each object (object frame, metres, radians):
1. Grasp centres on the skeleton: a cylinder's axis, a box's three centre lines, points every
   ``skeleton_spacing_m`` from the centre out to the primitive's extent.
2. At each centre, stand-off directions s on a spherical grid about the object z axis (polar
   angles ``polar_angles_deg``; a ring at polar angle t has round(360 / azimuth_step_deg * sin t)
   equally spaced azimuths, so the grid is about equally dense); approach a = -s. [ours, issue 16]
   Polar angles every 22.5 degrees and azimuths every 15 (122 directions; 45 and 30 before, 30
   directions): the coarser grid lacked the approaches tilted, leaning and lying objects need
   near the middle of the table (a thin can lying at x 0.64 m is reached from 15 degrees off
   vertical, not 0 or 30; a box leaning on a cube from 45 degrees between its faces; a cube from
   22.5 degrees below horizontal), found with the failure taxonomy's dense grid.
3. Roll about the approach every ``roll_step_deg`` in [0, 180) (a parallel gripper is symmetric
   under a half turn). Roll 0 closes along ``normalize(a x z)`` (horizontal for side grasps).
4. Depth: the tip frame sits ``depth`` back from the centre along the approach, for each of
   ``depths_m`` (lets low or lying objects be grasped without the fingertips reaching the table).
5. Opening = 2 (h(y) + |p.y|) + clearance, h the object's support function along the closing axis
   y and p the tip position: the object fits between the open pads. Rejected beyond MAX_OPENING_M.
6. Rejected when the palm or a finger box (robot_description.gripper_boxes at that opening)
   overlaps the object (exact tests, grasp_stability).
7. Rejected when the stability metric (grasp_stability.grasp_quality) is below ``min_quality`` (Mt).
A stored grasp is ``object_from_grasp``: the tip frame at the grasp (x approach, y closing).
Approach classes, with a in the object frame: ``top`` when |a.z| >= cos 10 deg (along the cylinder
axis / box z), ``side`` when |a.z| <= sin 10 deg, ``tilted`` otherwise.

Results are cached as npz files named ``<object>-<key>.npz``, the key hashing the object's
geometry, the parameters, the gripper model and GENERATOR_VERSION.

Objects outside the catalogue ([ours], issue 18): ``for_object`` of a primitive name
(object_catalogue: a box or cylinder sized in whole millimetres, e.g. fitted by perception)
generates that model's grasps with the same steps and parameters on first use, keeps them in
memory by shape and size (the tag and mass do not change grasps) and caches them on disk as
``primitive-<shape>-<size>mm-<key>.npz``. Generation is deterministic (no random draws), so the
same size gives the same grasps in every process.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from od_grasp_planner import robot_description as rd
from od_grasp_planner.grasp_stability import grasp_quality, gripper_overlaps_object
from od_grasp_planner.object_catalogue import Catalogue, ObjectModel, primitive_model
from od_grasp_planner.resources import package_data_path

LOG = logging.getLogger(__name__)
GENERATOR_VERSION = 4  # 4: ring azimuth counts rounded to multiples of 4
APPROACH_CLASSES = ("side", "top", "tilted")
_CLASS_TOLERANCE_RAD = np.deg2rad(10.0)
_GRIPPER_CLOSED = rd.gripper_boxes(0.0)
_GRIPPER_OPEN = rd.gripper_boxes(rd.MAX_OPENING_M)


class UnknownObjectError(KeyError, ValueError):
    """An object name the database has no grasps for."""


@dataclass(frozen=True)
class GraspDatabaseParams:
    """Grasp sampling parameters (defaults = config/grasp_database.yaml). Units in the names."""

    skeleton_spacing_m: float = 0.03
    polar_angles_deg: tuple[float, ...] = (0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0)
    azimuth_step_deg: float = 15.0
    roll_step_deg: float = 45.0
    depths_m: tuple[float, ...] = (0.0, 0.03)
    clearance_m: float = 0.02
    min_quality: float = 0.75
    contact_tolerance_m: float = 0.002
    pad_samples: tuple[int, int] = (15, 7)
    min_contact_area_m2: float = 1.5e-4

    def __post_init__(self) -> None:
        object.__setattr__(self, "polar_angles_deg", tuple(float(v) for v in self.polar_angles_deg))
        object.__setattr__(self, "depths_m", tuple(float(v) for v in self.depths_m))
        object.__setattr__(self, "pad_samples", tuple(int(v) for v in self.pad_samples))
        problems = []
        positive = ("skeleton_spacing_m", "azimuth_step_deg", "roll_step_deg", "contact_tolerance_m",
                    "min_contact_area_m2")
        for name in positive:
            if not float(getattr(self, name)) > 0:
                problems.append(f"{name} must be positive, got {getattr(self, name)!r}")
        if not self.polar_angles_deg or any(not 0.0 <= v <= 180.0 for v in self.polar_angles_deg):
            problems.append(f"polar_angles_deg must be a non-empty list within [0, 180], got {self.polar_angles_deg!r}")
        if not self.depths_m or any(v < 0 for v in self.depths_m):
            problems.append(f"depths_m must be a non-empty list of non-negative values, got {self.depths_m!r}")
        if self.clearance_m < 0:
            problems.append(f"clearance_m must be non-negative, got {self.clearance_m!r}")
        if not 0.0 <= self.min_quality <= 1.0:
            problems.append(f"min_quality must lie in [0, 1], got {self.min_quality!r}")
        if len(self.pad_samples) != 2 or min(self.pad_samples) < 2:
            problems.append(f"pad_samples must be two integers >= 2, got {self.pad_samples!r}")
        if problems:
            raise ValueError("invalid grasp database parameters: " + "; ".join(problems))


def denser_params(params: GraspDatabaseParams, halvings: int = 1) -> GraspDatabaseParams:
    """The same sampling with the polar, azimuth and roll steps halved ``halvings`` times: each
    halving doubles the three grids (midpoints inserted between consecutive polar angles), about
    8x the hypotheses (the failure taxonomy's dense grid; 30 -> 122 stand-off directions, 4 -> 8
    rolls from the grid before issue 16). Skeleton spacing and depths are kept."""
    polar = list(params.polar_angles_deg)
    azimuth, roll = params.azimuth_step_deg, params.roll_step_deg
    for _ in range(halvings):
        polar = sorted(set(polar) | {(a + b) / 2 for a, b in zip(polar, polar[1:], strict=False)})
        azimuth, roll = azimuth / 2, roll / 2
    return dataclasses.replace(params, polar_angles_deg=tuple(polar), azimuth_step_deg=azimuth, roll_step_deg=roll)


def load_grasp_database_params(path: str | Path | None = None) -> GraspDatabaseParams:
    """Read the ``grasp_database`` section of a YAML file (default: config/grasp_database.yaml).

    Raises:
        ValueError: unreadable file, unknown keys or invalid values (every problem listed).
    """
    path = Path(path) if path is not None else package_data_path("od_grasp_planner", "config", "grasp_database.yaml")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read grasp database parameters: {exc}") from exc
    section = data.get("grasp_database") if isinstance(data, dict) else None
    if not isinstance(section, dict):
        raise ValueError(f"{path}: expected a mapping under 'grasp_database'")
    known = {f.name for f in dataclasses.fields(GraspDatabaseParams)}
    unknown = sorted(set(section) - known)
    if unknown:
        raise ValueError(f"{path}: unknown grasp database parameters {unknown}; known: {sorted(known)}")
    try:
        return GraspDatabaseParams(**section)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from exc


@dataclass(frozen=True, eq=False)
class GraspSet:
    """The grasps of one object, all in the object frame.

    Attributes:
        object_name: catalogue name.
        object_from_grasp: (K, 4, 4) tip frames at the grasp (x approach, y closing), metres.
        opening_m: (K,) pad distance before closing, metres.
        roll_rad: (K,) roll about the approach, radians.
        quality: (K,) stability metric in [min_quality, 1].
        approach_class: (K,) str, one of ``side``, ``top``, ``tilted``.
    """

    object_name: str
    object_from_grasp: np.ndarray
    opening_m: np.ndarray
    roll_rad: np.ndarray
    quality: np.ndarray
    approach_class: np.ndarray

    def __post_init__(self) -> None:
        k = len(self.opening_m)
        shaped = self.object_from_grasp.shape == (k, 4, 4)
        if not shaped or any(len(a) != k for a in (self.roll_rad, self.quality, self.approach_class)):
            raise ValueError(f"grasp set {self.object_name!r}: arrays must share their first dimension K = {k}")

    def __len__(self) -> int:
        return len(self.opening_m)

    def class_counts(self) -> dict[str, int]:
        """Number of grasps per approach class."""
        return {c: int(np.sum(self.approach_class == c)) for c in APPROACH_CLASSES}


def skeleton_points(model: ObjectModel, spacing_m: float) -> np.ndarray:
    """(C, 3) grasp centres on the skeleton (object frame, metres): cylinder axis, box centre lines."""
    axes = [2] if model.shape == "cylinder" else [0, 1, 2]
    points = [np.zeros(3)]
    for axis in axes:
        half = model.half_extents[axis]
        for k in range(1, int(np.floor(half / spacing_m + 1e-9)) + 1):
            for sign in (-1.0, 1.0):
                p = np.zeros(3)
                p[axis] = sign * k * spacing_m
                points.append(p)
    return np.array(points)


def standoff_directions(polar_angles_deg: tuple[float, ...], azimuth_step_deg: float) -> np.ndarray:
    """(D, 3) unit stand-off directions (object frame) on the spherical grid; the poles once each.

    A ring at polar angle t gets n = 360 / azimuth_step_deg * sin t azimuths rounded to a multiple
    of 4 (to the nearest integer, at least one, below 4), so the grid is about equally dense over
    the sphere and every ring holds the four directions facing a box's sides: 12 at the equator and
    8 at 45 degrees for 30; 24, 16 and 8 at 90, 45 and 22.5 degrees for 15.
    """
    dirs = []
    for polar in np.deg2rad(polar_angles_deg):
        n = 360.0 / azimuth_step_deg * np.sin(polar)
        count = int(round(n)) if n < 4 else 4 * int(round(n / 4))
        if count < 1:
            dirs.append([0.0, 0.0, 1.0 if np.cos(polar) > 0 else -1.0])
            continue
        for az in np.arange(count) * (2 * np.pi / count):
            dirs.append([np.sin(polar) * np.cos(az), np.sin(polar) * np.sin(az), np.cos(polar)])
    return np.array(dirs)


def grasp_rotations(approach: np.ndarray, roll_rad: np.ndarray) -> np.ndarray:
    """(D, R, 3, 3) tip rotations: x = approach (D, 3), y = closing axis rolled by roll_rad (R,) from a x z."""
    a = approach / np.linalg.norm(approach, axis=-1, keepdims=True)
    ref = np.where(np.abs(a[:, 2:3]) < 0.999, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    y0 = np.cross(a, ref)
    y0 /= np.linalg.norm(y0, axis=-1, keepdims=True)
    z0 = np.cross(a, y0)
    c, s = np.cos(roll_rad)[None, :, None], np.sin(roll_rad)[None, :, None]
    y = c * y0[:, None, :] + s * z0[:, None, :]
    x = np.broadcast_to(a[:, None, :], y.shape)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def support_half_width(model: ObjectModel, directions: np.ndarray) -> np.ndarray:
    """(K,) support function h(u) = max over the object of p.u, for unit u (K, 3), metres."""
    h = np.asarray(model.half_extents)
    if model.shape == "box":
        return np.abs(directions) @ h
    uz = np.abs(directions[:, 2])
    return model.radius * np.sqrt(np.clip(1.0 - uz * uz, 0.0, 1.0)) + h[2] * uz


def classify_approach(approach: np.ndarray) -> np.ndarray:
    """(K,) approach class per approach direction (K, 3) in the object frame (see module docstring)."""
    az = np.abs(approach[:, 2])
    side_or_tilted = np.where(az <= np.sin(_CLASS_TOLERANCE_RAD), "side", "tilted")
    return np.where(az >= np.cos(_CLASS_TOLERANCE_RAD), "top", side_or_tilted)


def gripper_boxes_batch(opening_m: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """robot_description.gripper_boxes for K openings at once: [(centres (K, 3), halves (K, 3))] x 3.

    The inner pad faces sit at +/- opening / 2, so each box centre is affine in the opening.
    """
    w = np.clip(np.asarray(opening_m, dtype=float), 0.0, rd.MAX_OPENING_M)
    out = []
    for (c0, h0), (c1, _) in zip(_GRIPPER_CLOSED, _GRIPPER_OPEN, strict=True):
        centres = c0 + (c1 - c0) * (w / rd.MAX_OPENING_M)[:, None]
        out.append((centres, np.broadcast_to(h0, centres.shape)))
    return out


def _gripper_collides(model: ObjectModel, object_from_grasp: np.ndarray, opening: np.ndarray) -> np.ndarray:
    rot, pos = object_from_grasp[:, :3, :3], object_from_grasp[:, :3, 3]
    collides = np.zeros(len(opening), dtype=bool)
    for local_c, half in gripper_boxes_batch(opening):
        centres = np.einsum("kij,kj->ki", rot, local_c) + pos
        collides |= gripper_overlaps_object(model.shape, np.asarray(model.half_extents), centres, rot, half)
    return collides


def generate_grasps(model: ObjectModel, params: GraspDatabaseParams | None = None) -> GraspSet:
    """Sample, check and score grasp hypotheses for one object (module docstring, steps 1-7).

    Args:
        model: the object (box or cylinder).
        params: sampling parameters; defaults when None.
    Returns:
        GraspSet in the object frame (possibly empty if nothing passes).
    """
    params = params or GraspDatabaseParams()
    centres = skeleton_points(model, params.skeleton_spacing_m)
    approach = -standoff_directions(params.polar_angles_deg, params.azimuth_step_deg)
    rolls = np.deg2rad(np.arange(0.0, 180.0 - 1e-9, params.roll_step_deg))
    rot = grasp_rotations(approach, rolls)  # (D, R, 3, 3)
    depths = np.asarray(params.depths_m)
    # Hypothesis order: centre, direction, depth, roll (innermost): the roll variants of one tip
    # position and approach stay adjacent, which obstruction analysis uses to share ray casts.
    n_c, n_d, n_e, n_r = len(centres), len(approach), len(depths), len(rolls)
    rot_k = np.broadcast_to(rot[None, :, None, :], (n_c, n_d, n_e, n_r, 3, 3)).reshape(-1, 3, 3)
    pos_k = (centres[:, None, None, None, :] - depths[None, None, :, None, None] * approach[None, :, None, None, :])
    pos_k = np.broadcast_to(pos_k, (n_c, n_d, n_e, n_r, 3)).reshape(-1, 3)
    roll_k = np.broadcast_to(rolls[None, None, None, :], (n_c, n_d, n_e, n_r)).ravel()
    closing = rot_k[:, :, 1]
    opening = 2.0 * (support_half_width(model, closing) + np.abs(np.sum(pos_k * closing, axis=1))) + params.clearance_m
    keep = opening <= rd.MAX_OPENING_M
    rot_k, pos_k, roll_k, opening = rot_k[keep], pos_k[keep], roll_k[keep], opening[keep]
    object_from_grasp = np.zeros((len(opening), 4, 4))
    object_from_grasp[:, :3, :3] = rot_k
    object_from_grasp[:, :3, 3] = pos_k
    object_from_grasp[:, 3, 3] = 1.0
    free = ~_gripper_collides(model, object_from_grasp, opening)
    object_from_grasp, opening, roll_k = object_from_grasp[free], opening[free], roll_k[free]
    quality = grasp_quality(
        model.shape, np.asarray(model.half_extents), object_from_grasp, opening,
        pad_half_length_m=rd.FINGERTIP_AHEAD_M, pad_half_width_m=rd.FINGER_WIDTH_M / 2,
        pad_samples=params.pad_samples, contact_tolerance_m=params.contact_tolerance_m,
        min_contact_area_m2=params.min_contact_area_m2,
    )
    good = quality >= params.min_quality
    return GraspSet(model.name, object_from_grasp[good], opening[good], roll_k[good], quality[good],
                    classify_approach(object_from_grasp[good, :3, 0]).astype("<U6"))


def cache_key(model: ObjectModel, params: GraspDatabaseParams) -> str:
    """Hash of everything a generated grasp set depends on (16 hex digits)."""
    gripper = [rd.MAX_OPENING_M, rd.FINGER_LENGTH_M, rd.FINGERTIP_AHEAD_M, rd.FINGER_THICKNESS_M, rd.FINGER_WIDTH_M,
               rd.PALM_HALF_Y_M, rd.PALM_HALF_Z_M, rd.TOOL_OFFSET_M]
    blob = json.dumps({"v": GENERATOR_VERSION, "shape": model.shape, "half": list(model.half_extents),
                       "params": dataclasses.asdict(params), "gripper": gripper}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def default_cache_dir() -> Path:
    """$OD_GRASP_CACHE, else ~/.cache/od_grasp."""
    env = os.environ.get("OD_GRASP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "od_grasp"


def _read_cached(path: Path, name: str) -> GraspSet | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            return GraspSet(name, data["object_from_grasp"], data["opening_m"], data["roll_rad"], data["quality"],
                            data["approach_class"].astype("<U6"))
    except (OSError, KeyError, ValueError) as exc:
        LOG.warning("ignoring unreadable grasp cache %s: %s", path, exc)
        return None


def _write_cached(path: Path, grasps: GraspSet) -> None:
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, object_from_grasp=grasps.object_from_grasp, opening_m=grasps.opening_m,
                     roll_rad=grasps.roll_rad, quality=grasps.quality, approach_class=grasps.approach_class)
        os.replace(tmp, path)  # atomic: concurrent readers see the old file or the new one
        tmp = None
    except OSError as exc:
        LOG.warning("cannot write grasp cache %s: %s", path, exc)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


class GraspDatabase:
    """Grasp sets by object name."""

    def __init__(self, sets: Mapping[str, GraspSet], params: GraspDatabaseParams | None = None,
                 cache_dir: str | Path | None = None):
        self._sets = dict(sets)
        self.params = params or GraspDatabaseParams()
        self.cache_dir = Path(cache_dir) if cache_dir is not None else None  # for primitives (None: default)
        self._primitive_sets: dict[tuple, GraspSet] = {}

    @classmethod
    def load(cls, catalogue: Catalogue, params: GraspDatabaseParams | None = None,
             cache_dir: str | Path | None = None) -> GraspDatabase:
        """Grasp sets for every catalogue object: read from the cache, or generated and cached.

        Args:
            catalogue: the known objects.
            params: sampling parameters (default: GraspDatabaseParams()).
            cache_dir: npz cache directory (default: default_cache_dir()).
        """
        params = params or GraspDatabaseParams()
        cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        sets: dict[str, GraspSet] = {}
        for model in catalogue:
            path = cache / f"{model.name}-{cache_key(model, params)}.npz"
            grasps = _read_cached(path, model.name) if path.exists() else None
            if grasps is None:
                grasps = generate_grasps(model, params)
                _write_cached(path, grasps)
            sets[model.name] = grasps
        return cls(sets, params, cache)

    @property
    def names(self) -> list[str]:
        return list(self._sets)

    def __contains__(self, name: object) -> bool:
        return name in self._sets

    def __len__(self) -> int:
        return len(self._sets)

    def for_object(self, name: str) -> GraspSet:
        """The grasps of ``name``; UnknownObjectError (a KeyError and ValueError) otherwise."""
        try:
            return self._sets[name]
        except KeyError:
            if (model := primitive_model(name)) is not None:
                return self.for_primitive(model)
            known = ", ".join(self._sets)
            raise UnknownObjectError(f"no grasps for object {name!r}; the database has: {known}, "
                                     f"or a primitive name") from None

    def for_primitive(self, model: ObjectModel) -> GraspSet:
        """The grasps of an object outside the catalogue (module docstring): generated once per
        shape and size in this process, read from or written to the disk cache."""
        key = (model.shape, tuple(round(h * 2e3) for h in model.half_extents))  # whole mm edges
        grasps = self._primitive_sets.get(key)
        if grasps is None:
            size = "x".join(str(v) for v in (key[1] if model.shape == "box" else key[1][1:]))
            cache = self.cache_dir if self.cache_dir is not None else default_cache_dir()
            path = cache / f"primitive-{model.shape}-{size}mm-{cache_key(model, self.params)}.npz"
            grasps = _read_cached(path, model.name) if path.exists() else None
            if grasps is None:
                grasps = generate_grasps(model, self.params)
                _write_cached(path, grasps)
            if len(self._primitive_sets) > 1000:
                self._primitive_sets.clear()
            self._primitive_sets[key] = grasps
        return grasps if grasps.object_name == model.name else dataclasses.replace(grasps, object_name=model.name)
