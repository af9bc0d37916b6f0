#!/usr/bin/env bash
# Every protocol of PROTOCOLS.md on the default model, then one report of them all.
#   bash scripts/all_protocols.sh [OUT]    (OUT defaults to out/all; about 7 minutes on one core)
# The analyses of a flexion (fha ... acl-length, joint-moments) reuse one saved flexion (--from).
# A protocol that fails is reported and the others still run; the exit code says whether any did.
set -uo pipefail
OUT=${1:-out/all}
P=params/finger.yaml
mkdir -p "$OUT"
failed=()
run() { echo "== $1"; finger-sim run "$P" --protocol "$@" -q || failed+=("$1"); }
run flexion --out "$OUT/flexion" || true
for a in fha moment-arms coordination force-angle palmar-plate acl-length joint-moments critical-angle-2d; do
  run "$a" --from "$OUT/flexion" --out "$OUT/$a"
done
for e in rest force-hold pcl-dorsal-cut orl-sweep estimate-ligaments; do
  run "$e" --out "$OUT/$e"
done
finger-sim report "$OUT"/*/ --out "$OUT/report.html" || failed+=(report)
if [ ${#failed[@]} -gt 0 ]; then echo "failed: ${failed[*]}"; exit 1; fi
