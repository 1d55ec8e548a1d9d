#!/usr/bin/env bash
# cargo-mutants on a bounded subset of rust/src: the
# functions that decide results in the archive (insertion: decide, commit,
# cells_of, bin), the drift model (drift_value, nearest neighbours, the GP
# block, drift_of_points) and the tasks (robot step, collision, beacon,
# rollout; the Elman step; the planner's evaluate_one). 307 mutants; with
# --shard k/N --sharding round-robin only every N-th.
#
#   nice cargo install cargo-mutants --locked      # once
#   bash tests/mutation/cargo_mutants.sh            # all 307 (hours on 2 cores)
#   bash tests/mutation/cargo_mutants.sh --shard 0/10 --sharding round-robin   # 31 of them
#
# Outcomes go to target-mutants/cargo/mutants.out/ (caught.txt, missed.txt,
# timeout.txt, unviable.txt). Not part of .ci/run: see tests/MUTATION.md for
# the last run's numbers, its duration and the decision on each survivor.
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! command -v cargo-mutants >/dev/null; then
    echo "cargo-mutants is not installed: nice cargo install cargo-mutants --locked" >&2
    exit 2
fi
FUNCS='GridArchive::(decide|commit|cells_of)|in bin|drift_value|Points::nearest|DriftModel::drift_of_points'
FUNCS+='|Robot<.a>::(step|blocked|beacon_slice|rollout)|Elman::step|evaluate_one'
mkdir -p target-mutants/cargo
exec nice cargo mutants \
    -f rust/src/archive.rs -f rust/src/drift.rs -f 'rust/src/tasks/*.rs' \
    -F "$FUNCS" \
    --timeout 120 --build-timeout 900 -j 1 \
    --output target-mutants/cargo "$@"
