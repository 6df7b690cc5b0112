#!/usr/bin/env bash
# `make demo`: what raap can run end to end today. The foundation issue ships the model layer, so the demo
# checks every installed model and runs each on real photos and task phrases. The full RAAP demo (memory from
# the simulation benchmark, trained predictor, queries, MAE table, overlays) replaces this with the query work.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release
out=target/demo
mkdir -p "$out"
photos=.raap/data/photos

echo "== raap demo (foundation stage: models only; retrieval, prediction and execution are not built yet)"
echo "== 1. installed models, checksums verified"
"$bin/raap-models" check
echo
echo "== 2. image embeddings (DINOv2 ViT-S/14) of real photos (the stereo pair motorcycle_left/right is near-identical)"
"$bin/raap-models" embed-image "$photos/coffee.png" "$photos/chelsea.png" "$photos/astronaut.png" "$photos/rocket.jpg" "$photos/motorcycle_left.png" "$photos/motorcycle_right.png"
echo
echo "== 3. task-text embeddings (all-MiniLM-L6-v2)"
"$bin/raap-models" embed-text "open the drawer" "pull the drawer open" "open the microwave" "close the drawer" "pick up the mug"
echo
echo "== 4. salient-object segmentation (ISNet) of the coffee photo"
"$bin/raap-models" segment "$photos/coffee.png" --out "$out/coffee_mask.png"
echo
echo "demo outputs in $out/"
