"""Cells and parts from Python (issue 22): `cell=` (a CELL.toml) and `part=` (a PART.toml) mean what
`grasptune synth/eval/tune --cell --part` mean."""

import csv
import json
import subprocess

import numpy as np
import pytest

import grasptune
from conftest import ROOT

PAPER = ROOT / "cells" / "paper.toml"
TOTE = ROOT / "cells" / "tote_phoxi.toml"
RING = ROOT / "parts" / "ring.toml"
NUT = ROOT / "parts" / "hex_nut_m16.toml"


def figures(m):
    """What an evaluation scores (not its timings)."""
    return m["score"], m["top1_success"], [(s["name"], s["score"], s["counted"]) for s in m["per_scene"]]


def test_the_paper_cell_loaded_explicitly_gives_the_figures_of_no_cell():
    plain = grasptune.Evaluator("hinge", n_scenes=3, scene_seed=5)
    paper = grasptune.Evaluator("hinge", n_scenes=3, scene_seed=5, cell=PAPER)
    assert figures(paper.evaluate()) == figures(plain.evaluate())
    assert figures(paper.evaluate({"cup_radius": 0.012})) == figures(plain.evaluate({"cup_radius": 0.012}))


def test_another_cell_makes_other_scenes():
    tote = grasptune.Evaluator("hinge", n_scenes=2, scene_seed=5, cell=TOTE)
    assert len(tote) == 2
    m = tote.evaluate()
    assert 0.0 <= m["score"] <= 1.0


def test_a_part_evaluator_scores_as_grasptune_eval_part_does(cli_bin, tmp_path):
    ev = grasptune.Evaluator(part=RING, n_scenes=2, objects=3, scene_seed=1)
    assert len(ev) == 2 and ev.hand == "two-finger"
    assert "ring" in repr(ev)
    m = ev.evaluate()
    assert 0.0 <= m["score"] <= 1.0
    summary = tmp_path / "s.json"
    subprocess.run(
        [cli_bin, "eval", "--part", str(RING), "--scenes", "2", "--objects", "3", "--scene-seed", "1",
         "--no-clearing", "--summary", str(summary)],
        check=True, capture_output=True,
    )
    cli = json.loads(summary.read_text())
    assert cli["object"] == "ring" and cli["hand"] == "two-finger"
    assert cli["top1_success"] == pytest.approx(m["top1_success"], abs=1e-12)


def test_synth_writes_a_part_dataset_with_copies_of_its_part_and_cell(tmp_path):
    ds = grasptune.synth(part=RING, scenes=2, out=tmp_path / "ring", objects=3, seed=2, cell=PAPER)
    assert len(ds) == 2
    for name in ("part.toml", "ring.obj", "cell.toml", "dataset.toml"):
        assert (tmp_path / "ring" / name).is_file(), name
    meta = (tmp_path / "ring" / "dataset.toml").read_text()
    assert "--part" in meta and "--cell" in meta
    # The same dataset from a built-in type, with and without the paper's cell: the same depth.
    a = grasptune.synth("hinge", 2, tmp_path / "a", seed=4)
    b = grasptune.synth("hinge", 2, tmp_path / "b", seed=4, cell=PAPER)
    for i in range(2):
        assert np.array_equal(a[i]["depth"], b[i]["depth"], equal_nan=True)


def test_tune_takes_one_part_or_several(tmp_path):
    kw = dict(trials=2, n_scenes=6, objects=2, jobs=1, racing=False)
    one = grasptune.tune(part=RING, out=tmp_path / "one", **kw)
    assert isinstance(one, dict) and one["object"] == "ring" and one["hand"] == "two-finger"
    assert (tmp_path / "one" / "config.toml").is_file()
    both = grasptune.tune(part=[RING, NUT], out=tmp_path / "both", **kw)
    assert [s["object"] for s in both] == ["ring", "hex_nut_m16"]
    for s in both:
        assert (tmp_path / "both" / f"{s['object']}-{s['hand']}" / "config.toml").is_file()
    with open(tmp_path / "both" / "summary.csv") as f:
        assert [r["object"] for r in csv.DictReader(f)] == ["ring", "hex_nut_m16"]


