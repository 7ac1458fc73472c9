#!/usr/bin/env bash
# `generate` on one minute of conversational-style speech next to openSMILE's features alone on
# the same slot windows (issue 15 item 8: generate ≤ 1/15 of openSMILE's time).
#   clip      benches/conversational_60s.py (HiFiTTS speaker 6097 with conversational pauses)
#   windows   the Schedule's analysed windows (one per gesture), as openSMILE's segments
#   timing    hyperfine wall clock of both whole processes, then `perf stat` task-clock (CPU)
# Needs hyperfine, perf (optional) and the reference tools (`../shared/reference/setup.sh`: the
# /opt/ref-venv with opensmile). Usage, from the repository root, on a quiet machine:
#   bash benches/conversational_ratio.sh [SHARED_DIR]        (default ../shared; RUNS=20 WARMUP=3)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
SHARED=$(realpath "${1:-../shared}")
PY=${REF_VENV:-/opt/ref-venv}/bin/python
for tool in hyperfine "$PY"; do
  command -v "$tool" >/dev/null || { echo "missing: $tool (see the comment at the top)" >&2; exit 2; }
done

cargo build --release --quiet
BIN=$PWD/target/release/expressgesture
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
python3 benches/conversational_60s.py "$SHARED" "$TMP/conv60.wav"
"$BIN" generate "$TMP/conv60.wav" -o "$TMP/g.bvh" --schedule "$TMP/g.json"
python3 - "$TMP/g.json" > "$TMP/windows.csv" <<'EOF'
import json, sys
print("start,end")
for g in json.load(open(sys.argv[1]))["gestures"]:
    print(f"{g['window']['start_s']},{g['window']['end_s']}")
EOF
echo "== $(date -u +%FT%TZ) $(uptime)"
echo "== $(($(wc -l < "$TMP/windows.csv") - 1)) windows; generate vs openSMILE native eGeMAPS of them"
OURS="$BIN generate $TMP/conv60.wav -o $TMP/g.bvh --schedule $TMP/g.json"
REF="$PY $SHARED/reference/gemaps.py $TMP/conv60.wav --set eGeMAPSv02 --engine native --segments $TMP/windows.csv -o $TMP/ref.csv"
hyperfine -w "${WARMUP:-3}" -r "${RUNS:-20}" -N --export-json "$TMP/h.json" "$OURS" "$REF"
python3 - "$TMP/h.json" <<'EOF'
import json, sys
ours, ref = (r["median"] for r in json.load(open(sys.argv[1]))["results"])
print(f"== wall clock, medians: generate {ours * 1e3:.1f} ms, openSMILE {ref * 1e3:.1f} ms: 1/{ref / ours:.1f}")
EOF
if command -v perf >/dev/null; then
  for cmd in "$OURS" "$REF"; do
    perf stat -r 10 -x, -e task-clock $cmd 2>&1 >/dev/null | grep task-clock |
      awk -F, -v c="${cmd%% *}" '{printf "== CPU (task-clock, mean of 10): %.1f ms  %s\n", $1, c}'
  done
fi
echo "== $(date -u +%FT%TZ) $(uptime)"
