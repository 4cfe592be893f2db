#!/bin/bash
# Byte-for-byte outputs of a set of runs, to show that a refactoring changed nothing:
#   benchmarks/output_hashes.sh OUT_DIR            (from the repository root; ~2-4 min)
#   diff BEFORE/hashes.txt AFTER/hashes.txt && diff BEFORE/exits.txt AFTER/exits.txt
# Runs every built-in scenario for 3,000 s (seeds 1 and 2 under euclidean and estimated, seed 3
# under traffic: reserve) and every scenario in tests/data/repro for 4,000 s, without figures;
# writes OUT_DIR/hashes.txt (sha256 of every output file) and OUT_DIR/exits.txt (runs that exit
# non-zero: 'disruption' under reserve is refused, exit 2, by design). Use AGVFLEET=... to run
# another checkout's command.
set -e
OUT=$1; [ -n "$OUT" ] || { echo "usage: $0 OUT_DIR" >&2; exit 2; }
ROOT=$(cd "$(dirname "$0")/.." && pwd)
A=${AGVFLEET:-$ROOT/.venv/bin/agvfleet}
rm -rf "$OUT"; mkdir -p "$OUT"; : > "$OUT/exits.txt"
run() { name=$1; shift; "$A" run "$@" --out "$OUT/$name" --no-figures --no-progress >/dev/null 2>"$OUT/$name.err" \
        || echo "exit $? $name" >> "$OUT/exits.txt"; }
for sc in $(ls "$ROOT"/agvfleet/scenarios/ | sed -n "s/\.yaml$//p"); do
  for seed in 1 2; do
    for pol in euclidean estimated; do run "$sc-$seed-$pol" "$ROOT/agvfleet/scenarios/$sc.yaml" --seed $seed --policy $pol --until 3000; done
  done
  run "$sc-reserve" "$ROOT/agvfleet/scenarios/$sc.yaml" --seed 3 --traffic reserve --until 3000
done
for f in "$ROOT"/tests/data/repro/*.yaml; do run "repro-$(basename "$f" .yaml)" "$f" --until 4000; done
(cd "$OUT" && find . -type f ! -name '*.err' ! -name hashes.txt ! -name exits.txt | sort | xargs sha256sum > hashes.txt)
echo "$(wc -l < "$OUT/hashes.txt") files hashed in $OUT/hashes.txt; $(wc -l < "$OUT/exits.txt") non-zero exits in $OUT/exits.txt"
