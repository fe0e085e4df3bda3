"""Free-space evidence of hypothesised surface samples from one or more calibrated views.

Each view v has a camera centre c_v and a range image of what that camera saw (visibility.RangeImage,
world frame, metres), and optionally a structured-light projector range image. A model sample p
with outward normal n faces view v when n . (c_v - p) > 0. Its class in each facing view is the
RangeImage class (0 supported, 1 occluded, 2 violating, 3 unobserved); over the views it faces:

- violating (2) when any facing view saw through it (the strongest evidence: a camera saw
  something farther along the ray through p, there and around it);
- else supported (0) when any facing view returned a point at its range;
- else occluded (1) when any facing view had something nearer in front of it;
- else unobserved (3): no facing view has a return in its direction.

A sample is "unseen" (a return the sensor should have given) when it is unobserved and, in at
least one facing view with a projector, lit by that view's projector (projector class != occluded)
and seen less obliquely than ``grazing_deg`` from its normal by that view's camera.

With one view these are exactly the single-camera rules of object_selection (the same arithmetic,
so single-view results are bit for bit those of the code before the second view).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from od_perception.visibility import RangeImage


class ViewVisibility:
    """Cameras' range images (and projectors') of one observation; see the module docstring."""

    def __init__(self, cameras: Sequence[RangeImage], projectors: Sequence[RangeImage | None] | None = None):
        if not cameras:
            raise ValueError("need at least one camera range image")
        self.cameras = list(cameras)
        self.projectors = list(projectors) if projectors is not None else [None] * len(self.cameras)
        if len(self.projectors) != len(self.cameras):
            raise ValueError(f"{len(self.cameras)} cameras but {len(self.projectors)} projector images")
        self.positions = np.stack([c.camera for c in self.cameras])  # (V, 3) world, metres

    @property
    def primary(self) -> np.ndarray:
        """(3,) centre of the first camera."""
        return self.cameras[0].camera

    @property
    def viewpoints(self) -> np.ndarray:
        """The first camera's (3,) centre with one view, else the (V, 3) centres (object_models
        ``visible_samples`` and registration take either)."""
        return self.primary if len(self.cameras) == 1 else self.positions

    def facing(self, samples: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(K, V) bool: sample k's normal faces camera v."""
        return np.stack([np.einsum("ij,ij->i", normals, c - samples) > 0.0 for c in self.positions], axis=1)

    def classify(self, samples: np.ndarray, normals: np.ndarray, tol_m: float) -> np.ndarray:
        """(K,) combined class of samples that face at least one camera (module docstring)."""
        if len(self.cameras) == 1:
            return self.cameras[0].classify(samples, tol_m)
        facing = self.facing(samples, normals)
        per_view = np.full((len(samples), len(self.cameras)), -1, dtype=np.int8)
        for v, image in enumerate(self.cameras):
            f = facing[:, v]
            if f.any():
                per_view[f, v] = image.classify(samples[f], tol_m)
        cls = np.full(len(samples), 3, dtype=np.int8)
        cls[np.any(per_view == 1, axis=1)] = 1
        cls[np.any(per_view == 0, axis=1)] = 0
        cls[np.any(per_view == 2, axis=1)] = 2
        return cls

    def unseen(self, samples: np.ndarray, normals: np.ndarray, cls: np.ndarray, tol_m: float,
               grazing_deg: float) -> np.ndarray:
        """(K,) mask: unobserved samples some facing view's sensor should have returned."""
        unobserved = cls == 3
        out = np.zeros(len(samples), dtype=bool)
        if not unobserved.any() or all(p is None for p in self.projectors):
            return out
        pts, nrm = samples[unobserved], normals[unobserved]
        expected = np.zeros(len(pts), dtype=bool)
        for camera, projector in zip(self.positions, self.projectors, strict=True):
            if projector is None:
                continue
            view = camera - pts
            cos_view = np.einsum("ij,ij->i", nrm, view)
            steep = cos_view < np.cos(np.radians(grazing_deg)) * np.linalg.norm(view, axis=1)
            lit = projector.classify(pts, tol_m) != 1
            here = lit & ~steep
            if len(self.cameras) > 1:
                here &= cos_view > 0.0
            expected |= here
        out[np.flatnonzero(unobserved)] = expected
        return out
