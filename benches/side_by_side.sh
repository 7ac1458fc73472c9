#!/usr/bin/env bash
# Whole-process speed of ExpressGesture next to the reference tools, on the same machine:
#   pitch 300 s        vs  the `praat` CLI running To Pitch (ac) with Praat's defaults
#   generate 60 s      vs  openSMILE's native engine: eGeMAPS of the recording's 40 windows of 1.5 s
#   generate 300 s     (no reference)
# Needs hyperfine (apt) and the reference tools (`../shared/reference/setup.sh`: the `praat`
# package, the /opt/ref-venv with opensmile, the sample WAVs). Usage, from the repository root:
#   bash benches/side_by_side.sh [SHARED_DIR]        (default ../shared)
# Run it on a quiet machine; hyperfine's σ shows how quiet it was.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
SHARED=$(realpath "${1:-../shared}")
S=$SHARED/reference/samples
F=$S/speech_300s_16k.wav
PY=${REF_VENV:-/opt/ref-venv}/bin/python
for tool in hyperfine praat "$PY"; do
  command -v "$tool" >/dev/null || { echo "missing: $tool (see the comment at the top)" >&2; exit 2; }
done
[ -f "$F" ] || bash "$SHARED/reference/setup.sh"

cargo build --release --quiet
BIN=$PWD/target/release/expressgesture
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# The Praat script that `praat_pitch.py --backend praat` runs, taken from its source as is.
python3 - "$SHARED/reference/praat_pitch.py" "$TMP/pitch.praat" <<'EOF'
import ast, sys
tree = ast.parse(open(sys.argv[1]).read())
script = next(n.value.value for n in tree.body if isinstance(n, ast.Assign)
              and any(getattr(t, "id", "") == "PRAAT_SCRIPT" for t in n.targets))
open(sys.argv[2], "w").write(script)
EOF

echo "== $(date -u +%FT%TZ) $(uptime)"
echo "== pitch, 300 s of 16 kHz speech"
hyperfine -w 2 -r 20 -N \
  "$BIN pitch $F -o $TMP/ours.csv" \
  "praat --run --no-pref-files $TMP/pitch.praat $F ac 0.0 75.0 600.0 15 0 0.03 0.45 0.01 0.35 0.14 $TMP/praat.csv"
echo "== generate 60 s vs openSMILE native eGeMAPS of 40 windows of 1.5 s"
hyperfine -w 3 -r 30 -N \
  "$BIN generate $S/speech_60s_16k.wav -o $TMP/g.bvh --schedule $TMP/g.json" \
  "$PY $SHARED/reference/gemaps.py $S/speech_60s_16k.wav --set eGeMAPSv02 --engine native --segments $S/segments40_60s.csv -o $TMP/ref.csv"
echo "== generate 300 s"
hyperfine -w 1 -r 10 -N "$BIN generate $F -o $TMP/g3.bvh --schedule $TMP/g3.json"
echo "== $(date -u +%FT%TZ) $(uptime)"
