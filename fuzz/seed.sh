#!/usr/bin/env bash
# Fills fuzz/corpus/<target>/ with seed inputs (the corpora are not committed):
#   mcap_read, mcap_raw,     every ../shared/mcap-conformance/**/*.mcap, testdata/*.mcap, and
#   run_pipeline             small logs cut from posefix-written logs (several layouts): the
#                            LEGO import, and Foxglove JSON and protobuf simulations
#   ros2_decode              single message payloads of every type, from posefix-written logs
#   foxglove_json_decode,    single Foxglove messages of every type posefix reads, from
#   foxglove_proto_decode    `posefix simulate --family foxglove-*` logs and their `posefix run`
#                            outputs, plus hand-written ones (seed_corpus.py --foxglove)
#   landmarks                the lecture's landmark file, landmarks.json, CSV and JSON samples
#   config                   small TOML configs
# Builds posefix (cargo build --release) unless POSEFIX names a binary. Needs python3 with the `mcap` package
# (python3 -m pip install mcap) for the message and log seeds.
# usage: fuzz/seed.sh            (from anywhere; the LEGO data and conformance files are looked
#                                 for in ../shared, or $POSEFIX_SHARED)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
shared="${POSEFIX_SHARED:-$(dirname "$root")/shared}"
corpus="$here/corpus"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
targets=(mcap_read mcap_raw run_pipeline ros2_decode foxglove_json_decode foxglove_proto_decode
    landmarks config)
for t in "${targets[@]}"; do mkdir -p "$corpus/$t"; done

add() { # add TARGET FILE: copy under its content hash, so reruns do not duplicate
    local sum
    sum="$(sha1sum "$2" | cut -d' ' -f1)"
    cp "$2" "$corpus/$1/$sum"
}

# 1. the conformance files and the test data
if [ -d "$shared/mcap-conformance" ]; then
    while IFS= read -r -d '' f; do
        add mcap_read "$f"
        add mcap_raw "$f"
        add run_pipeline "$f"
    done < <(find "$shared/mcap-conformance" -name '*.mcap' -print0)
fi
for f in "$root"/testdata/*.mcap; do
    [ -f "$f" ] || continue
    add mcap_read "$f"
    add mcap_raw "$f"
    add run_pipeline "$f"
done

# the posefix binary: $POSEFIX when set (e.g. target/debug/posefix), else a release build
if [ -n "${POSEFIX:-}" ]; then
    posefix="$(cd "$(dirname "$POSEFIX")" && pwd)/$(basename "$POSEFIX")"
else
    posefix="$root/target/release/posefix"
    if ! (cd "$root" && cargo build --release --quiet --bin posefix 2>"$work/build.log"); then
        [ -x "$posefix" ] || { cat "$work/build.log" >&2; exit 1; }
        echo "seed.sh: cargo build failed; using the existing $posefix" >&2
    fi
fi
have_mcap=true
python3 -c 'import mcap' 2>/dev/null || {
    have_mcap=false
    echo "seed.sh: python3 has no mcap package; skipping message and small-log seeds" >&2
}

# 2. logs posefix writes: the LEGO import and its corrected output
logs=()
if [ -d "$shared/lego" ]; then
    "$posefix" import lego "$shared/lego" -o "$work/lego.mcap" >/dev/null 2>&1
    "$posefix" run "$work/lego.mcap" -o "$work/lego.corrected.mcap" -q || true
    [ -f "$work/lego.corrected.mcap" ] && logs+=("$work/lego.corrected.mcap")
    logs+=("$work/lego.mcap")
    cp "$shared/lego/robot_arena_landmarks.txt" "$work/lecture.txt"
    add landmarks "$work/lecture.txt"
fi
if [ "${#logs[@]}" -gt 0 ] && $have_mcap; then
    python3 "$here/seed_corpus.py" "$corpus" "${logs[@]}"
fi

# 3. Foxglove logs: short simulations in both encodings and their corrected outputs; the
#    FileDescriptorSets posefix's build.rs compiled (for the types no log holds)
fox=()
for family in foxglove-json foxglove-protobuf; do
    "$posefix" simulate -o "$work/$family.mcap" --scans 20 --beams 180 --family "$family" >/dev/null
    "$posefix" run "$work/$family.mcap" -o "$work/$family.corrected.mcap" -q || true
    fox+=("$work/$family.mcap")
    [ -f "$work/$family.corrected.mcap" ] && fox+=("$work/$family.corrected.mcap")
done
fds="$(ls -t "$root"/target/*/build/posefix-*/out/foxglove.LaserScan.fds 2>/dev/null | head -1 || true)"
fds_dir="${fds%/*}"
if $have_mcap; then
    python3 "$here/seed_corpus.py" --foxglove "$corpus" ${fds_dir:+"$fds_dir"} "${fox[@]}"
fi

# 4. small landmark and config files
printf 'x,y,id,diameter\n1.291,1.881,0,0.055\n0.482,0.682,1,0.055\n' >"$work/l1.csv"
printf '# arena\nx,y\n1.0,2.0\n3.5,-1.25\n' >"$work/l2.csv"
printf '{"frame_id": "map", "landmarks": [{"id": 3, "x": 1.5, "y": -2e-3, "diameter": 0.055}, {"x": 0, "y": 1}]}\n' >"$work/l3.json"
printf 'L C 1291.0\t1881.0\t55.0\r\nL C 482.0\t682.0\t55.0' >"$work/l4.txt"
for f in "$work"/l?.*; do add landmarks "$f"; done

printf 'mode = "track"\nmax_pair_distance = 0.3\ninitial_pose = [1.85, 1.897, 3.7175513]\n' >"$work/c1.toml"
cat >"$work/c2.toml" <<'TOML'
method = "lecture"
mode = "estimate"
similarity = true
threads = 2
scan_topic = "/scan"
odom_topic = "/odom"
truth_topic = "/ground_truth"
landmarks = "arena.json"
depth_jump = 0.1
cylinder_offset = 0.09
min_range = 0.0
max_pair_distance = 0.4
wheel_radius = 0.019996227
wheel_base = 0.15
scanner_offset = 0.03
left_joint = "wheel_left_joint"
right_joint = "wheel_right_joint"
max_odom_gap = 0.5
map_frame = "map"
odom_frame = "odom"
TOML
printf '# empty but for a comment\n' >"$work/c3.toml"
printf 'depth_jump = -1.0\ninitial_pose = [nan, inf, 0]\n' >"$work/c4.toml"
for f in "$work"/c?.toml; do add config "$f"; done

for t in "${targets[@]}"; do
    echo "$t: $(find "$corpus/$t" -type f | wc -l) seeds"
done
