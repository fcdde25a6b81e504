"""detect_* from Python: same grasps as the CLI, dtype handling, error cases, thread safety."""

import json
import subprocess
import threading

import numpy as np
import pytest

import grasptune
from conftest import ARC_DEPTH, ARC_K, ARC_SCALE


def synthetic_box_frame(dtype=np.float32):
    """A 0.1 x 0.05 m box, 0.04 m tall, on a floor 0.8 m under the camera: plenty of grasps for both hands."""
    h, w = 240, 320
    k = {"fx": 300.0, "fy": 300.0, "cx": (w - 1) / 2, "cy": (h - 1) / 2}
    depth = np.full((h, w), 0.8, dtype=dtype)
    u0, u1 = int(k["cx"] - 0.05 * 300 / 0.76), int(k["cx"] + 0.05 * 300 / 0.76)
    v0, v1 = int(k["cy"] - 0.025 * 300 / 0.76), int(k["cy"] + 0.025 * 300 / 0.76)
    depth[v0:v1, u0:u1] = 0.76
    return depth, k


def assert_close(a, b, what=""):
    """`a` equals `b` (nested dicts / lists of numbers) to float round-off; only `b`'s keys are compared."""
    if isinstance(b, dict):
        assert isinstance(a, dict), what
        for key, value in b.items():
            assert key in a, f"{what}.{key} missing"
            assert_close(a[key], value, f"{what}.{key}")
    else:
        np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=1e-9, atol=1e-12, err_msg=what)


def assert_same_grasps(a, b):
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b)):
        assert x.keys() == y.keys()
        assert_close(x, y, f"grasp {i}")