def test_a_config_tuned_in_a_cell_names_the_cell_in_its_provenance(tmp_path):
    import tomllib

    kw = dict(trials=2, n_scenes=6, objects=2, jobs=1, racing=False)
    grasptune.tune(part=RING, cell=PAPER, out=tmp_path / "cell", **kw)
    with open(tmp_path / "cell" / "config.toml", "rb") as f:
        assert tomllib.load(f)["provenance"]["cell"] == str(PAPER)
    grasptune.tune(part=RING, out=tmp_path / "built-in", **kw)
    with open(tmp_path / "built-in" / "config.toml", "rb") as f:
        assert "cell" not in tomllib.load(f)["provenance"]


def test_bad_cell_and_part_arguments_are_clear_errors(tmp_path):
    with pytest.raises(grasptune.GrasptuneError, match="nope.toml"):
        grasptune.Evaluator(part=tmp_path / "nope.toml")
    with pytest.raises(grasptune.GrasptuneError, match="nope.toml"):
        grasptune.Evaluator("hinge", n_scenes=1, cell=tmp_path / "nope.toml")
    with pytest.raises(grasptune.GrasptuneError, match="nope.toml"):
        grasptune.synth(part=tmp_path / "nope.toml", scenes=1, out=tmp_path / "x")
    with pytest.raises(grasptune.GrasptuneError, match="nope.toml"):
        grasptune.tune(part=[RING, tmp_path / "nope.toml"], out=tmp_path / "t", trials=1)
    with pytest.raises(grasptune.GrasptuneError, match="nope.toml"):
        grasptune.tune("hinge", cell=tmp_path / "nope.toml", out=tmp_path / "t", trials=1)
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\nwidth = -1\n")
    with pytest.raises(grasptune.GrasptuneError, match="bad.toml"):
        grasptune.Evaluator("hinge", n_scenes=1, cell=bad)
    with pytest.raises(ValueError, match="not both"):
        grasptune.Evaluator("hinge", part=RING)
    with pytest.raises(ValueError, match="part"):
        grasptune.Evaluator()
    with pytest.raises(ValueError, match="exactly one of `object`, `part`"):
        grasptune.synth("hinge", scenes=1, out=tmp_path / "y", part=RING)
    with pytest.raises(ValueError, match="not several"):
        grasptune.tune("hinge", part=RING, out=tmp_path / "t", trials=1)
    with pytest.raises(TypeError, match="part"):
        grasptune.tune(part=3, out=tmp_path / "t", trials=1)
    with pytest.raises(ValueError, match="empty"):
        grasptune.tune(part=[], out=tmp_path / "t", trials=1)
    with pytest.raises(grasptune.GrasptuneError, match="both named"):
        grasptune.tune(part=[RING, RING], out=tmp_path / "t", trials=1)


def test_a_dataset_carries_its_own_cell(tmp_path):
    grasptune.synth("hinge", 1, tmp_path / "d", seed=1)
    with pytest.raises(ValueError, match="cell"):
        grasptune.Evaluator(str(tmp_path / "d"), cell=PAPER)
    with pytest.raises(ValueError, match="cell"):
        grasptune.tune(dataset=tmp_path / "d", cell=PAPER, out=tmp_path / "t", trials=1)


def test_library_errors_name_the_python_keyword(tmp_path):
    # The library checks the budget (`--trials` for the CLI); Python is told `trials`.
    with pytest.raises(grasptune.GrasptuneError, match="parameter `trials`"):
        grasptune.tune("hinge", trials=0, out=tmp_path / "t")
    with pytest.raises(grasptune.GrasptuneError, match="parameter `n_scenes`"):
        grasptune.Evaluator("hinge", n_scenes=0)
