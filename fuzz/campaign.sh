#!/usr/bin/env bash
# Runs fuzz targets one after the other, each for a fixed time, one process at a time, and
# prints a Markdown results table (the numbers libFuzzer printed last) plus the commit.
# Logs go to fuzz/logs/<target>.log (not committed).
#   usage: fuzz/campaign.sh [SECONDS] [TARGET...]     (default: 240 s, every target)
# The foxglove_* and run_pipeline targets run in fork mode (-fork=1 -ignore_crashes=1): one
# worker, but a crash is saved to artifacts/ and counted instead of ending the run (they have a
# known crash, see README.md).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
secs="${1:-240}"
shift || true
targets=("$@")
[ "${#targets[@]}" -gt 0 ] || targets=(mcap_read mcap_raw run_pipeline ros2_decode
    foxglove_json_decode foxglove_proto_decode landmarks config)
mkdir -p logs
RUSTC_BOOTSTRAP=1 cargo fuzz build -O >/dev/null
echo "commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- .. || echo ' (+ uncommitted changes)')"
echo
echo "| target | time | executions | exec/s | cov | ft | corpus | crashes |"
echo "|---|---|---|---|---|---|---|---|"
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t"
    extra=(-timeout=10 -rss_limit_mb=4096)
    case "$t" in foxglove_*|run_pipeline) extra+=(-fork=1 -ignore_crashes=1) ;; esac
    start=$(date +%s)
    RUSTC_BOOTSTRAP=1 cargo fuzz run -O "$t" -- -max_total_time="$secs" "${extra[@]}" \
        >"logs/$t.log" 2>&1 || true
    took=$(( $(date +%s) - start ))
    # the last status line: "#N  DONE cov: C ft: F corp: K/..." or, forked, "#N: cov: C ft: F corp: K exec/s: E oom/timeout/crash: a/b/c"
    last="$(grep -aE '^#[0-9]+' "logs/$t.log" | tail -1)"
    execs="$(sed -E 's/^#([0-9]+).*/\1/' <<<"$last")"
    cov="$(grep -oE 'cov: [0-9]+' <<<"$last" | cut -d' ' -f2)"
    ft="$(grep -oE 'ft: [0-9]+' <<<"$last" | cut -d' ' -f2)"
    corp="$(grep -oE 'corp: [0-9]+' <<<"$last" | cut -d' ' -f2)"
    crashes="$(grep -oE 'oom/timeout/crash: [0-9/]+' <<<"$last" | cut -d' ' -f2 || true)"
    if [ -z "$crashes" ]; then
        crashes="$(grep -caE '^==[0-9]+== ERROR: libFuzzer|^SUMMARY: libFuzzer' "logs/$t.log" || true)"
        crashes="$(( crashes > 0 ? 1 : 0 ))"
    else
        crashes="oom/timeout/crash $crashes"
    fi
    echo "| \`$t\` | ${took} s | ${execs:-?} | $(( ${execs:-0} / (took > 0 ? took : 1) )) | ${cov:-?} | ${ft:-?} | ${corp:-?} | $crashes |"
done
