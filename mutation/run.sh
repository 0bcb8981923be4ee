#!/usr/bin/env bash
# Mutation testing of the maths modules and the plant (docs/MUTATION.md), run by `make mutation`.
#   mutation/run.sh [MODULE...]     MODULE: a TOML name in mutation/ (default: all of them)
# cosmic-ray rewrites the module under test in place, so each session runs on a copy of the
# committed tree (git archive HEAD) in $MUTATION_DIR, never on the working tree. Sessions
# resume: a module's session file is kept and `cosmic-ray exec` runs only its pending mutants
# (on a new copy of HEAD, tests included); MUTATION_FRESH=1 starts them anew. Reports land in $MUTATION_DIR/<module>.txt.
# MUTATION_SAMPLE=1: a new session runs only the seeded random sample of its TOML's
# [cosmic-ray.filters.sample] (mutation/sample.py), the other mutants skipped.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/.venv/bin}
work=${MUTATION_DIR:-/tmp/softleg-mutation}
modules=("$@")
if [ ${#modules[@]} -eq 0 ]; then
    modules=(estimation regulators base controller leg embedding native leg_kernels quadruped_kernels)
fi
mkdir -p "$work"
# A fresh copy every time: a run killed mid-mutant leaves that mutant in its copy.
rm -rf "$work/tree"; mkdir -p "$work/tree"
git -C "$repo" archive HEAD | tar -x -C "$work/tree"
cd "$work/tree"
export PATH="$bin:$PATH" PYTHONPATH="$work/tree" MPLBACKEND=Agg
export AMENT_PREFIX_PATH="$repo/.venv" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
for m in "${modules[@]}"; do
    config="$repo/mutation/$m.toml"
    session="$work/$m.sqlite"
    if [ ! -f "$session" ] || [ "${MUTATION_FRESH:-0}" = 1 ]; then
        rm -f "$session"
        cosmic-ray init "$config" "$session"
        cr-filter-operators "$session" "$config"
        if [ "${MUTATION_SAMPLE:-0}" = 1 ]; then
            python "$repo/mutation/sample.py" "$session" "$config"
        fi
        cosmic-ray --verbosity ERROR baseline "$config"
    fi
    start=$(date +%s)
    nice -n 15 cosmic-ray exec "$config" "$session"
    echo "$m: $(( $(date +%s) - start )) s" >> "$work/timing.txt"
    python "$repo/mutation/survivors.py" "$session" --diff > "$work/$m.txt"
    head -n 1 "$work/$m.txt"
done
