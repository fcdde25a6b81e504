#!/usr/bin/env python3
"""Tune one object type's estimator parameters with Optuna, scene by scene with pruning.

The scenes (simulated bins of one object type) are built once by a `grasptune.Evaluator`; every trial
samples the hand's search space (`grasptune.search_space`), scores the sampled config one scene at a
time, reports the running mean after each scene and stops early when Optuna's pruner says the trial is
hopeless. Finally the best params are compared with the defaults on held-out scenes (other seeds).

    python examples/optuna_tune.py --object hinge --trials 20 --scenes 20
"""

import argparse
import time

import optuna

import grasptune


def suggest(trial: optuna.Trial, space):
    """One config sampled from grasptune's search space."""
    params = {}
    for s in space:
        if s["type"] == "float":
            params[s["name"]] = trial.suggest_float(s["name"], s["low"], s["high"], log=s["log"])
        elif s["type"] == "int":
            params[s["name"]] = trial.suggest_int(s["name"], s["low"], s["high"])
        else:
            params[s["name"]] = trial.suggest_categorical(s["name"], s["choices"])
    return params


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--object", default="hinge", help="object type (see grasptune.object_types())")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--scenes", type=int, default=20, help="tuning scenes")
    ap.add_argument("--test-scenes", type=int, default=20, help="held-out scenes for the final report")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    start = time.perf_counter()
    ev = grasptune.Evaluator(args.object, n_scenes=args.scenes, scene_seed=args.seed)
    space = grasptune.search_space(ev.hand)
    print(f"{ev!r}: {len(space)} parameters; scenes built in {time.perf_counter() - start:.1f} s")

    def objective(trial: optuna.Trial) -> float:
        params = suggest(trial, space)
        scores = []
        for i in range(len(ev)):
            r = ev.evaluate_scene(i, params)
            if r["counted"]:
                scores.append(r["score"])
            mean = sum(scores) / len(scores) if scores else 0.0
            trial.report(mean, step=i)
            if trial.should_prune():
                raise optuna.TrialPruned()
        return mean

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.seed),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=max(1, args.scenes // 4)),
    )
    # The defaults as the first trial, so the study starts from a known baseline.
    study.enqueue_trial({s["name"]: s["default"] for s in space})
    study.optimize(objective, n_trials=args.trials)

    pruned = sum(t.state == optuna.trial.TrialState.PRUNED for t in study.trials)
    print(f"{len(study.trials)} trials ({pruned} pruned) in {time.perf_counter() - start:.1f} s")
    print(f"best value (tuning scenes): {study.best_value:.3f}")
    print("best params:")
    for k, v in study.best_params.items():
        print(f"  {k} = {v!r}")

    test = grasptune.Evaluator(args.object, n_scenes=args.test_scenes, scene_seed=args.seed + 1_000_003)
    default, tuned = test.evaluate()["score"], test.evaluate(study.best_params)["score"]
    print(f"held-out scenes ({len(test)}): default {default:.3f} -> tuned {tuned:.3f}")


if __name__ == "__main__":
    main()
