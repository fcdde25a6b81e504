"""grasptune: model-less grasp point estimation for bin picking from one depth map, for a two-fingered
hand and a suction hand, with simulated grasp outcomes and automatic parameter tuning.

A thin shell over the Rust library (the extension module ``grasptune._grasptune``): the same frame gives
the same grasps as ``grasptune detect``. Conventions: depth in metres (NaN = no reading); camera frame x
right, y down, z forward; pixel (u, v) = (column, row); lengths in metres, output angles in radians.
"""

from __future__ import annotations

import threading
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from . import _grasptune
from ._grasptune import (
    SAMPLERS,
    Dataset,
    Evaluator,
    GrasptuneError,
    __version__,
    default_params,
    load_depth,
    object_types,
    search_space,
    synth,
    tune,
)

__all__ = [
    "SAMPLERS",
    "Dataset",
    "Evaluator",
    "GrasptuneError",
    "__version__",
    "default_params",
    "detect_suction",
    "detect_two_finger",
    "evaluate",
    "grasps_to_structured",
    "load_depth",
    "object_types",
    "search_space",
    "synth",
    "tune",
]

# Field order of the structured arrays when there is no grasp to learn it from.
_EMPTY_FIELDS = {
    "two-finger": ["rank", "u", "v", "position", "score", "angle", "opening_width", "convex_height", "linearity"],
    "suction": ["rank", "u", "v", "position", "score", "approach", "region", "area"],
}


def grasps_to_structured(grasps: Sequence[Dict[str, Any]], hand: Optional[str] = None) -> np.ndarray:
    """Grasp dicts (as returned by ``detect_*``) as a numpy structured array, one record per grasp.

    Integer fields become int64, numbers float64, 3-vectors ``(float64, 3)`` sub-arrays; nested dicts
    (``score_parts``) are flattened as ``score_parts_<key>``. ``hand`` gives the fields of an empty list.
    """
    if not grasps:
        names = _EMPTY_FIELDS.get(hand or "", ["rank", "u", "v", "position", "score"])
        return np.zeros(0, dtype=[(n, ("f8", 3)) if n in ("position", "approach") else (n, "f8") for n in names])
    flat = [_flatten(g) for g in grasps]
    dtype = []
    for name, value in flat[0].items():
        if isinstance(value, (list, tuple)):
            dtype.append((name, "f8", (len(value),)))
        elif isinstance(value, bool):
            dtype.append((name, "?"))
        elif isinstance(value, int):
            dtype.append((name, "i8"))
        else:
            dtype.append((name, "f8"))
    out = np.zeros(len(flat), dtype=dtype)
    for i, g in enumerate(flat):
        out[i] = tuple(g[name] for name, *_ in dtype)
    return out


def _flatten(g: Dict[str, Any]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for k, v in g.items():
        if isinstance(v, dict):
            for k2, v2 in v.items():
                out[f"{k}_{k2}"] = v2
        else:
            out[k] = v
    return out


def detect_two_finger(depth, intrinsics, config=None, mask=None, *, as_array: bool = False, **kwargs):
    """Two-finger grasps in one depth frame, best first (see ``_grasptune.detect_two_finger``).

    ``depth``: 2-D float32/float64 array in metres; ``intrinsics``: dict or object with fx, fy, cx, cy
    (and optionally width, height); ``config``: TOML path or None; ``mask``: 2-D array, nonzero = objects.
    The workspace keywords of ``grasptune detect``: ``roi``, ``min_depth``, ``max_depth``,
    ``background`` (empty-bin depth array) with ``background_threshold``, ``remove_floor`` (with
    ``floor_seed``); ``top`` keeps the N best. Any other keyword sets that key of the ``[two_finger]``
    table. ``as_array=True`` returns a structured array.
    """
    grasps = _grasptune.detect_two_finger(depth, intrinsics, config, mask, **kwargs)
    return grasps_to_structured(grasps, "two-finger") if as_array else grasps


def detect_suction(depth, intrinsics, config=None, mask=None, *, as_array: bool = False, **kwargs):
    """Suction grasps in one depth frame, best first (see ``detect_two_finger`` for the arguments;
    other keywords set keys of the ``[suction]`` table)."""
    grasps = _grasptune.detect_suction(depth, intrinsics, config, mask, **kwargs)
    return grasps_to_structured(grasps, "suction") if as_array else grasps


detect_two_finger.__doc__ = (detect_two_finger.__doc__ or "") + "\n" + (_grasptune.detect_two_finger.__doc__ or "")
detect_suction.__doc__ = (detect_suction.__doc__ or "") + "\n" + (_grasptune.detect_suction.__doc__ or "")

_EVALUATORS: Dict[tuple, Evaluator] = {}
_EVALUATORS_LOCK = threading.Lock()


def evaluate(
    source: Optional[str] = None,
    hand: Optional[str] = None,
    params: Optional[Dict[str, Any]] = None,
    scenes: Optional[List[int]] = None,
    seed: int = 0,
    *,
    n_scenes: int = 40,
    scene_seed: int = 0,
    objects: Optional[int] = None,
    objective: str = "top1",
    config: Optional[str] = None,
    cell: Optional[str] = None,
    part: Optional[str] = None,
) -> Dict[str, Any]:
    """Scores ``params`` (keys of the hand's table over the defaults / ``config``) on a dataset folder or
    on built-in synthetic scenes of an object type: {score, top1_success, failures, ms_per_frame,
    per_scene=[{name, score, ...}], ...}.

    ``part`` (a PART.toml, with ``source=None``) and ``cell`` (a CELL.toml) as for ``Evaluator``.
    The scenes are built once per (source, hand, n_scenes, scene_seed, objects, seed, objective, cell,
    part) and kept for later calls; use ``Evaluator`` directly to control their lifetime.
    """
    source = None if source is None else str(source)
    key = (source, hand, n_scenes, scene_seed, objects, seed, objective,
           None if cell is None else str(cell), None if part is None else str(part))
    with _EVALUATORS_LOCK:
        ev = _EVALUATORS.get(key)
        if ev is None:
            ev = Evaluator(
                source, hand, n_scenes=n_scenes, scene_seed=scene_seed, objects=objects, seed=seed,
                objective=objective, cell=cell, part=part,
            )
            _EVALUATORS[key] = ev
    return ev.evaluate(params, scenes, config)
