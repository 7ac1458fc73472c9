#!/usr/bin/env python3
"""Open-loop load at a fixed rate: POST one WAV to /v1/gestures RATE times a second for
DURATION seconds, each request on its own thread (so a slow answer never delays the next send),
and report answers by status with latency percentiles. Standard library only.

    python3 benches/http_rate.py URL WAV RATE DURATION
"""
import http.client
import sys
import threading
import time
import urllib.parse


def main():
    url, wav, rate, duration = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    body = open(wav, "rb").read()
    target = urllib.parse.urlsplit(url)
    results, lock = [], threading.Lock()

    def one():
        start = time.monotonic()
        try:
            conn = http.client.HTTPConnection(target.hostname, target.port, timeout=120)
            conn.request("POST", target.path + ("?" + target.query if target.query else ""),
                         body, {"Content-Type": "audio/wav"})
            response = conn.getresponse()
            response.read()
            status = response.status
            conn.close()
        except Exception as error:  # a timeout or reset is a result too
            status = type(error).__name__
        with lock:
            results.append((status, time.monotonic() - start))

    threads, t0, n = [], time.monotonic(), int(rate * duration)
    for i in range(n):
        delay = t0 + i / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        thread = threading.Thread(target=one)
        thread.start()
        threads.append(thread)
    for thread in threads:
        thread.join()
    elapsed = time.monotonic() - t0
    print(f"offered {rate:g}/s for {duration:g} s: {n} requests in {elapsed:.1f} s")
    for status in sorted({s for s, _ in results}, key=str):
        lat = sorted(l for s, l in results if s == status)
        pick = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))] * 1000
        print(f"  {status}: {len(lat)}  p50 {pick(0.50):.0f} ms  p99 {pick(0.99):.0f} ms"
              f"  max {lat[-1] * 1000:.0f} ms")
    ok = sum(1 for s, _ in results if s == 200)
    print(f"  goodput {ok / elapsed:.2f}/s")


if __name__ == "__main__":
    main()
