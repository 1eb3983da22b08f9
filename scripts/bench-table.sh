#!/usr/bin/env bash
# Measure the standard scenes with `polydem bench` and write the result as the "Current" table at
# the top of docs/benchmarks.md (between the markers current:begin / current:end), with the
# commit, machine, date and load in its header instead of in every line. The history below the
# markers is left as it is.
#
#   scripts/bench-table.sh [--steps N] [--threads 1,2] [--binary PATH]
#
# Run it on an idle machine (the load average goes into the header): the machines are shared,
# and rows measured beside other work are slower by an unknown factor.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=1000
threads=1,2
binary=target/release/polydem
while [ $# -gt 0 ]; do
    case "$1" in
        --steps) steps="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --binary) binary="$2"; shift 2 ;;
        *) echo "bench-table.sh: unknown option $1 (known: --steps N, --threads LIST, --binary PATH)" >&2; exit 2 ;;
    esac
done
if [ "$binary" = target/release/polydem ]; then
    cargo build --release --locked --quiet
fi
page=docs/benchmarks.md
grep -q '<!-- current:begin -->' "$page" && grep -q '<!-- current:end -->' "$page" || {
    echo "bench-table.sh: $page has no <!-- current:begin --> / <!-- current:end --> markers" >&2
    exit 1
}
commit=$(git rev-parse --short HEAD)
dirty=$(git status --porcelain --untracked-files=no | grep -q . && echo " (with uncommitted changes)" || true)
cpu=$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1)
cores=$(nproc)
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
date=$(date -u +%Y-%m-%dT%H:%MZ)
table=$("$binary" bench --steps "$steps" --threads "$threads")
load_after=$(cut -d' ' -f1-3 /proc/loadavg)
block=$(mktemp)
{
    echo '<!-- current:begin -->'
    echo '## Current'
    echo
    echo "Made by \`scripts/bench-table.sh --steps $steps --threads $threads\` at commit $commit$dirty,"
    echo "$date, on ${cpu:-an unknown CPU} with $cores cores; load average $load_before before, $load_after after."
    echo
    echo '```'
    echo "$table"
    echo '```'
    echo '<!-- current:end -->'
} > "$block"
python3 - "$page" "$block" <<'PY'
import sys
page, block = sys.argv[1], sys.argv[2]
text = open(page).read()
a = text.index('<!-- current:begin -->')
b = text.index('<!-- current:end -->') + len('<!-- current:end -->')
open(page, 'w').write(text[:a] + open(block).read().rstrip('\n') + text[b:])
PY
rm -f "$block"
echo "bench-table.sh: wrote the current table of $page (commit $commit, $date)"
