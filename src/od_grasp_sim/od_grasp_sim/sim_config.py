"""Simulation parameters from config/sim.yaml: world, camera, robot backend and random drops.

The defaults live in the core dataclasses (WorldParams here, CameraParams, KinectV1Params,
BackendConfig, DropParams); the YAML overrides any subset, section by section. Units are in the field names or
the dataclass docstrings (metres, seconds, newtons, degrees for the camera field of view).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.resources import read_config_yaml
from od_grasp_sim.bullet_world import BulletWorld
from od_grasp_sim.depth_camera import CameraParams, DepthCamera
from od_grasp_sim.depth_noise import KinectV1Params
from od_grasp_sim.execution import BackendConfig
from od_grasp_sim.scene_generation import DropParams


class SimConfigError(ValueError):
    """A sim.yaml that does not describe valid parameters (every problem listed)."""


@dataclass(frozen=True)
class WorldParams:
    """BulletWorld construction: physics step (s), solver iterations, seed, GUI."""

    time_step_s: float = 1.0 / 240.0
    solver_iterations: int = 100
    seed: int = 0
    gui: bool = False


@dataclass(frozen=True)
class SecondCameraParams:
    """A second fixed depth camera for hidden objects: its own pose (world frame, metres), the rest
    (image, range, model, noise) as ``camera``; its noise generator is seeded with the first
    camera's seed + ``seed_offset``. ``enabled``: sim_node publishes it on /camera2/depth/points;
    od-perception-eval ``--second-view`` and od-bench ``--observe perception_two_views`` render it
    whatever ``enabled`` says."""

    enabled: bool = False
    eye: tuple[float, float, float] = (0.65, -0.6, 0.75)
    target: tuple[float, float, float] = (0.65, 0.0, 0.05)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    seed_offset: int = 1

    def __post_init__(self) -> None:
        CameraParams(eye=self.eye, target=self.target, up=self.up)  # the same checks as the first camera's


@dataclass(frozen=True)
class SimConfig:
    """All simulation parameters."""

    world: WorldParams = field(default_factory=WorldParams)
    camera: CameraParams = field(default_factory=CameraParams)
    second_camera: SecondCameraParams = field(default_factory=SecondCameraParams)
    kinect_v1: KinectV1Params = field(default_factory=KinectV1Params)
    backend: BackendConfig = field(default_factory=BackendConfig)
    drop: DropParams = field(default_factory=DropParams)

    def make_world(self, catalogue: Catalogue, with_robot: bool = True) -> BulletWorld:
        """A BulletWorld built with these world parameters."""
        w = self.world
        return BulletWorld(catalogue, gui=w.gui, time_step=w.time_step_s, seed=w.seed, with_robot=with_robot,
                           solver_iterations=w.solver_iterations)

    def make_camera(self, **overrides) -> DepthCamera:
        """The depth camera of these parameters (``overrides``: CameraParams fields, e.g. model="ideal")."""
        return DepthCamera(dataclasses.replace(self.camera, **overrides), self.kinect_v1)

    def make_second_camera(self, **overrides) -> DepthCamera:
        """The second camera (``second_camera``'s pose, ``camera``'s other parameters; ``overrides``:
        CameraParams fields, e.g. model="ideal", seed=...; its seed is then offset too)."""
        c = self.second_camera
        first = dataclasses.replace(self.camera, **overrides)
        return DepthCamera(dataclasses.replace(first, eye=c.eye, target=c.target, up=c.up,
                                               seed=first.seed + c.seed_offset), self.kinect_v1)


_SECTIONS = {"world": WorldParams, "camera": CameraParams, "second_camera": SecondCameraParams,
             "kinect_v1": KinectV1Params, "backend": BackendConfig, "drop": DropParams}


def _coerce(default: object, value: object, allow_none: bool) -> tuple[object, str]:
    """``value`` converted to the default's type, or an error message."""
    if value is None:
        return (None, "") if allow_none else (None, "must not be null")
    if isinstance(default, tuple):
        ok = isinstance(value, list) and len(value) == len(default)
        ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        return (tuple(float(v) for v in value), "") if ok else (None, f"expected {len(default)} numbers, got {value!r}")
    if isinstance(default, bool) or isinstance(value, bool):
        same = isinstance(default, bool) and isinstance(value, bool)
        return (value, "") if same else (None, f"expected {type(default).__name__}, got {value!r}")
    if isinstance(default, int):
        return (value, "") if isinstance(value, int) else (None, f"expected an integer, got {value!r}")
    if isinstance(default, float):
        return (float(value), "") if isinstance(value, (int, float)) else (None, f"expected a number, got {value!r}")
    if isinstance(default, str):
        return (value, "") if isinstance(value, str) else (None, f"expected a string, got {value!r}")
    return value, ""


def _section(cls, values: object, name: str, problems: list[str]):
    if values is None:
        return cls()
    if not isinstance(values, dict):
        problems.append(f"'{name}' must be a mapping, got {type(values).__name__}")
        return cls()
    fields = {f.name: f for f in dataclasses.fields(cls)}
    defaults = cls()
    kwargs = {}
    for key, value in values.items():
        if key not in fields:
            problems.append(f"{name}.{key}: unknown parameter (known: {', '.join(fields)})")
            continue
        converted, error = _coerce(getattr(defaults, key), value, "None" in str(fields[key].type))
        if error:
            problems.append(f"{name}.{key}: {error}")
        else:
            kwargs[key] = converted
    try:
        return cls(**kwargs)
    except ValueError as exc:
        problems.append(f"{name}: {exc}")
        return cls()


def parse_sim_config(data: object, source: str = "<sim config>") -> SimConfig:
    """Validate a parsed YAML document; raise SimConfigError listing every problem."""
    problems: list[str] = []
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SimConfigError(f"{source}: expected a mapping with sections {', '.join(_SECTIONS)}")
    for key in data:
        if key not in _SECTIONS:
            problems.append(f"unknown section '{key}' (known: {', '.join(_SECTIONS)})")
    parts = {name: _section(cls, data.get(name), name, problems) for name, cls in _SECTIONS.items()}
    if problems:
        raise SimConfigError(f"{source}: " + "; ".join(problems))
    return SimConfig(**parts)


def load_sim_config(path: str | Path | None = None) -> SimConfig:
    """Load config/sim.yaml (default: this package's) into a SimConfig."""
    data, path = read_config_yaml(path, "od_grasp_sim", "sim.yaml", SimConfigError, "simulation config")
    return parse_sim_config(data, str(path))
