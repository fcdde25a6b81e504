import os
import shutil
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent  # the repository root
ARC = ROOT.parent / "shared" / "data" / "arc-robot-vision" / "suction"
ARC_DEPTH = ARC / "test-image.depth.png"
ARC_K = {"fx": 616.52, "fy": 616.52, "cx": 311.35, "cy": 231.09}
ARC_SCALE = 0.0001


@pytest.fixture(scope="session")
def arc_frame():
    """The real ARC frame (depth, intrinsics), skipped when the shared data folder is absent."""
    if not ARC_DEPTH.exists():
        pytest.skip(f"real frame {ARC_DEPTH} absent: skipping")
    import grasptune

    return grasptune.load_depth(ARC_DEPTH, depth_scale=ARC_SCALE), dict(ARC_K)


@pytest.fixture(scope="session")
def cli_bin():
    """The `grasptune` binary: $GRASPTUNE_BIN, target/release, or PATH; skipped when none is built."""
    candidates = [os.environ.get("GRASPTUNE_BIN"), ROOT / "target" / "release" / "grasptune", shutil.which("grasptune")]
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return str(c)
    pytest.skip("no grasptune binary (set GRASPTUNE_BIN or build target/release/grasptune): skipping CLI comparison")
