"""detect_* workspace keywords (background, background_threshold, remove_floor, roi, mask, min/max
depth): same grasps as the CLI's options on the real frame, their effect, and bad-argument errors."""

import json
import subprocess

import numpy as np
import pytest

import grasptune
from conftest import ARC, ARC_DEPTH, ARC_K, ARC_SCALE
from test_detect import assert_close, synthetic_box_frame

ARC_BACKGROUND = ARC / "test-background.depth.png"
DETECT = {"two-finger": grasptune.detect_two_finger, "suction": grasptune.detect_suction}


def cli_grasps(cli_bin, hand, *extra):
    args = [cli_bin, "detect", "--hand", hand, "--depth", str(ARC_DEPTH), "--depth-scale", str(ARC_SCALE),
            "--fx", str(ARC_K["fx"]), "--fy", str(ARC_K["fy"]), "--cx", str(ARC_K["cx"]), "--cy", str(ARC_K["cy"]),
            "--top", "10", *extra]
    return json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)["grasps"]


@pytest.fixture(scope="module")
def arc_background(arc_frame):
    if not ARC_BACKGROUND.exists():
        pytest.skip(f"background frame {ARC_BACKGROUND} absent: skipping")
    return grasptune.load_depth(ARC_BACKGROUND, depth_scale=ARC_SCALE)


@pytest.mark.parametrize("hand", ["two-finger", "suction"])
def test_background_on_the_real_frame_matches_the_cli(hand, arc_frame, arc_background, cli_bin):
    depth, k = arc_frame
    ours = DETECT[hand](depth, k, background=arc_background, background_threshold=0.02, top=10)
    cli = cli_grasps(cli_bin, hand, "--background", str(ARC_BACKGROUND), "--background-threshold", "0.02")
    assert len(cli) > 0, "the real frame with background subtraction should give grasps"
    assert len(ours) == len(cli)
    for i, (a, b) in enumerate(zip(ours, cli)):
        assert_close(a, b, f"grasp {i}")
    # The background changes the result (else this test would not test it).
    assert ours != DETECT[hand](depth, k, top=10)


@pytest.mark.parametrize("hand", ["two-finger", "suction"])
def test_roi_depth_range_and_floor_on_the_real_frame_match_the_cli(hand, arc_frame, cli_bin):
    depth, k = arc_frame
    ours = DETECT[hand](depth, k, roi=(60, 40, 600, 440), min_depth=0.3, max_depth=0.9, remove_floor=0.01,
                        floor_seed=3, top=10)
    cli = cli_grasps(cli_bin, hand, "--roi", "60,40,600,440", "--min-depth", "0.3", "--max-depth", "0.9",
                     "--remove-floor", "0.01", "--seed", "3")
    assert len(ours) == len(cli)
    for i, (a, b) in enumerate(zip(ours, cli)):
        assert_close(a, b, f"grasp {i}")


def test_background_of_the_floor_leaves_only_the_box():
    depth, k = synthetic_box_frame()
    floor = np.full_like(depth, 0.8)
    grasps = grasptune.detect_suction(depth, k, background=floor)
    assert grasps and all(abs(g["position"][2] - 0.76) < 0.01 for g in grasps)
    # float64 backgrounds are accepted like float64 depth.
    assert grasptune.detect_suction(depth, k, background=floor.astype(np.float64)) == grasps
    # Everything is background when the background is the frame itself.
    assert grasptune.detect_suction(depth, k, background=depth) == []
    # A threshold above the box height makes the box background too.
    assert grasptune.detect_suction(depth, k, background=floor, background_threshold=0.05) == []


def test_remove_floor_leaves_only_the_box():
    depth, k = synthetic_box_frame()
    everything = grasptune.detect_suction(depth, k)
    assert any(abs(g["position"][2] - 0.8) < 0.01 for g in everything), "the floor is a suction target"
    grasps = grasptune.detect_suction(depth, k, remove_floor=0.01)
    assert grasps and all(abs(g["position"][2] - 0.76) < 0.01 for g in grasps)


def synthetic_tote_frame():
    """A box 4 cm tall on the floor of a tote with vertical walls 15 cm tall, seen from 0.8 m above
    its floor's centre (320x240, f 285): closed form, ray by ray."""
    h, w, f = 240, 320, 285.0
    u = (np.arange(w) - 159.5) / f
    v = (np.arange(h) - 119.5) / f
    ru, rv = np.meshgrid(u, v)
    depth = np.full((h, w), 0.8)
    # Walls at |x| = 0.2, |y| = 0.15 from z = 0.65 to 0.8 (camera frame, z down to the floor): a ray
    # meets the wall x = 0.2 at z = 0.2 / rx when that lies in [0.65, 0.8].
    for r, half in ((ru, 0.2), (rv, 0.15)):
        with np.errstate(divide="ignore"):
            z = half / np.abs(r)
        hit = (z >= 0.65) & (z <= 0.8)
        depth = np.where(hit, np.minimum(depth, z), depth)
    box = (np.abs(ru * 0.76) < 0.04) & (np.abs(rv * 0.76) < 0.03)
    depth[box] = 0.76
    k = dict(fx=f, fy=f, cx=159.5, cy=119.5, width=w, height=h)
    return depth.astype(np.float32), k


