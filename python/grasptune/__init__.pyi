"""Type stubs of the grasptune Python API (see README.md)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Mapping, Optional, Protocol, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
__version__: str
SAMPLERS: List[str]
"""The built-in tuner's sampler names ("default" first), for ``tune`` / ``Evaluator.tune``."""

_ProgressCallback = Callable[[int, Optional[int], Optional[float]], Any]
"""``progress(done, total, best)``: trials finished (never decreasing), the trial budget (None when
only scene evaluations are limited), the best complete trial's tuning score so far (None before)."""

class GrasptuneError(ValueError):
    """An error reported by the library (bad file, bad parameter, size mismatch ...)."""

class _IntrinsicsLike(Protocol):
    fx: float
    fy: float
    cx: float
    cy: float

IntrinsicsLike = Union[Mapping[str, float], _IntrinsicsLike]

class ParamSpec(TypedDict):
    name: str
    type: str  # "float" | "int" | "categorical"
    low: Optional[float]
    high: Optional[float]
    log: bool
    choices: Optional[List[str]]
    default: Union[float, int, str]
    unit: str
    doc: str

def load_depth(path: _Path, depth_scale: float = 0.001) -> npt.NDArray[np.float32]:
    """Depth image (16-bit PNG, f32 TIFF, NPY, PFM) as float32 (H, W) metres; NaN = no reading."""

def detect_two_finger(
    depth: npt.ArrayLike,
    intrinsics: IntrinsicsLike,
    config: Optional[_Path] = None,
    mask: Optional[npt.ArrayLike] = None,
    *,
    as_array: bool = False,
    roi: Optional[Sequence[int]] = None,
    min_depth: Optional[float] = None,
    max_depth: Optional[float] = None,
    background: Optional[npt.ArrayLike] = None,
    background_threshold: Optional[float] = None,
    background_holes_are_objects: bool = False,
    remove_floor: Optional[float] = None,
    floor_seed: int = 0,
    bin: Optional[str] = None,
    bin_margin: Optional[float] = None,
    camera_pose: Optional[npt.ArrayLike] = None,
    top: Optional[int] = None,
    **overrides: Any,
) -> Any:
    """Two-finger grasps, best first: list of dicts (rank, u, v, position, score, angle, opening_width,
    convex_height, linearity, ...), or a structured array with ``as_array=True``.

    Workspace (as ``grasptune detect``): ``mask`` (2-D, nonzero = may hold objects), ``roi`` (u0, v0,
    u1, v1; end exclusive), ``min_depth`` / ``max_depth`` (m), ``background`` (empty-bin depth map, m)
    with ``background_threshold`` (m, default 0.02), ``remove_floor`` (RANSAC floor plane threshold, m;
    seeded by ``floor_seed``); ``bin="auto"`` finds the tote (floor, walls, rim; in ``background`` when
    given) and keeps only what lies ``bin_margin`` (m, default 0.01) inside it; ``background_holes_are_objects`` counts pixels where the background has no
    reading nearby as objects (default: not). ``camera_pose``: 4x4 camera-to-world matrix (world z up):
    the search runs gravity-aligned and grasps gain ``position_world``, ``approach_world`` (two-finger
    also ``closing_world``). Bad values raise ValueError / TypeError naming the keyword."""

def detect_suction(
    depth: npt.ArrayLike,
    intrinsics: IntrinsicsLike,
    config: Optional[_Path] = None,
    mask: Optional[npt.ArrayLike] = None,
    *,
    as_array: bool = False,
    roi: Optional[Sequence[int]] = None,
    min_depth: Optional[float] = None,
    max_depth: Optional[float] = None,
    background: Optional[npt.ArrayLike] = None,
    background_threshold: Optional[float] = None,
    background_holes_are_objects: bool = False,
    remove_floor: Optional[float] = None,
    floor_seed: int = 0,
    bin: Optional[str] = None,
    bin_margin: Optional[float] = None,
    camera_pose: Optional[npt.ArrayLike] = None,
    top: Optional[int] = None,
    **overrides: Any,
) -> Any:
    """Suction grasps, best first: list of dicts (rank, u, v, position, score, approach, region, area,
    ...), or a structured array with ``as_array=True``."""

def grasps_to_structured(grasps: Sequence[Dict[str, Any]], hand: Optional[str] = None) -> np.ndarray: ...
def search_space(hand: str) -> List[ParamSpec]: ...
def default_params(hand: str, config: Optional[_Path] = None) -> Dict[str, Any]: ...
def object_types() -> Dict[str, str]: ...

