#!/usr/bin/env bash
# Issue 20's behaviour check: runs every shipped world with the current `mrl` and compares its
# summary.json (without the wall-clock fields) with the copy made before the redesign, and the
# rt_circle MCAP's bytes with the sha256 of the one made before. Removed once the redesign is
# done. Usage: bash .ci/redesign-baseline/compare.sh [MRL_BINARY]   (run from the repo root)
# To remake the copy (only before the redesign): MAKE=1 bash .ci/redesign-baseline/compare.sh
set -eu
mrl=${1:-${CARGO_TARGET_DIR:-$HOME/.cache/mrl-target}/release/mrl}
here=.ci/redesign-baseline
out=$(mktemp -d)
strip() { python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); [d.pop(k,None) for k in ("wall_time_s","real_time_factor")]; print(json.dumps(d,indent=1,sort_keys=True))' "$1"; }
fail=0
for w in worlds/*.toml; do
  n=$(basename "$w" .toml); [ "$n" = Cargo ] && continue
  if [ "$n" = rt_circle ]; then "$mrl" run "$w" --out "$out/$n" --quiet --no-rrd >/dev/null
  else "$mrl" run "$w" --out "$out/$n" --quiet --no-rrd --no-mcap >/dev/null; fi
  if [ "${MAKE:-0}" = 1 ]; then strip "$out/$n/summary.json" > "$here/$n.summary.json"; continue; fi
  if strip "$out/$n/summary.json" | cmp -s - "$here/$n.summary.json"; then echo "same     $n summary.json"
  else echo "DIFFERS  $n summary.json"; strip "$out/$n/summary.json" | diff "$here/$n.summary.json" - | head -10; fail=1; fi
done
sum=$(sha256sum "$out/rt_circle/run.mcap" | cut -d' ' -f1)
if [ "${MAKE:-0}" = 1 ]; then echo "$sum" > "$here/rt_circle.mcap.sha256"; echo "baseline written"; exit 0; fi
if [ "$sum" = "$(cat $here/rt_circle.mcap.sha256)" ]; then echo "same     rt_circle run.mcap (sha256 $sum)"
else echo "DIFFERS  rt_circle run.mcap (sha256 $sum)"; fail=1; fi
rm -rf "$out"
exit $fail
