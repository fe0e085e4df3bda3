"""Perception parameters (defaults here; config/perception.yaml mirrors them) and their loader.

Units are in the names: metres (_m), degrees (_deg), radians (_rad). The YAML file has the ROS 2
parameter form ``perception_node: {ros__parameters: {name: value}}``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from od_grasp_planner.resources import read_config_yaml

POSITION_PARAMS = ("camera_position_m", "projector_position_m", "second_camera_position_m",
                   "second_projector_position_m")  # (x, y, z) world frame, metres


class PerceptionConfigError(ValueError):
    """A perception parameter file with problems (every problem listed)."""


@dataclass(frozen=True)
class PerceptionParams:
    """Parameters of ``estimate_objects`` (see config/perception.yaml for what each one does)."""

    workspace_x_min_m: float = 0.40
    workspace_x_max_m: float = 0.90
    workspace_y_half_m: float = 0.25
    workspace_z_max_m: float = 0.50
    table_top_z_m: float = 0.02
    table_search_height_m: float = 0.015
    table_distance_m: float = 0.004
    table_min_inliers: int = 200
    table_max_tilt_deg: float = 10.0
    table_margin_m: float = 0.006
    require_table: bool = True
    min_cloud_points: int = 50
    max_cloud_points: int = 10_000_000
    max_workspace_points: int = 400_000
    voxel_m: float = 0.004
    normal_neighbours: int = 24
    segment_radius_m: float = 0.01
    segment_max_angle_deg: float = 20.0
    segment_max_variation: float = 0.08
    low_noise_table_rms_m: float = 0.0008
    low_noise_normal_neighbours: int = 12
    low_noise_segment_max_variation: float = 0.05
    segment_min_points: int = 15
    model_spacing_m: float = 0.004
    radius_tolerance_m: float = 0.006
    length_slack_m: float = 0.015
    hypotheses_per_model: int = 2
    inlier_distance_m: float = 0.004
    explained_distance_m: float = 0.008
    visibility_cell_rad: float = 0.003
    visibility_tolerance_m: float = 0.006
    visibility_slack_cells: int = 1
    violation_weight: float = 1.5
    unobserved_is_free: bool = False
    unobserved_weight: float = 1.0
    min_inliers: int = 30
    min_elongated_face_fraction: float = 0.67
    min_fitness: float = 0.80
    max_inlier_rmse_m: float = 0.003
    global_registration_fallback: bool = False
    global_registration_iterations: int = 20000
    unknown_cluster_eps_m: float = 0.01
    unknown_min_points: int = 40
    unknown_extend_to_table: bool = True
    unknown_fit_primitives: bool = False
    worker_threads: int = 2
    max_camera_pose_age_s: float = 1.0
    max_view_offset_s: float = 0.5
    camera_position_m: tuple[float, float, float] = (0.25, 0.0, 0.85)
    projector_position_m: tuple[float, float, float] = (0.25, -0.075, 0.85)
    second_camera_position_m: tuple[float, float, float] = (0.65, -0.6, 0.75)
    second_projector_position_m: tuple[float, float, float] = (0.725, -0.6, 0.75)

    def __post_init__(self) -> None:
        problems = validate_params(self)
        if problems:
            raise PerceptionConfigError("invalid perception parameters: " + "; ".join(problems))


def validate_params(params: PerceptionParams) -> list[str]:
    """Every problem with ``params`` as a sentence (empty list when valid)."""
    problems = []
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if f.name in POSITION_PARAMS:
            if len(value) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
                problems.append(f"{f.name} must be three finite numbers, got {value!r}")
            continue
        if f.type in ("bool", bool):
            if not isinstance(value, bool):
                problems.append(f"{f.name} must be true or false, got {value!r}")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            problems.append(f"{f.name} must be a finite number, got {value!r}")
            continue
        if f.type in ("int", int) and not float(value).is_integer():
            problems.append(f"{f.name} must be an integer, got {value!r}")
        if f.name not in ("workspace_x_min_m", "table_top_z_m", "unobserved_weight", "visibility_slack_cells") \
                and value <= 0:
            problems.append(f"{f.name} must be positive, got {value!r}")
    if not problems and params.visibility_slack_cells < 0:
        problems.append(f"visibility_slack_cells must not be negative, got {params.visibility_slack_cells!r}")
    if not problems and not 0 <= params.unobserved_weight <= 1:
        problems.append(f"unobserved_weight must be within [0, 1], got {params.unobserved_weight!r}")
    if not problems and params.workspace_x_min_m >= params.workspace_x_max_m:
        problems.append("workspace_x_min_m must be below workspace_x_max_m")
    return problems


def params_from_mapping(values: dict, source: str = "<parameters>") -> PerceptionParams:
    """PerceptionParams from a flat name -> value mapping (unknown names are an error)."""
    names = {f.name: f for f in dataclasses.fields(PerceptionParams)}
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise PerceptionConfigError(f"{source}: unknown perception parameters: {', '.join(unknown)}")
    kwargs = {}
    for key, value in values.items():
        if key in POSITION_PARAMS and isinstance(value, list):
            value = tuple(value)
        elif names[key].type in ("int", int) and isinstance(value, float) and value.is_integer():
            value = int(value)
        kwargs[key] = value
    try:
        return PerceptionParams(**kwargs)
    except PerceptionConfigError as exc:
        raise PerceptionConfigError(f"{source}: {exc}") from None


def load_perception_params(path: str | Path | None = None) -> PerceptionParams:
    """Read ``perception_node.ros__parameters`` of a YAML file (default: config/perception.yaml)."""
    data, path = read_config_yaml(path, "od_perception", "perception.yaml", PerceptionConfigError,
                                  "perception parameters")
    try:
        values = data["perception_node"]["ros__parameters"]
    except (TypeError, KeyError):
        raise PerceptionConfigError(f"{path}: expected perception_node: ros__parameters: {{...}}") from None
    return params_from_mapping(dict(values or {}), str(path))
