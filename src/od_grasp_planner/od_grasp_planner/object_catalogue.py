"""The known objects: primitive shapes with size, mass and friction, from config/objects.yaml.

Every package reads objects from here. Object frame: the primitive's centre; a cylinder's axis
is the object's z axis; a box's edges lie along x, y, z. Units: metres, kilograms.

Objects outside the catalogue ([ours], issue 18): a *primitive name* describes a box or cylinder
by itself, ``unknown-<tag>-box-<x>x<y>x<z>mm[-<mass>g]`` (full edge lengths along the object's
x, y, z, whole millimetres) or ``unknown-<tag>-cylinder-<diameter>x<height>mm[-<mass>g]``, tag
``[a-z0-9]+`` (unique per scene), mass in whole grams (default DEFAULT_PRIMITIVE_MASS_KG: what
perception cannot weigh). ``Catalogue.get`` / ``in`` resolve such names to an ObjectModel built
from the name (id 0, friction DEFAULT_PRIMITIVE_FRICTION), so every consumer that looks objects
up by name (scene files, messages, planner, collision model, simulator) handles them unchanged,
and equal names are equal models. Catalogue names may not start with ``unknown-``. Iterating a
Catalogue (``names``, ``iter``) gives the catalogue's own objects only.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from od_grasp_planner.resources import read_config_yaml

SHAPES = ("cylinder", "box")
PRIMITIVE_PREFIX = "unknown-"
DEFAULT_PRIMITIVE_MASS_KG = 0.1  # the catalogue objects' mass
DEFAULT_PRIMITIVE_FRICTION = 1.0  # the catalogue objects' friction
MAX_PRIMITIVE_EDGE_MM = 2000  # larger is a wrong value, not an object on the table
_PRIMITIVE_NAME = re.compile(
    r"unknown-(?P<tag>[a-z0-9]+)-(?:box-(?P<box>[0-9]+x[0-9]+x[0-9]+)|cylinder-(?P<cyl>[0-9]+x[0-9]+))mm"
    r"(?:-(?P<grams>[0-9]+)g)?")


class CatalogueError(ValueError):
    """A catalogue file that does not describe valid objects (every problem listed)."""


@dataclass(frozen=True)
class ObjectModel:
    """One known object.

    Attributes:
        name: unique name, as used in scene files.
        id: unique positive integer id.
        shape: ``"cylinder"`` or ``"box"``.
        half_extents: (3,) half sizes of the bounding box in the object frame, metres
            (cylinder: radius, radius, height / 2).
        radius: cylinder radius in metres (0 for a box).
        height: cylinder height in metres (box: z edge length).
        mass: kilograms.
        friction: Coulomb friction coefficient.
    """

    name: str
    id: int
    shape: str
    half_extents: tuple[float, float, float]
    radius: float
    height: float
    mass: float
    friction: float

    @property
    def size(self) -> np.ndarray:
        """(3,) full bounding-box edge lengths, metres."""
        return 2.0 * np.asarray(self.half_extents)

    @property
    def main_axis(self) -> np.ndarray:
        """Unit main axis in the object frame: a cylinder's axis, a box's longest edge."""
        return np.eye(3)[int(np.argmax(self.half_extents))] if self.shape == "box" else np.array([0.0, 0.0, 1.0])

    @property
    def is_elongated(self) -> bool:
        """True for a cylinder, or a box whose longest edge clearly exceeds the others."""
        if self.shape == "cylinder":
            return True
        h = sorted(self.half_extents)
        return h[2] > 1.5 * h[1]


def is_primitive_name(name: object) -> bool:
    """True for a name with the reserved prefix ``unknown-`` (whether or not it parses)."""
    return isinstance(name, str) and name.startswith(PRIMITIVE_PREFIX)


def primitive_name(tag: str, shape: str, size_mm: tuple[int, ...], mass_g: int | None = None) -> str:
    """The primitive name (module docstring) of a box (size_mm = x, y, z edges) or a cylinder
    (size_mm = diameter, height), whole millimetres, optional whole grams; ValueError otherwise."""
    dims = [int(v) for v in size_mm]
    if shape not in SHAPES or len(dims) != (3 if shape == "box" else 2) or min(dims) <= 0:
        raise ValueError(f"a primitive needs shape box (3 edges) or cylinder (diameter, height) in whole mm > 0, "
                         f"got {shape!r} {size_mm!r}")
    name = f"{PRIMITIVE_PREFIX}{tag}-{shape}-{'x'.join(str(d) for d in dims)}mm"
    if mass_g is not None:
        name += f"-{int(mass_g)}g"
    if not _PRIMITIVE_NAME.fullmatch(name) or (mass_g is not None and int(mass_g) <= 0):
        raise ValueError(f"not a valid primitive name: {name!r} (tag must be [a-z0-9]+, mass > 0 g)")
    return name


def primitive_model(name: str) -> ObjectModel | None:
    """The ObjectModel a primitive name describes (module docstring), None for any other name.
    Sizes and mass are exactly those of the name (mm -> m, g -> kg); id 0."""
    match = _PRIMITIVE_NAME.fullmatch(name) if isinstance(name, str) else None
    if match is None:
        return None
    if any(int(v) > MAX_PRIMITIVE_EDGE_MM for v in (match["box"] or match["cyl"]).split("x")):
        return None
    grams = match["grams"]
    mass = int(grams) / 1000.0 if grams is not None else DEFAULT_PRIMITIVE_MASS_KG
    if match["box"] is not None:
        size = [int(v) / 1000.0 for v in match["box"].split("x")]
        if min(size) <= 0 or mass <= 0:
            return None
        half = (size[0] / 2.0, size[1] / 2.0, size[2] / 2.0)
        return ObjectModel(name, 0, "box", half, 0.0, size[2], mass, DEFAULT_PRIMITIVE_FRICTION)
    diameter, height = (int(v) / 1000.0 for v in match["cyl"].split("x"))
    if min(diameter, height) <= 0 or mass <= 0:
        return None
    radius = diameter / 2.0
    return ObjectModel(name, 0, "cylinder", (radius, radius, height / 2.0), radius, height, mass,
                       DEFAULT_PRIMITIVE_FRICTION)


def _positive(entry: dict, key: str, where: str, problems: list[str]) -> float:
    value = entry.get(key)
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        problems.append(f"{where}: '{key}' must be a positive number, got {value!r}")
        return 1.0
    return float(value)


def _parse_entry(entry: object, index: int, problems: list[str]) -> ObjectModel | None:
    where = f"objects[{index}]"
    if not isinstance(entry, dict):
        problems.append(f"{where}: expected a mapping, got {type(entry).__name__}")
        return None
    name = entry.get("name")
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        problems.append(f"{where}: 'name' must be a non-empty string without spaces, got {name!r}")
        name = f"<{index}>"
    elif is_primitive_name(name):
        problems.append(f"{where}: name {name!r} starts with {PRIMITIVE_PREFIX!r}, reserved for objects outside "
                        f"the catalogue")
    where = f"objects[{index}] ({name})"
    oid = entry.get("id")
    if not isinstance(oid, int) or isinstance(oid, bool) or oid <= 0:
        problems.append(f"{where}: 'id' must be a positive integer, got {oid!r}")
        oid = -1
    shape = entry.get("shape")
    mass = _positive(entry, "mass", where, problems)
    friction = _positive(entry, "friction", where, problems)
    if shape == "cylinder":
        radius = _positive(entry, "radius", where, problems)
        height = _positive(entry, "height", where, problems)
        half = (radius, radius, height / 2.0)
    elif shape == "box":
        size = entry.get("size")
        if not (isinstance(size, list) and len(size) == 3 and all(isinstance(s, (int, float)) and s > 0 for s in size)):
            problems.append(f"{where}: 'size' must be three positive numbers [x, y, z], got {size!r}")
            size = [1.0, 1.0, 1.0]
        radius, height = 0.0, float(size[2])
        half = (size[0] / 2.0, size[1] / 2.0, size[2] / 2.0)
    else:
        problems.append(f"{where}: 'shape' must be one of {SHAPES}, got {shape!r}")
        return None
    return ObjectModel(name, oid, shape, tuple(float(h) for h in half), radius, height, mass, friction)


class Catalogue:
    """The known objects by name; primitive names (module docstring) resolve to their own models."""

    def __init__(self, models: list[ObjectModel]):
        self._by_name = {m.name: m for m in models}
        self._primitives: dict[str, ObjectModel] = {}

    def __len__(self) -> int:
        return len(self._by_name)

    def __iter__(self):
        return iter(self._by_name.values())

    def __contains__(self, name: object) -> bool:
        return name in self._by_name or self._primitive(name) is not None

    def _primitive(self, name: object) -> ObjectModel | None:
        if not isinstance(name, str) or not name.startswith(PRIMITIVE_PREFIX):
            return None
        model = self._primitives.get(name)
        if model is None and (model := primitive_model(name)) is not None:
            if len(self._primitives) > 10_000:  # a long-lived node seeing many fitted sizes
                self._primitives.clear()
            self._primitives[name] = model
        return model

    @property
    def names(self) -> list[str]:
        return list(self._by_name)

    def get(self, name: str) -> ObjectModel:
        """The model called ``name``; KeyError naming the known objects otherwise."""
        try:
            return self._by_name[name]
        except KeyError:
            if (model := self._primitive(name)) is not None:
                return model
            raise KeyError(f"unknown object {name!r}; known objects: {', '.join(self._by_name)}, or a primitive "
                           f"name such as unknown-1-box-50x80x40mm") from None


def parse_catalogue(data: object, source: str = "<catalogue>") -> Catalogue:
    """Validate a parsed YAML document into a Catalogue; raise CatalogueError listing every problem."""
    problems: list[str] = []
    entries = data.get("objects") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not entries:
        raise CatalogueError(f"{source}: expected a non-empty list under 'objects'")
    models = [m for i, e in enumerate(entries) if (m := _parse_entry(e, i, problems)) is not None]
    for attr in ("name", "id"):
        values = [getattr(m, attr) for m in models]
        dupes = sorted({str(v) for v in values if values.count(v) > 1})
        if dupes:
            problems.append(f"duplicate {attr}s: {', '.join(dupes)}")
    if problems:
        raise CatalogueError(f"{source}: " + "; ".join(problems))
    return Catalogue(models)


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Load and validate the object catalogue (default: this package's config/objects.yaml)."""
    data, path = read_config_yaml(path, "od_grasp_planner", "objects.yaml", CatalogueError, "catalogue")
    return parse_catalogue(data, str(path))
