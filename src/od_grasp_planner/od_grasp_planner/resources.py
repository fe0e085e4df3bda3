"""Locate a package's installed data files (config/, launch/, assets/).

Source or editable install: ``src/<pkg>/<dir>/``. colcon / ament install: ``<prefix>/share/<pkg>/<dir>/``.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import yaml


def package_data_path(package: str, *parts: str) -> Path:
    """Path of ``parts`` under ``package``'s data directory (source tree first, then share/)."""
    spec = importlib.util.find_spec(package)
    candidates = []
    if spec is not None and spec.origin:
        candidates.append(Path(spec.origin).resolve().parent.parent.joinpath(*parts))
    prefixes = [sys.prefix] + os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    candidates += [Path(p, "share", package, *parts) for p in prefixes if p]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    looked = ", ".join(map(str, candidates))
    raise FileNotFoundError(f"{'/'.join(parts)} of package {package} not found (looked in {looked})")


def read_config_yaml(path: str | Path | None, package: str, name: str, error: type[Exception], what: str):
    """Parse a YAML file (default: ``package``'s config/``name``); ``error`` names the file on failure.

    Returns (parsed document, the path read).
    """
    path = Path(path) if path is not None else package_data_path(package, "config", name)
    try:
        return yaml.safe_load(path.read_text()), path
    except (OSError, yaml.YAMLError) as exc:
        raise error(f"{path}: cannot read {what}: {exc}") from exc
