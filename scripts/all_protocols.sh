#!/usr/bin/env bash
# Every protocol of PROTOCOLS.md on the default model, then one report of them all.
#   bash scripts/all_protocols.sh [OUT]    (OUT defaults to out/all; about 15 minutes on one core)
# The analyses of a flexion (fha ... acl-length, joint-moments) reuse one saved flexion (--from).
set -euo pipefail
OUT=${1:-out/all}
P=params/finger.yaml
mkdir -p "$OUT"
run() { echo "== $1"; finger-sim run "$P" --protocol "$@" -q; }
run flexion --out "$OUT/flexion"
for a in fha moment-arms coordination force-angle palmar-plate acl-length joint-moments; do
  run "$a" --from "$OUT/flexion" --out "$OUT/$a"
done
for e in rest critical-angle-2d force-hold pcl-dorsal-cut orl-sweep estimate-ligaments; do
  run "$e" --out "$OUT/$e"
done
finger-sim report "$OUT"/*/ --out "$OUT/report.html"
