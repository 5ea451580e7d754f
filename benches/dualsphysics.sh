#!/usr/bin/env bash
# Side-by-side speed of verisph and DualSPHysics' CPU solver on DualSPHysics' own example
# CaseDambreakVal2D (dp = 0.01: 20 000 fluid particles) to t = 0.1 s without output, on 1 and 2
# threads, median of 3 runs each; prints the wall times, fluid particle-steps per second and the
# ratio. The user builds DualSPHysics (never vendored here) and gives its bin directory and the
# case's _Def.xml:
#
#   benches/dualsphysics.sh /path/to/DualSPHysics/bin/linux \
#       /path/to/DualSPHysics/examples/main/01_DamBreak/CaseDambreakVal2D_Def.xml
#
# verisph runs benches/scenes/dambreak-val2d.toml (the same geometry and physics: Wendland,
# h = √2 dp, c0 = 20 √(g·2 m), CFL 0.2, α = 0.02, DDT2 δ = 0.1, one layer of dynamic wall
# particles; both integrate with Verlet, as the case ships: one evaluation per step, Euler
# every 40 steps). SCHEME=leapfrog runs verisph's kick–drift–kick instead (two pair passes per
# step). Without arguments only verisph runs.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-}
DEF=${2:-}
RUNS=${RUNS:-3}
SCHEME=${SCHEME:-verlet}
TMAX=0.1
cargo build --release --quiet
VERISPH=target/release/verisph
SCENE=benches/scenes/dambreak-val2d.toml
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }

verisph_run() { # threads -> "seconds steps fluid"
    local line
    line=$(RAYON_NUM_THREADS=$1 "$VERISPH" run "$SCENE" --set "integrator.scheme=\"$SCHEME\"" --out "$work/v" 2>&1 | grep '^done:')
    local fluid steps secs
    fluid=$(sed -E 's/^done: ([0-9]+) fluid.*/\1/' <<<"$line")
    steps=$(sed -E 's/.* ([0-9]+) steps in.*/\1/' <<<"$line")
    secs=$(sed -E 's/.* steps in ([0-9.]+) s.*/\1/' <<<"$line")
    echo "$secs $steps $fluid"
}

dsph_run() { # threads -> "seconds steps fluid"
    local out="$work/d$1"
    local t0 t1 steps fluid
    t0=$(date +%s.%N)
    "$DSPH" -cpu -ompthreads:"$1" "$work/case/CaseDambreakVal2D" "$out" -dirdataout data \
        -svres -sv:none -tmax:$TMAX -tout:$TMAX >"$work/dsph$1.log" 2>&1
    t1=$(date +%s.%N)
    steps=$(grep -m1 -oE 'Steps[^0-9]*[0-9]+' "$out/Run.out" 2>/dev/null | grep -oE '[0-9]+$' || echo "")
    fluid=$(grep -m1 -oE 'Fluid particles[^0-9]*[0-9]+|Np=[0-9]+' "$out/Run.out" 2>/dev/null | grep -oE '[0-9]+$' || echo 20000)
    echo "$(echo "$t1 - $t0" | bc -l) ${steps:-NA} ${fluid:-20000}"
}

report() { # name threads runs... (each "secs steps fluid")
    local name=$1 threads=$2; shift 2
    local secs steps fluid
    secs=$(printf '%s\n' "$@" | awk '{print $1}' | median)
    steps=$(printf '%s\n' "$@" | awk '{print $2}' | head -1)
    fluid=$(printf '%s\n' "$@" | awk '{print $3}' | head -1)
    local rate="NA"
    if [[ $steps != NA ]]; then
        rate=$(echo "$fluid * $steps / $secs / 1000000" | bc -l)
        rate=$(printf '%.2f' "$rate")
    fi
    printf '| %s | %s | %s | %s | %.1f | %s |\n' "$name" "$threads" "$fluid" "$steps" "$secs" "$rate" >&2
    echo "$rate $secs"
}

echo "| program | threads | fluid particles | steps to $TMAX s | wall s (median of $RUNS) | M fluid particle-steps/s |" >&2
echo "|---|---|---|---|---|---|" >&2
declare -A V D
for th in 1 2; do
    runs=()
    for _ in $(seq "$RUNS"); do runs+=("$(verisph_run "$th")"); done
    V[$th]=$(report "verisph ($SCHEME)" "$th" "${runs[@]}")
done
if [[ -n $BIN ]]; then
    GENCASE=$(ls "$BIN"/GenCase*linux64 | head -1)
    DSPH=$(ls "$BIN"/DualSPHysics*CPU_linux64 | head -1)
    export LD_LIBRARY_PATH=${LD_LIBRARY_PATH:-}:$BIN
    mkdir -p "$work/case"
    cp "$DEF" "$work/case/CaseDambreakVal2D_Def.xml"
    "$GENCASE" "$work/case/CaseDambreakVal2D_Def" "$work/case/CaseDambreakVal2D" -save:all >"$work/gencase.log" 2>&1
    for th in 1 2; do
        runs=()
        for _ in $(seq "$RUNS"); do runs+=("$(dsph_run "$th")"); done
        D[$th]=$(report "DualSPHysics ($(basename "$DSPH"))" "$th" "${runs[@]}")
    done
    for th in 1 2; do
        read -r vr vs <<<"${V[$th]}"
        read -r dr ds <<<"${D[$th]}"
        if [[ $dr != NA ]]; then
            echo "threads $th: verisph / DualSPHysics = $(printf '%.2f' "$(echo "$vr / $dr" | bc -l)") in fluid particle-steps/s"
        else
            echo "threads $th: DualSPHysics' step count not found in Run.out; wall-time ratio to t = $TMAX: $(printf '%.2f' "$(echo "$ds / $vs" | bc -l)")"
        fi
    done
fi
read -r v1 _ <<<"${V[1]}"
read -r v2 _ <<<"${V[2]}"
echo "verisph 2-thread speed-up: $(printf '%.2f' "$(echo "$v2 / $v1" | bc -l)")"
