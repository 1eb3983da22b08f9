#!/usr/bin/env bash
# Peer comparison: particle-steps per second of polydem against LAMMPS on twin scenes, one core
# each, run back to back so that both see the same machine load. Not run by CI; no test uses it.
#
#   scripts/bench-vs-lammps.sh [STEPS]      (default 2500 timed steps per scene, in 5 blocks)
#
# Scenes (README, Performance, says how the twins match and differ):
#   discs static   polydem `bench` scene discs-4096 verlet+cundall (4096 bidisperse frictional
#                  Hookean discs, φ = 0.84, fully periodic) against LAMMPS gran/hooke/history on
#                  the very same discs, positions and velocities (exported by polydem), 2D,
#                  fix nve/sphere disc + fix enforce2d, same K_n, K_t, damping, μ, Δt and skin.
#   discs sheared  the same LAMMPS scene under Lees–Edwards shear (triclinic box, fix deform xy
#                  erate, remap v). polydem has no sheared disc scene: it is compared with
#                  polydem's sheared cell (shear-32x32 gear+cundall: 1024 polygons between driven
#                  rough layers, periodic in x only) and with polydem's static discs.
#   polygons       polydem polygons-4096 gear+cundall (64×64 Voronoi cells, fully periodic, dense)
#                  against LAMMPS's BODY package: 4096 rounded hexagons (atom_style body
#                  rounded/polygon, pair_style body/rounded/polygon, fix nve/body + enforce2d),
#                  laid touch-free and compressed with fix deform until neighbouring flats overlap.
#                  A different contact law (rounded-edge springs), so only the cost per step is
#                  compared; LAMMPS times blocks of a fifth of the disc blocks' length (it is slow).
# Both programs report the fastest of 5 timed blocks after a 20-step warm-up.
set -euo pipefail

steps=${1:-2500}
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

cargo build --release --locked --manifest-path "$root/Cargo.toml" -q
polydem="$root/target/release/polydem"
export OMP_NUM_THREADS=1

# polydem particle-steps/s of the one bench scene whose name contains $1.
polydem_rate() {
    "$polydem" bench --only "$1" --steps "$steps" | awk 'NR == 2 { print $(NF - 6) }'
}

# N × steps over the fastest loop time of the timed blocks of $1 steps in LAMMPS log $2.
lammps_best() {
    awk -v b="$1" '$1 == "Loop" && $9 == b { r = $12 * b / $4; if (r > best) best = r }
        END { printf "%.3e\n", best }' "$2"
}

# LAMMPS particle-steps/s of the disc twin at shear rate $1 (1/s; 0: static): N × steps over the
# fastest timed block's loop time.
lammps_discs_rate() {
    (cd "$scratch" && lmp -screen none -in "$root/scripts/lammps/discs.in" \
        -var dir "$scratch" -var erate "$1" -var block "$block" -var blocks "$blocks" \
        -log "$scratch/discs-$1.log")
    lammps_best "$block" "$scratch/discs-$1.log"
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

"$polydem" bench --only discs-4096 --write-lammps "$scratch"
# Shear rate of the LAMMPS sheared scene: the box's top and bottom images move at ±γ̇ L/2,
# 0.04 m/s for L = 0.75 m, a few times the discs' initial random speeds (order 0.01 m/s).
erate=0.1

p_discs=$(polydem_rate "discs-4096 verlet+cundall")
l_discs=$(lammps_discs_rate 0)
p_shear=$(polydem_rate "shear-32x32 gear+cundall")
l_shear=$(lammps_discs_rate "$erate")
p_poly=$(polydem_rate "polygons-4096 gear+cundall")
l_poly=$(lammps_polygons_rate)

echo "started: $started; machine: $(nproc) cores available, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); LAMMPS: $(lmp -h | awk -F' - ' '/^Large-scale/ { print $2, $3; exit }'); timed steps: $steps"
echo
echo "| scene | polydem scene | polydem psteps/s | LAMMPS scene | LAMMPS psteps/s | polydem / LAMMPS |"
echo "| --- | --- | ---: | --- | ---: | ---: |"
row() {
    awk -v s="$1" -v ps="$2" -v p="$3" -v ls="$4" -v l="$5" \
        'BEGIN { printf "| %s | %s | %.2e | %s | %.2e | %.2f |\n", s, ps, p, ls, l, p / l }'
}
row "discs static" "discs-4096 verlet+cundall" "$p_discs" "4096 discs gran/hooke/history" "$l_discs"
row "discs sheared" "shear-32x32 gear+cundall (polygons, driven layers)" "$p_shear" \
    "4096 discs, Lees–Edwards γ̇ = $erate/s" "$l_shear"
row "discs sheared vs static" "discs-4096 verlet+cundall (static)" "$p_discs" \
    "4096 discs, Lees–Edwards γ̇ = $erate/s" "$l_shear"
row "polygons" "polygons-4096 gear+cundall" "$p_poly" "4096 rounded hexagons, BODY package" \
    "$l_poly"
