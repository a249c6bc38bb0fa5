#!/usr/bin/env bash
# Mutation testing of the pure stages and the MCAP reader, outside CI, in a scratch copy of
# the committed tree (so the worktree is never mutated), at low priority, one job.
#   usage: fuzz/mutants.sh [SHARD]            e.g. fuzz/mutants.sh 0/12 (default: all mutants)
# Env: MUTANTS_DIR (scratch copy, default /tmp/posefix-mutants), POSEFIX_SHARED (the shared
# data the lego and conformance tests look for in ../shared; default ../shared of the repo).
# Two runs, each with the fast tests that cover its files:
#   core  src/core/{pair,estimate,odometry,correct,detect}.rs
#         cargo test --lib --test properties --test lego --test regressions
#   io    src/io/source.rs
#         cargo test --lib --test regressions --test robustness
# Results: $MUTANTS_DIR/{core,io}/mutants.out/{caught,missed,timeout,unviable}.txt
# Needs: cargo install cargo-mutants
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
shard="${1:-}"
dir="${MUTANTS_DIR:-/tmp/posefix-mutants}"
shared="${POSEFIX_SHARED:-$(dirname "$root")/shared}"
copy="$dir/posefix"
mkdir -p "$copy"
git -C "$root" archive HEAD | tar -x -C "$copy"
# the tests find ../shared/lego and ../shared/mcap-conformance next to the crate
[ -e "$dir/shared" ] || ln -s "$(cd "$shared" && pwd)" "$dir/shared"
args=(--in-place --baseline skip --sharding round-robin)  # --in-place: one job
[ -n "$shard" ] && args+=(--shard "$shard")
cd "$copy"
# baseline by hand: the tests must pass unmutated (this also builds what the mutants reuse)
nice -n 19 cargo test --lib --test properties --test lego --test regressions --test robustness -q \
    >"$dir/baseline.log" 2>&1 || { echo "baseline tests fail: $dir/baseline.log" >&2; exit 1; }
nice -n 19 cargo mutants "${args[@]}" --timeout 120 -o "$dir/core" \
    -f src/core/pair.rs -f src/core/estimate.rs -f src/core/odometry.rs \
    -f src/core/correct.rs -f src/core/detect.rs \
    -- --lib --test properties --test lego --test regressions || true
nice -n 19 cargo mutants "${args[@]}" --timeout 400 -o "$dir/io" -f src/io/source.rs \
    -- --lib --test regressions --test robustness || true
for part in core io; do
    echo "== $part"
    for kind in caught missed timeout unviable; do
        f="$dir/$part/mutants.out/$kind.txt"
        echo "$kind: $([ -f "$f" ] && wc -l <"$f" || echo 0)"
    done
    cat "$dir/$part/mutants.out/missed.txt" 2>/dev/null || true
done
