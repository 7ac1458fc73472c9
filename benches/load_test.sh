#!/usr/bin/env bash
# The HTTP load test of docs/benchmarks.md: the sustainable rate (closed loop, wrk -c4 for 20 s),
# then three open-loop runs of 20 s at 80 % of it, against a fresh `serve` on 127.0.0.1:8099.
# Needs wrk (apt). Usage, from the repository root, on a quiet machine:
#   bash benches/load_test.sh CLIP.wav BINARY [serve flags...]
# e.g. bash benches/load_test.sh /tmp/clip15.wav target/release/expressgesture --workers 1 --engine-threads 2
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
clip=$1 bin=$2
shift 2
"$bin" serve --addr 127.0.0.1:8099 "$@" >/dev/null 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null || true' EXIT
for _ in $(seq 50); do curl -sf http://127.0.0.1:8099/readyz >/dev/null && break; sleep 0.2; done
url=http://127.0.0.1:8099/v1/gestures
echo "== $* $(uptime)"
out=$(WAV=$clip wrk -t2 -c4 -d20s --timeout 10s -s benches/http_post.lua $url 2>&1)
echo "$out" | grep -E "Requests/sec|requests in|Non-2xx"
rate=$(echo "$out" | awk '/Requests\/sec/ {printf "%.2f", 0.8 * $2}')
for run in 1 2 3; do
  echo "-- open loop $rate req/s, run $run"
  python3 benches/http_rate.py $url "$clip" "$rate" 20 | tail -3
done
echo "== end $(uptime)"
