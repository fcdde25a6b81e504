"""python/bench/compare_tuners.py --quick: a smoke run writes the CSV, the PNG and the table."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

import grasptune
from conftest import ROOT

BENCH = ROOT / "python" / "bench" / "compare_tuners.py"
COLUMNS = ["tuner", "object", "hand", "seed", "budget", "test_score", "tune_score", "scene_evals", "trials",
           "tune_scenes", "test_scenes", "run_seconds"]


def test_quick_comparison_writes_every_row_with_the_expected_columns(tmp_path):
    for module in ("optuna", "scipy", "matplotlib"):
        pytest.importorskip(module, reason=f"{module} is needed by the comparison (pip install {module})")
    out = subprocess.run([sys.executable, str(BENCH), "--quick", "--out-dir", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    with (tmp_path / "compare_tuners.csv").open(newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames == COLUMNS
    gt = [f"gt-{s}" for s in grasptune.SAMPLERS]
    tuners = gt + ["gt-default-cold", "optuna-tpe", "optuna-tpe-warm", "optuna-random", "optuna-tpe-wilcoxon"]
    objects, budgets = ["potato", "hinge"], [6, 12]
    expected = {(t, o, "0", str(b)) for t in tuners for o in objects for b in budgets}
    assert {(r["tuner"], r["object"], r["seed"], r["budget"]) for r in rows} == expected
    assert len(rows) == len(expected)
    for r in rows:
        assert 0.0 <= float(r["test_score"]) <= 1.0
        assert int(r["scene_evals"]) <= int(r["budget"]), "a config is only counted within its budget"
        assert r["hand"] == grasptune.object_types()[r["object"]]
    png = tmp_path / "compare_tuners.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (tmp_path / "compare_tuners.md").read_text()
    assert "| potato | gt-default |" in table and "Goal met" in table

    # --resume keeps the rows and runs nothing new.
    again = subprocess.run([sys.executable, str(BENCH), "--quick", "--resume", "--out-dir", str(tmp_path)],
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    with (tmp_path / "compare_tuners.csv").open(newline="") as f:
        assert list(csv.DictReader(f)) == rows
