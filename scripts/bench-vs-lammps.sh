#!/usr/bin/env bash
# Peer comparison: particle-steps per second of polydem against LAMMPS on twin scenes, one core
# each, run back to back so that both see the same machine load. Not run by CI; no test uses it.
#
#   scripts/bench-vs-lammps.sh [STEPS]      (default 2500 timed steps per scene, in 5 blocks)
#   POLYDEM=path/to/polydem scripts/bench-vs-lammps.sh   (time that build instead)
#   ROUNDS=3 scripts/bench-vs-lammps.sh   (three rounds alternating the programs, best of each)
#
# Scenes (docs/benchmarks.md, "Against LAMMPS", says how the twins match and differ):
#   discs static   polydem `bench` scene discs-4096 verlet+cundall (4096 bidisperse frictional
#                  Hookean discs, φ = 0.84, fully periodic) against LAMMPS gran/hooke/history on
#                  the very same discs, positions and velocities (exported by polydem), 2D,
#                  fix nve/sphere disc + fix enforce2d, same K_n, K_t, damping, μ, Δt and skin.
#   discs sheared  polydem `bench` scene discs-shear-4096 verlet+cundall (the same discs cut open
#                  along y, periodic in x, the bottom and top two large diameters made rigid rough
#                  layers moving at ∓v, constant volume) against two LAMMPS scenes: (walls) its
#                  twin, the same discs with the layers moved by fix move linear and their inner
#                  pairs excluded; (Lees–Edwards) what a LAMMPS user would run instead: the static
#                  discs, fully periodic, in a triclinic box under fix deform xy erate (remap v) at
#                  the same nominal shear rate.
#   polygons       polydem polygons-4096 gear+cundall (64×64 Voronoi cells, fully periodic, dense)
#                  against LAMMPS's BODY package: 4096 rounded hexagons (atom_style body
#                  rounded/polygon, pair_style body/rounded/polygon, fix nve/body + enforce2d),
#                  laid touch-free and compressed with fix deform until neighbouring flats overlap.
#                  A different contact law (rounded-edge springs), so only the cost per step is
#                  compared; LAMMPS times blocks of a fifth of the disc blocks' length (it is slow).
# Both programs report the fastest of 5 timed blocks after a 20-step warm-up (and of ROUNDS runs).
set -euo pipefail

steps=${1:-2500}
rounds=${ROUNDS:-1}
started=$(date -u '+%Y-%m-%d %H:%M UTC')
blocks=5
block=$((steps / blocks))
poly_block=$((block / 5 > 20 ? block / 5 : 20))
root=$(cd "$(dirname "$0")/.." && pwd)
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

if ! command -v lmp >/dev/null; then
    if [[ $(id -u) -ne 0 ]]; then
        echo "lmp not found: install the Debian package lammps (apt-get install -y lammps)" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq lammps >/dev/null
fi

# POLYDEM=/path/to/polydem times that binary instead of building this checkout's (to compare
# two builds against the same LAMMPS runs).
if [[ -n "${POLYDEM:-}" ]]; then
    polydem="$POLYDEM"
else
    cargo build --release --locked --manifest-path "$root/Cargo.toml" -q
    polydem="$root/target/release/polydem"
fi
export OMP_NUM_THREADS=1

# polydem particle-steps/s of the one bench scene whose name contains $1.
polydem_rate() {
    "$polydem" bench --only "$1" --steps "$steps" --json |
        awk -F': ' '/"particle_steps_per_s"/ { sub(/,$/, "", $2); print $2; exit }'
}

# N × steps over the fastest loop time of the timed blocks of $1 steps in LAMMPS log $2.
lammps_best() {
    awk -v b="$1" '$1 == "Loop" && $9 == b { r = $12 * b / $4; if (r > best) best = r }
        END { printf "%.3e\n", best }' "$2"
}

