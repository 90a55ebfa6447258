#!/usr/bin/env bash
# The paper's four tests (section 10) under sp, pic and egak, test 1's shapes at any
# orientation, then docs/paper-results.md.
#
#   scripts/reproduce_paper.sh [OUT]      # default OUT = out/paper
#
# Each test is one `spsim compare` into OUT/<deck>/ (the runs, compare.md, compare.csv,
# plots); scripts/paper_report.py then puts our figures beside the paper's. A test
# whose compare fails is reported and the others still run; the exit code is then 1.
set -u
cd "$(dirname "$0")/.."
python=${PYTHON:-python}
out=${1:-out/paper}
started=$(date +%s)
status=0
# Test 4: a cap on the cycles, so a method whose time step collapses is reported as failed
# instead of running for hours (pic needs about 1600 cycles, sp 900, egak 700).
cap_test4="run.max_cycles=3000"
for deck in test1_cruciform test2_steady_shock test3_point_explosion test4_converging_shell; do
  echo "== $deck" >&2
  sets=()
  if [ "$deck" = test4_converging_shell ]; then sets=(--set "$cap_test4"); fi
  "$python" -m spsim compare "configs/paper/$deck.toml" --methods sp,pic,egak "${sets[@]}" \
    --out "$out/$deck" --overwrite || { echo "$deck: spsim compare exit $?" >&2; status=1; }
done
echo "== shapes at any orientation" >&2
"$python" scripts/shapes_translation.py > "$out/shapes_translation.md" \
  || { echo "shapes_translation: exit $?" >&2; status=1; }
seconds=$(( $(date +%s) - started ))
"$python" scripts/paper_report.py "$out" --seconds "$seconds" \
  --command "scripts/reproduce_paper.sh${1:+ $1}" || status=1
exit $status
