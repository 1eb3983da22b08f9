#!/usr/bin/env bash
# The Chapter 6 time-step study as a picture: t_R/t_R(Δt → 0) against Δt/t_c for each model and
# spring (thesis Fig. 6.5, 6.6, 6.9), from the relaxation runs of a database.
#
#   scripts/plot-timestep.sh [DB] [SELECTION] [OUT.svg]
#
# DB defaults to jobs/polydem.db, SELECTION (an SQL condition over relaxation_runs) to the
# small study at k_n = 4e8 N/m, OUT to docs/timestep.png (.png or .svg). Needs gnuplot (installed with apt-get
# when missing and run as root).
set -euo pipefail
cd "$(dirname "$0")/.."
db=${1:-jobs/polydem.db}
where=${2:-"job = 'chapter6-timestep-small' AND kn = 4e8"}
out=${3:-docs/timestep.png}
case "$out" in
    *.svg) terminal="svg size 760,480 dynamic font 'sans,12'" ;;
    *) terminal="pngcairo size 760,480 font 'sans,10'" ;;
esac
polydem=${POLYDEM:-target/release/polydem}
if ! command -v gnuplot > /dev/null; then
    if [ "$(id -u)" = 0 ]; then
        apt-get install -y gnuplot-nox > /dev/null
    else
        echo "gnuplot is missing: apt-get install gnuplot-nox" >&2
        exit 1
    fi
fi
[ -x "$polydem" ] || cargo build --release --quiet
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$polydem" analyze relaxation --db "$db" --where "$where" --format csv > "$tmp/all.csv"
# One data file per (shape, loading, rotation, spring): Δt/t_c and t_R over its limit (or over
# t_R at the smallest step when there is no closed-form limit).
awk -F, -v dir="$tmp" '
    NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
    $1 ~ /^run / && $(col["t_r"]) != "" {
        rot = $(col["rotation"]) == 1 ? "rotation" : "no rotation"
        name = $(col["shape"]) ", " rot ", " $(col["tangential"])
        ref = $(col["limit"]) != "" ? $(col["limit"]) : 0
        if (ref == 0) next
        file = dir "/" $(col["shape"]) "-" $(col["rotation"]) "-" $(col["tangential"]) ".dat"
        if (!(file in seen)) { seen[file] = 1; print "# " name > file; order[++n] = file }
        print $(col["dt_over_tc"]), $(col["t_r"]) / ref >> file
    }
    END { for (k = 1; k <= n; k++) print order[k] > dir "/series" }
' "$tmp/all.csv"
for f in $(cat "$tmp/series"); do sort -g -o "$f.sorted" <(grep -v '^#' "$f"); done
plot=""
while read -r f; do
    title=$(head -1 "$f" | sed 's/^# //')
    style="linespoints"
    case "$f" in *cundall*) dash="dt 2" ;; *) dash="dt 1" ;; esac
    plot+="${plot:+, }'$f.sorted' using 1:2 with $style $dash lw 2 pt 7 ps 0.6 title '$title'"
done < "$tmp/series"
gnuplot <<GP
set terminal $terminal
set output '$out'
set logscale x
set format x '10^{%L}'
set xrange [5e-5:0.2]
set yrange [0:1.08]
set xlabel 'Δt / t_c'
set ylabel 't_R / t_R(Δt → 0)'
set key bottom left
set grid
set title 'Two-particle relaxation (thesis Sec. 6.2–6.3): Cundall (dashed) and geometric spring'
plot $plot
GP
echo "wrote $out"
