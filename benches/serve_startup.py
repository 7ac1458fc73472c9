import subprocess, sys, time, urllib.request, os, statistics
binary, cwd = sys.argv[1], sys.argv[2]
extra = sys.argv[3:]
times, rss = [], []
for i in range(5):
    t0 = time.monotonic()
    p = subprocess.Popen([binary, "serve", "--addr", "127.0.0.1:18731", *extra], cwd=cwd, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    while True:
        try:
            if urllib.request.urlopen("http://127.0.0.1:18731/readyz", timeout=1).status == 200: break
        except Exception: pass
        time.sleep(0.002)
    times.append(time.monotonic() - t0)
    rss.append(int([l for l in open(f"/proc/{p.pid}/status") if l.startswith("VmRSS")][0].split()[1]))
    p.terminate(); p.wait()
print(f"ready after: median {statistics.median(times)*1000:.0f} ms (min {min(times)*1000:.0f}, max {max(times)*1000:.0f}); RSS when ready: median {statistics.median(rss)/1024:.1f} MiB")