# LAMMPS particle-steps/s of input $1 (scripts/lammps/$1.in) on the scene written to $2, at
# shear rate $3 (1/s; 0: static; discs.in only): N × steps over the fastest timed block's loop
# time.
lammps_discs_rate() {
    (cd "$scratch" && lmp -screen none -in "$root/scripts/lammps/$1.in" \
        -var dir "$2" -var erate "$3" -var block "$block" -var blocks "$blocks" \
        -log "$scratch/$1-$3.log")
    lammps_best "$block" "$scratch/$1-$3.log"
}

# LAMMPS particle-steps/s of the rounded hexagons.
lammps_polygons_rate() {
    awk -v nx=64 -v ny=64 -v a=2 -v rd=0.5 -v gap=1.03 -v seed=7 \
        -f "$root/scripts/lammps/hexagons.awk" >"$scratch/hexagons.data"
    (cd "$scratch" && lmp -screen none -in "$root/scripts/lammps/hexagons.in" \
        -var data "$scratch/hexagons.data" -var block "$poly_block" -var blocks "$blocks" \
        -log "$scratch/hexagons.log")
    lammps_best "$poly_block" "$scratch/hexagons.log"
}

"$polydem" bench --only discs-4096 --write-lammps "$scratch/static"
"$polydem" bench --only discs-shear-4096 --write-lammps "$scratch/shear"
# Nominal shear rate of discs-shear-4096 (relative velocity of its layers over the gouge's
# height), given to the Lees–Edwards scene.
erate=$(awk '$2 == "shearrate" { print $4 }' "$scratch/shear/scene.vars")

# The larger of two rates.
best() {
    awk -v a="$1" -v b="$2" 'BEGIN { print (a + 0 > b + 0) ? a : b }'
}

# ROUNDS rounds, the two programs alternating within each, keep each program's fastest: load
# from other processes only ever slows a program down, and comes and goes within minutes.
p_discs=0 l_discs=0 p_shear=0 l_walls=0 l_lees=0 p_poly=0 l_poly=0
for _ in $(seq "$rounds"); do
    p_discs=$(best "$p_discs" "$(polydem_rate "discs-4096 verlet+cundall")")
    l_discs=$(best "$l_discs" "$(lammps_discs_rate discs "$scratch/static" 0)")
    p_shear=$(best "$p_shear" "$(polydem_rate "discs-shear-4096 verlet+cundall")")
    l_walls=$(best "$l_walls" "$(lammps_discs_rate discs-walls "$scratch/shear" 0)")
    l_lees=$(best "$l_lees" "$(lammps_discs_rate discs "$scratch/static" "$erate")")
    p_poly=$(best "$p_poly" "$(polydem_rate "polygons-4096 gear+cundall")")
    l_poly=$(best "$l_poly" "$(lammps_polygons_rate)")
done

echo "started: $started; machine: $(nproc) cores available, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); LAMMPS: $(lmp -h | awk -F' - ' '/^Large-scale/ { print $2, $3; exit }'); timed steps: $steps; rounds: $rounds (best of each program)"
echo
echo "| scene | polydem scene | polydem psteps/s | LAMMPS scene | LAMMPS psteps/s | polydem / LAMMPS |"
echo "| --- | --- | ---: | --- | ---: | ---: |"
row() {
    awk -v s="$1" -v ps="$2" -v p="$3" -v ls="$4" -v l="$5" \
        'BEGIN { printf "| %s | %s | %.2e | %s | %.2e | %.2f |\n", s, ps, p, ls, l, p / l }'
}
row "discs static" "discs-4096 verlet+cundall" "$p_discs" "4096 discs gran/hooke/history" "$l_discs"
row "discs sheared (walls)" "discs-shear-4096 verlet+cundall" "$p_shear" \
    "4096 discs between fix move layers" "$l_walls"
row "discs sheared (Lees–Edwards)" "discs-shear-4096 verlet+cundall" "$p_shear" \
    "4096 discs, Lees–Edwards γ̇ = $(printf '%g' "$erate")/s" "$l_lees"
row "polygons" "polygons-4096 gear+cundall" "$p_poly" "4096 rounded hexagons, BODY package" \
    "$l_poly"
