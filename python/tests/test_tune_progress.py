"""tune(progress=...) and Evaluator.tune: the callback's calls, its exceptions, budgets in scene
evaluations, and the same per-scene values as the evaluator."""

import math

import pytest

import grasptune

SMALL = dict(object="hinge", n_scenes=6, scene_seed=3, jobs=1)


def test_samplers_are_listed_default_first():
    assert grasptune.SAMPLERS[0] == "default"
    assert {"random", "tpe", "cmaes"} <= set(grasptune.SAMPLERS)


def test_tune_calls_progress_with_monotone_done_and_the_best_so_far(tmp_path):
    calls = []
    summary = grasptune.tune(**SMALL, trials=4, out=tmp_path / "run", progress=lambda *a: calls.append(a))
    assert [c[0] for c in calls] == [1, 2, 3, 4]
    assert all(c[1] == 4 for c in calls)
    bests = [c[2] for c in calls]
    assert bests[0] is not None, "the first trial is never raced, so it is complete"
    assert all(0.0 <= b <= 1.0 for b in bests)
    assert bests == sorted(bests), "the best so far never decreases"
    assert summary["trials"] == 4


def test_an_exception_in_progress_stops_tune_and_propagates_and_resume_continues(tmp_path):
    out = tmp_path / "run"
    seen = []

    def stop_at_two(done, total, best):
        seen.append(done)
        if done == 2:
            raise RuntimeError("enough after two")

    with pytest.raises(RuntimeError, match="enough after two"):
        grasptune.tune(**SMALL, trials=5, out=out, progress=stop_at_two)
    assert seen == [1, 2], "no call after the one that raised"
    assert (out / "journal.jsonl").exists() and not (out / "config.toml").exists()

    resumed = []
    summary = grasptune.tune(**SMALL, trials=5, out=out, resume=True, progress=lambda d, t, b: resumed.append(d))
    assert resumed == [3, 4, 5], "the two journaled trials are kept, not re-run"
    assert summary["trials"] == 5


def test_progress_must_be_callable(tmp_path):
    with pytest.raises(TypeError, match="progress"):
        grasptune.tune(**SMALL, trials=2, out=tmp_path / "run", progress=3)
    ev = grasptune.Evaluator("hinge", n_scenes=2, scene_seed=3)
    with pytest.raises(TypeError, match="progress"):
        ev.tune(trials=1, progress="loud")


@pytest.fixture(scope="module")
def hinge():
    return grasptune.Evaluator("hinge", n_scenes=6, scene_seed=3)


def scene_value(ev, i, params):
    try:
        r = ev.evaluate_scene(i, params)
    except grasptune.GrasptuneError:
        return 0.0
    return r["score"] if r["counted"] else 0.0


def test_evaluator_tune_spends_the_scene_budget_and_values_match_the_evaluator(hinge):
    r = hinge.tune("default", max_scene_evals=20, seed=1, scenes=[0, 1, 2, 3])
    trials = r["trials"]
    cumulative = [t["scene_evals"] for t in trials]
    assert cumulative == sorted(cumulative) and cumulative[-1] == r["scene_evals"]
    # It stops once 20 are spent: the last trial may cross the limit, the one before may not.
    assert 20 <= r["scene_evals"] < 20 + 4 and (len(cumulative) < 2 or cumulative[-2] < 20)
    assert all(t["scenes_evaluated"] == 4 for t in trials if t["state"] == "complete")
    for t in trials[:2]:
        if t["state"] == "complete":
            expected = sum(scene_value(hinge, i, t["params"]) for i in range(4)) / 4
            assert math.isclose(t["value"], expected, rel_tol=1e-12)
    complete = [t for t in trials if t["state"] == "complete"]
    assert r["best"]["value"] == max(t["value"] for t in complete)
    assert set(r["best"]["params"]) == {s["name"] for s in grasptune.search_space("suction")}
    # Deterministic per seed.
    again = hinge.tune("default", max_scene_evals=20, seed=1, scenes=[0, 1, 2, 3])
    assert [t["params"] for t in again["trials"]] == [t["params"] for t in trials]


@pytest.mark.parametrize("sampler", ["default", "random"])
def test_evaluator_tune_starts_from_the_defaults_unless_told_not_to(hinge, sampler):
    searched = {s["name"] for s in grasptune.search_space("suction")}
    default = {k: v for k, v in grasptune.default_params("suction").items() if k in searched}
    warm = hinge.tune(sampler, trials=2, seed=0, scenes=[0, 1])
    assert warm["trials"][0]["params"] == default
    assert warm["trials"][1]["params"] != default
    cold = hinge.tune(sampler, trials=2, seed=0, scenes=[0, 1], warm_start=False)
    assert cold["trials"][0]["params"] != default
    # The later points are the same either way: Sobol start points and random draws go by trial id.
    assert cold["trials"][1]["params"] == warm["trials"][1]["params"]


@pytest.mark.parametrize("sampler", grasptune.SAMPLERS)
def test_every_sampler_runs_on_the_evaluator(hinge, sampler):
    r = hinge.tune(sampler, trials=3, seed=0, scenes=[0, 1])
    assert len(r["trials"]) == 3 and r["sampler"] == sampler and r["best"] is not None


def test_evaluator_tune_progress_and_its_exception(hinge):
    calls = []
    hinge.tune("random", trials=3, scenes=[0, 1], progress=lambda *a: calls.append(a))
    assert [c[0] for c in calls] == [1, 2, 3] and all(c[1] == 3 for c in calls)
    calls = []
    hinge.tune("random", max_scene_evals=4, scenes=[0, 1], racing=False, progress=lambda *a: calls.append(a))
    assert [c[0] for c in calls] == [1, 2] and all(c[1] is None for c in calls)

    def boom(done, total, best):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        hinge.tune("random", trials=3, scenes=[0, 1], progress=boom)


def test_evaluator_tune_bad_arguments(hinge):
    with pytest.raises(ValueError, match="budget"):
        hinge.tune("default")
    with pytest.raises(ValueError, match="sampler"):
        hinge.tune("annealing", trials=2)
    with pytest.raises(ValueError, match="max_scene_evals"):
        hinge.tune(max_scene_evals=0)
    with pytest.raises(ValueError, match="trials"):
        hinge.tune(trials=0)
    with pytest.raises(ValueError, match="jobs"):
        hinge.tune(trials=1, jobs=0)
    with pytest.raises(IndexError):
        hinge.tune(trials=1, scenes=[0, 99])
    with pytest.raises(ValueError, match="scenes"):
        hinge.tune(trials=1, scenes=[])