def test_bin_auto_keeps_only_what_lies_inside_the_tote():
    depth, k = synthetic_tote_frame()
    everything = grasptune.detect_suction(depth, k)
    assert any(abs(g["position"][2] - 0.76) > 0.01 for g in everything), "floor and walls are targets"
    grasps = grasptune.detect_suction(depth, k, bin="auto")
    assert grasps and all(abs(g["position"][2] - 0.76) < 0.005 for g in grasps)


def test_roi_and_depth_range_restrict_the_grasps():
    depth, k = synthetic_box_frame()
    roi = (0, 0, depth.shape[1] // 2, depth.shape[0])
    for g in grasptune.detect_suction(depth, k, roi=roi):
        assert g["u"] < roi[2]
    for g in grasptune.detect_suction(depth, k, roi=list(roi), max_depth=0.78):
        assert g["position"][2] < 0.78
    assert grasptune.detect_suction(depth, k, min_depth=0.9) == []


@pytest.mark.parametrize("detect", [grasptune.detect_two_finger, grasptune.detect_suction])
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(background="depth-shaped"), TypeError, "background"),
        (dict(background=np.zeros((5, 5), np.float32)), ValueError, "background has shape"),
        (dict(background=np.zeros((240, 320, 1), np.float32)), ValueError, "background must be a 2-D"),
        (dict(background=np.zeros((240, 320), np.uint16)), TypeError, "background must be a float"),
        (dict(background_threshold=0.01), ValueError, "background_threshold"),
        (dict(background=np.full((240, 320), 0.8), background_threshold=-0.01), ValueError,
         "parameter `background_threshold`"),
        (dict(background=np.full((240, 320), 0.8), background_threshold=float("nan")), ValueError,
         "background_threshold"),
        (dict(background=np.full((240, 320), 0.8), background_threshold="far"), TypeError, "background_threshold"),
        (dict(remove_floor=0.0), ValueError, "parameter `remove_floor`"),
        (dict(bin="cell.toml"), ValueError, "bin"),
        (dict(bin_margin=0.01), ValueError, "bin_margin"),
        (dict(bin="auto", bin_margin=float("nan")), ValueError, "parameter `bin_margin`"),
        (dict(bin="auto", bin_margin=5.0), ValueError, "parameter `bin_margin`"),
        (dict(bin="auto"), ValueError, "parameter `bin`: auto: found the floor but no tote wall"),
        (dict(remove_floor=float("inf")), ValueError, "parameter `remove_floor`"),
        (dict(remove_floor="yes"), TypeError, "remove_floor"),
        (dict(floor_seed=-1), OverflowError, "floor_seed"),
        (dict(roi=(0, 0, 10)), ValueError, "roi"),
        (dict(roi="0,0,10,10"), TypeError, "roi"),
        (dict(roi=(0, 0, 10.5, 10)), TypeError, "roi"),
        (dict(roi=(-1, 0, 10, 10)), ValueError, "roi"),
        (dict(roi=(10, 0, 10, 10)), ValueError, "parameter `roi`: .*empty"),
        (dict(roi=(0, 0, 321, 10)), ValueError, "parameter `roi`: .*outside"),
        (dict(roi=5), TypeError, "roi"),
        (dict(min_depth=-0.1), ValueError, "parameter `min_depth`"),
        (dict(max_depth=float("nan")), ValueError, "parameter `max_depth`"),
        (dict(min_depth=0.9, max_depth=0.5), ValueError, "parameter `min_depth`: 0.9 m is above `max_depth` 0.5 m"),
        (dict(min_depth="near"), TypeError, "min_depth"),
        (dict(mask=np.ones((240, 320, 2), bool)), ValueError, "mask must be a 2-D"),
        (dict(mask=np.ones((10, 10), bool)), ValueError, "mask has shape"),
    ],
)
def test_bad_workspace_arguments_name_the_argument(detect, kwargs, error, match):
    depth, k = synthetic_box_frame()
    assert depth.shape == (240, 320)
    with pytest.raises(error, match=match):
        detect(depth, k, **kwargs)
