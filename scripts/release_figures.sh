#!/usr/bin/env bash
# The README's results table: for each of the nine types, the defaults and the shipped tuned config
# (reports/example/tuned/TYPE.toml) evaluated on release scenes, bin clearing first.
#
# Release scenes: scene seed 9000 (and up: RELEASE_SEED), kept for these figures only. No default,
# no tuning run and no development decision looks at them; develop on seeds 100-300 instead.
#
#   bash scripts/release_figures.sh [SCENES]      # default 20 piles a type
#   RELEASE_TYPES="nugget potato" bash scripts/release_figures.sh   # re-evaluate only these types
#                                                 # (the table reads the others' earlier JSON)
#
# Writes reports/release/TYPE-{default,tuned}.json (`eval --summary`) and prints a Markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
scenes="${1:-20}"
seed="${RELEASE_SEED:-9000}"
cargo build --release --locked --quiet
out=reports/release
mkdir -p "$out"
for type in ${RELEASE_TYPES:-nugget potato banana cable flat_cable soap_bottle mayo_packet plastic_part hinge}; do
    ./target/release/grasptune eval --object "$type" --scenes "$scenes" --scene-seed "$seed" \
        --summary "$out/$type-default.json" > /dev/null
    ./target/release/grasptune eval --object "$type" --scenes "$scenes" --scene-seed "$seed" \
        --config "reports/example/tuned/$type.toml" --summary "$out/$type-tuned.json" > /dev/null
done
python3 - "$out" "$scenes" "$seed" <<'EOF'
import json, sys
out, scenes, seed = sys.argv[1], sys.argv[2], sys.argv[3]
# The paper's Tables 1 and 2: successes per try of the real robot.
paper = {"nugget": 100.0, "potato": 99.4, "banana": 88.7, "cable": 97.5, "flat_cable": 97.4,
         "soap_bottle": 100.0, "mayo_packet": 95.0, "plastic_part": 95.5, "hinge": 97.3}
print(f"| type | hand | success per try, default | tuned | objects removed, default | tuned | top-1, default | tuned | paper (per try) | main failures, tuned |")
print("|---|---|---|---|---|---|---|---|---|---|")
for t, p in paper.items():
    d = json.load(open(f"{out}/{t}-default.json"))
    u = json.load(open(f"{out}/{t}-tuned.json"))
    dc, uc = d["clearing"], u["clearing"]
    pct = lambda x: f"{100 * x:.1f} %"
    fails = sorted(uc["failures"].items(), key=lambda kv: -kv[1])[:3]
    ends = ", ".join(f"{k} {n}" for k, n in sorted(uc["ends"].items()))
    print(f"| {t} | {d['hand']} | {pct(dc['success_per_try'])} | {pct(uc['success_per_try'])} | "
          f"{dc['objects_removed']}/{dc['objects']} = {pct(dc['objects_removed_share'])} | "
          f"{uc['objects_removed']}/{uc['objects']} = {pct(uc['objects_removed_share'])} | "
          f"{pct(d['top1_success'])} | {pct(u['top1_success'])} | {p:.1f} % | "
          + ", ".join(f"{k} {n}" for k, n in fails) + f" (ends: {ends}) |")
print(f"\n{scenes} piles a type, scene seed {seed}; robot placement error on.")
EOF