@pytest.mark.parametrize("hand", ["two-finger", "suction"])
def test_detect_matches_cli_json_on_the_real_frame(hand, arc_frame, cli_bin):
    depth, k = arc_frame
    detect = grasptune.detect_two_finger if hand == "two-finger" else grasptune.detect_suction
    ours = detect(depth, k, top=10)
    out = subprocess.run(
        [cli_bin, "detect", "--hand", hand, "--depth", str(ARC_DEPTH), "--depth-scale", str(ARC_SCALE),
         "--fx", str(ARC_K["fx"]), "--fy", str(ARC_K["fy"]), "--cx", str(ARC_K["cx"]), "--cy", str(ARC_K["cy"]),
         "--top", "10"],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(out.stdout)["grasps"]
    assert len(cli) > 0, "the real frame should give grasps"
    # The CLI's JSON holds the contract fields; ours may hold more (diagnostics): compare the shared ones.
    assert len(ours) == len(cli)
    for i, (a, b) in enumerate(zip(ours, cli)):
        assert_close(a, b, f"grasp {i}")


def test_real_frame_gives_contract_fields(arc_frame):
    depth, k = arc_frame
    assert depth.dtype == np.float32 and depth.shape == (480, 640)
    assert np.isnan(depth).any(), "0 readings become NaN"
    tf = grasptune.detect_two_finger(depth, k, top=5)
    su = grasptune.detect_suction(depth, k, top=5)
    assert 0 < len(tf) <= 5 and 0 < len(su) <= 5
    for g in tf:
        assert {"rank", "u", "v", "position", "score", "angle", "opening_width", "convex_height", "linearity"} <= g.keys()
        assert 0 <= g["angle"] < np.pi and all(np.isfinite(g["position"]))
    for g in su:
        assert {"rank", "u", "v", "position", "score", "approach", "region", "area"} <= g.keys()
        assert abs(np.linalg.norm(g["approach"]) - 1) < 1e-6 and g["approach"][2] > 0
    assert [g["rank"] for g in tf] == list(range(1, len(tf) + 1))


@pytest.mark.parametrize("detect", [grasptune.detect_two_finger, grasptune.detect_suction])
def test_float64_and_strided_input_give_the_same_grasps_as_float32(detect):
    d32, k = synthetic_box_frame(np.float32)
    base = detect(d32, k)
    assert len(base) > 0
    assert_same_grasps(detect(d32.astype(np.float64), k), base)
    # A non-contiguous view of the same values.
    wide = np.zeros((d32.shape[0], 2 * d32.shape[1]), np.float32)
    wide[:, ::2] = d32
    assert_same_grasps(detect(wide[:, ::2], k), base)


def test_box_top_is_found_by_suction_near_its_centre():
    depth, k = synthetic_box_frame()
    g = grasptune.detect_suction(depth, k, top=1)[0]
    assert abs(g["position"][2] - 0.76) < 0.005
    assert abs(g["position"][0]) < 0.03 and abs(g["position"][1]) < 0.02


def test_structured_array_matches_the_dicts():
    depth, k = synthetic_box_frame()
    dicts = grasptune.detect_two_finger(depth, k)
    arr = grasptune.detect_two_finger(depth, k, as_array=True)
    assert arr.shape == (len(dicts),)
    assert arr["position"].shape == (len(dicts), 3)
    np.testing.assert_array_equal(arr["rank"], [g["rank"] for g in dicts])
    np.testing.assert_allclose(arr["angle"], [g["angle"] for g in dicts])
    empty = grasptune.grasps_to_structured([], "suction")
    assert empty.shape == (0,) and "approach" in empty.dtype.names


def test_overrides_change_the_result_and_defaults_equal_no_overrides():
    depth, k = synthetic_box_frame()
    defaults = grasptune.default_params("suction")
    assert_same_grasps(grasptune.detect_suction(depth, k, **defaults), grasptune.detect_suction(depth, k))
    small = grasptune.detect_suction(depth, k, cup_radius=defaults["cup_radius"] / 2)
    assert small != grasptune.detect_suction(depth, k)


def test_mask_restricts_grasps_to_selected_pixels():
    depth, k = synthetic_box_frame()
    mask = np.zeros(depth.shape, bool)
    mask[:, : depth.shape[1] // 2] = True
    for g in grasptune.detect_suction(depth, k, mask=mask):
        assert mask[int(round(g["v"])), int(round(g["u"]))]
    with pytest.raises(ValueError, match="mask has shape"):
        grasptune.detect_suction(depth, k, mask=mask[:10])


def test_bad_arrays_are_rejected_with_clear_errors():
    depth, k = synthetic_box_frame()
    with pytest.raises(ValueError, match="2-D"):
        grasptune.detect_two_finger(depth[None], k)
    with pytest.raises(ValueError, match="2-D"):
        grasptune.detect_suction(depth[0], k)
    with pytest.raises(TypeError, match="float"):
        grasptune.detect_two_finger((depth * 1000).astype(np.uint16), k)


def test_unknown_override_and_invalid_value_name_the_parameter():
    depth, k = synthetic_box_frame()
    with pytest.raises(ValueError, match="edge_treshold"):
        grasptune.detect_two_finger(depth, k, edge_treshold=0.01)
    with pytest.raises(ValueError, match="cup_radius"):
        grasptune.detect_suction(depth, k, cup_radius=-1.0)
    with pytest.raises(grasptune.GrasptuneError):
        grasptune.detect_suction(depth, k, cup_radius=-1.0)
    with pytest.raises(ValueError, match="tie_break"):
        grasptune.detect_suction(depth, k, tie_break="no-such-rule")


def test_bad_intrinsics_are_rejected():
    depth, k = synthetic_box_frame()
    with pytest.raises(ValueError, match="fx"):
        grasptune.detect_two_finger(depth, {"fy": 1.0, "cx": 1.0, "cy": 1.0})
    with pytest.raises(ValueError):
        grasptune.detect_two_finger(depth, dict(k, fx=-5.0))
    with pytest.raises(ValueError):
        grasptune.detect_two_finger(depth, dict(k, width=depth.shape[1] + 1))
    with pytest.raises(TypeError):
        grasptune.detect_two_finger(depth, dict(k, fx="wide"))


def test_intrinsics_object_with_attributes_is_accepted():
    depth, k = synthetic_box_frame()

    class K:
        fx, fy, cx, cy = k["fx"], k["fy"], k["cx"], k["cy"]

    assert_same_grasps(grasptune.detect_two_finger(depth, K()), grasptune.detect_two_finger(depth, k))


def test_bad_config_path_is_a_library_error(tmp_path):
    depth, k = synthetic_box_frame()
    with pytest.raises(grasptune.GrasptuneError, match="nope.toml"):
        grasptune.detect_suction(depth, k, config=tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[suction]\nno_such_key = 1\n")
    with pytest.raises(grasptune.GrasptuneError, match="no_such_key"):
        grasptune.detect_suction(depth, k, config=bad)


def test_two_threads_detecting_at_once_match_sequential_calls():
    depth, k = synthetic_box_frame()
    expected = {
        "tf": grasptune.detect_two_finger(depth, k),
        "su": grasptune.detect_suction(depth, k),
    }
    results, errors = {}, []

    def run(name, fn):
        try:
            results[name] = [fn(depth, k) for _ in range(5)]
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=run, args=("tf", grasptune.detect_two_finger)),
               threading.Thread(target=run, args=("su", grasptune.detect_suction))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for name in expected:
        for r in results[name]:
            assert_same_grasps(r, expected[name])


def test_load_depth_errors_name_the_file(tmp_path):
    with pytest.raises(grasptune.GrasptuneError, match="missing.png"):
        grasptune.load_depth(tmp_path / "missing.png")


def test_a_straight_down_camera_pose_adds_world_fields_and_keeps_the_grasps():
    """camera_pose= (4x4, camera to world, world z up): a camera 0.8 m above the floor looking
    straight down gives the same grasps plus world positions on the box top, approaches along -z."""
    depth, k = synthetic_box_frame()
    pose = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0.8], [0, 0, 0, 1.0]])
    for detect in (grasptune.detect_two_finger, grasptune.detect_suction):
        plain = detect(depth, k, top=3)
        posed = detect(depth, k, top=3, camera_pose=pose)
        assert plain and posed
        assert "position_world" not in plain[0]
        best = posed[0]
        # World z of a grasp: the box top is 0.04 m above the floor; two-finger grasps sit lower (tips).
        assert 0.0 < best["position_world"][2] <= 0.04 + 1e-3, best
        assert best["approach_world"][2] < -0.999, best
        np.testing.assert_allclose(best["position"], plain[0]["position"], atol=2e-3)


def test_a_bad_camera_pose_names_the_keyword():
    depth, k = synthetic_box_frame()
    with pytest.raises(TypeError, match="camera_pose"):
        grasptune.detect_suction(depth, k, camera_pose=np.eye(3))
    with pytest.raises(ValueError, match="camera_pose"):
        grasptune.detect_suction(depth, k, camera_pose=2.0 * np.eye(4))
