#!/usr/bin/env bash
# The README's pictures: one Diff-Transfer run per task (seed 0, its default hard target; a shape task's
# frame shows the source and the target object), then a
# frame of each run, and a GIF and a plot of Close Grill's. From the repository root, after `make venv
# interfaces`:  bash docs/figures.sh
set -euo pipefail
dt=${DIFFTRANSFER:-.venv/bin/difftransfer}
out=docs/figures
runs=$(mktemp -d)
mkdir -p "$out"
for task in close_grill change_clock open_door open_drawer open_drawer_handle open_door_width; do
  bag=$("$dt" transfer --task "$task" --seed 0 --out "$runs" --json | python3 -c 'import json, sys; print(json.load(sys.stdin)["bag"])')
  "$dt" render "$bag" --out "$out/$task.png"
  if [ "$task" = close_grill ]; then
    "$dt" render "$bag" --out "$out/$task.gif" --width 240 --height 180 --fps 10
    "$dt" plot "$bag" --out "$out/${task}_plot.png"
  fi
done
rm -rf "$runs"
