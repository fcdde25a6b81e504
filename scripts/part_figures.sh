#!/usr/bin/env bash
# The README's "Your own parts" table: each example part of parts/ tuned in the built-in cell, then its
# defaults and its tuned config evaluated on release piles, bin clearing first.
#
# Tuning: 120 simulated piles a part (scene seed 0: 80 tuning, 40 held out for choosing the export),
# 40 trials, racing, seed 0, clearing confirmation on 12 piles. Release piles: scene seed 9000 (and up:
# RELEASE_SEED), never seen by a tuning run or a development decision (see release_figures.sh).
#
#   bash scripts/part_figures.sh [PILES]      # default 20 release piles a part
#   PARTS="ring" bash scripts/part_figures.sh  # only these parts (the table reads the others' JSON)
#
# The quirky block (30 x 20 x 10 mm) is narrower than the paper cell's 20 mm cup, so it runs in the
# same cell with a 15 mm cup: the cell's hand is the base of every config evaluated in it.
#
# Writes reports/parts/PART/ (the tuning run), reports/parts/PART-{default,tuned}.json (`eval
# --summary`) and prints a Markdown table. About an hour on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
piles="${1:-20}"
seed="${RELEASE_SEED:-9000}"
cargo build --release --locked --quiet
out=reports/parts
mkdir -p "$out"
# The paper cell with a 15 mm cup (cup_radius 7.5 mm), for the quirky block.
small_cup="$out/paper_15mm_cup.toml"
{ cat cells/paper.toml; printf '\n[suction.hand]\ncup_radius = 0.0075\n'; } > "$small_cup"
bin=./target/release/grasptune
for part in ${PARTS:-hex_nut_m16 ring spur_gear_m2_z24 bracket quirky_block}; do
    cell=cells/paper.toml
    [ "$part" = quirky_block ] && cell="$small_cup"
    rm -rf "${out:?}/$part"
    $bin tune --cell "$cell" --part "parts/$part.toml" --scenes 120 --test-fraction 0.3334 --trials 40 \
        --jobs 2 --seed 0 --clearing-piles 12 --out "$out/$part" > "$out/$part.log"
    $bin eval --cell "$cell" --part "parts/$part.toml" --scenes "$piles" --scene-seed "$seed" \
        --summary "$out/$part-default.json" > /dev/null
    $bin eval --cell "$cell" --part "parts/$part.toml" --scenes "$piles" --scene-seed "$seed" \
        --config "$out/$part/config.toml" --summary "$out/$part-tuned.json" > /dev/null
done
python3 - "$out" "$piles" "$seed" <<'EOF'
import json, sys
out, piles, seed = sys.argv[1], sys.argv[2], sys.argv[3]
print("| part | hand | success per try, default | tuned | objects removed, default | tuned | top-1, default | tuned | main failures, tuned |")
print("|---|---|---|---|---|---|---|---|---|")
for p in ["hex_nut_m16", "ring", "spur_gear_m2_z24", "bracket", "quirky_block"]:
    try:
        d = json.load(open(f"{out}/{p}-default.json"))
        u = json.load(open(f"{out}/{p}-tuned.json"))
    except FileNotFoundError:
        continue
    dc, uc = d["clearing"], u["clearing"]
    pct = lambda x: f"{100 * x:.1f} %"
    fails = sorted(uc["failures"].items(), key=lambda kv: -kv[1])[:3]
    ends = ", ".join(f"{k} {n}" for k, n in sorted(uc["ends"].items()))
    print(f"| {p} | {d['hand']} | {pct(dc['success_per_try'])} | {pct(uc['success_per_try'])} | "
          f"{dc['objects_removed']}/{dc['objects']} = {pct(dc['objects_removed_share'])} | "
          f"{uc['objects_removed']}/{uc['objects']} = {pct(uc['objects_removed_share'])} | "
          f"{pct(d['top1_success'])} | {pct(u['top1_success'])} | "
          + ", ".join(f"{k} {n}" for k, n in fails) + f" (ends: {ends}) |")
print(f"\n{piles} release piles a part, scene seed {seed}; robot placement error on.")
EOF
