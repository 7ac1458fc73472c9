#!/bin/sh
# Functionals of every segment list made by make_windows.py, both sets:
#   $OUT/<coll>/<name>.<SET>.ref.csv   openSMILE 2.6.0, Python engine (skipped when present)
#   $OUT/<coll>/<name>.<SET>.$TAG.csv  ours ($BIN, default target/release/expressgesture)
set -e
OUT=${OUT:-/tmp/gemaps_fidelity}
BIN=${BIN:-target/release/expressgesture}
TAG=${TAG:-ours}
REF=${REF:-../shared/reference/gemaps.py}
PY=${PY:-/opt/ref-venv/bin/python}
for coll in spont read; do
  while read -r name wav; do
    for set in eGeMAPSv02 GeMAPSv01b; do
      ref=$OUT/$coll/$name.$set.ref.csv
      [ -s "$ref" ] || "$PY" "$REF" "$wav" --set $set --segments "$OUT/$coll/$name.csv" -o "$ref"
      "$BIN" features "$wav" --set $set --segments "$OUT/$coll/$name.csv" -o "$OUT/$coll/$name.$set.$TAG.csv"
    done
  done < "$OUT/$coll/manifest.txt"
done