class Dataset:
    def __init__(self, path: _Path) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> Dict[str, Any]:
        """{name, depth (float32 HxW), intrinsics (dict), instances (uint16 HxW or None), clean_depth}"""
    @property
    def path(self) -> str: ...
    @property
    def names(self) -> List[str]: ...

def synth(
    object: Optional[str] = None,
    scenes: int = 20,
    out: Optional[_Path] = None,
    seed: int = 0,
    objects: Optional[int] = None,
    *,
    cell: Optional[_Path] = None,
    part: Optional[_Path] = None,
) -> Dataset:
    """``grasptune synth --object TYPE | --part PART.toml [--cell CELL.toml]``: writes the dataset
    into ``out`` (with copies of the part and cell files) and opens it."""

class Evaluator:
    def __init__(
        self,
        source: Optional[str] = None,
        hand: Optional[str] = None,
        *,
        part: Optional[_Path] = None,
        cell: Optional[_Path] = None,
        n_scenes: int = 40,
        scene_seed: int = 0,
        objects: Optional[int] = None,
        seed: int = 0,
        objective: str = "top1",
        perfect_robot: bool = False,
    ) -> None:
        """Scenes of ``source`` (a dataset folder or an object type) or of ``part`` (a PART.toml),
        made in ``cell`` (a CELL.toml; default the built-in cell), as ``grasptune eval``."""
    def __len__(self) -> int: ...
    @property
    def hand(self) -> str: ...
    @property
    def names(self) -> List[str]: ...
    def evaluate(
        self,
        params: Optional[Dict[str, Any]] = None,
        scenes: Optional[List[int]] = None,
        config: Optional[_Path] = None,
        parallel: bool = True,
    ) -> Dict[str, Any]: ...
    def evaluate_scene(
        self, index: int, params: Optional[Dict[str, Any]] = None, config: Optional[_Path] = None
    ) -> Dict[str, Any]: ...
    def tune(
        self,
        sampler: str = "default",
        *,
        max_scene_evals: Optional[int] = None,
        trials: Optional[int] = None,
        scenes: Optional[List[int]] = None,
        seed: int = 0,
        racing: bool = True,
        jobs: int = 1,
        warm_start: bool = True,
        progress: Optional[_ProgressCallback] = None,
        storage: Optional[str] = None,
        study: Optional[str] = None,
    ) -> Dict[str, Any]:
        """The built-in tuner's study (sampler + racing) on these scenes, no files: {sampler, seed,
        racing, scene_evals, best: {id, value, params} | None, trials: [{id, state, value,
        scenes_evaluated, scene_evals (cumulative), seconds, params}]}. Budget: max_scene_evals
        and/or trials. ``warm_start``: trial 0 is the default config. ``storage`` (a
        ``postgresql://`` URL) and ``study``: one worker of a study shared in Optuna's schema; the
        trials are the whole study's."""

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
    config: Optional[_Path] = None,
    cell: Optional[_Path] = None,
    part: Optional[_Path] = None,
) -> Dict[str, Any]: ...

def tune(
    object: Optional[str] = None,
    hand: Optional[str] = None,
    *,
    dataset: Optional[_Path] = None,
    part: Union[_Path, Sequence[_Path], None] = None,
    cell: Optional[_Path] = None,
    trials: int = 40,
    sampler: str = "default",
    seed: int = 0,
    out: _Path = "reports/tune",
    jobs: int = 2,
    n_scenes: int = 40,
    scene_seed: int = 0,
    objects: Optional[int] = None,
    resume: bool = False,
    racing: bool = True,
    warm_start: bool = True,
    test_fraction: float = 0.25,
    max_scene_evals: Optional[int] = None,
    max_ms_per_frame: Optional[float] = None,
    progress: Optional[_ProgressCallback] = None,
) -> Union[Dict[str, Any], List[Dict[str, Any]]]:
    """The built-in tuner as ``grasptune tune``; returns the summary (``part=[A, B]``: one study
    per part in ``out/<part>-<hand>/``, ``out/summary.csv``, and a list of summaries). ``progress(done, total, best)``
    is called after every trial (GIL held); its exception, or Ctrl-C, stops the run and propagates
    (finished trials stay journaled: ``resume=True`` continues)."""
