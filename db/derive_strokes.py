"""Throw-away: derive stroke intervals for the default database from Bandai wrist motion.

Rule (documented in db/README.md): per wrist, speed = |Δp|·fps on body-frame positions (m),
smoothed with a centred 3-frame moving average. A movement phase runs between consecutive local
minima of the smoothed speed. A phase is a stroke candidate when its peak smoothed speed is
>= max(0.15 m/s, 0.25 x that wrist's highest smoothed speed in the take). It is trimmed to the
frames where the smoothed speed is >= 25 % of the phase's peak, and kept if it then lasts
0.2-2.0 s. Candidates of the two wrists that overlap are resolved in favour of the one with the
longer path; the result never overlaps.

Throw-away, kept for the record. Input: /tmp/wr/<take>.csv per take, columns f,lx,ly,lz,rx,ry,rz:
the body-frame wrist positions (metres, per frame) that `motion::wrist_track` computes, exported
by a scratch program. Usage: derive_strokes.py OUT.csv [SMOOTHING_FRAMES]; OUT's `file` column is
relative to the data folder (db/strokes-bandai.csv prefixes ../../shared/data/bandai_namco_gestures/).
"""
import glob, os, sys, numpy as np
FPS = 30.0
SM = int(sys.argv[2]) if len(sys.argv) > 2 else 3
rows = []
stats = []
for f in sorted(glob.glob('/tmp/wr/*.csv')):
    a = np.loadtxt(f, delimiter=',', skiprows=1)
    name = os.path.basename(f)[:-4]
    cands = []
    for side, cols in (('left', slice(1, 4)), ('right', slice(4, 7))):
        p = a[:, cols]
        v = np.linalg.norm(np.diff(p, axis=0), axis=1) * FPS
        k = np.ones(SM) / SM
        vs = np.convolve(np.pad(v, SM // 2, mode='edge'), k, mode='valid')
        n = len(vs)
        mins = [0] + [i for i in range(1, n - 1) if vs[i] <= vs[i - 1] and vs[i] < vs[i + 1]] + [n - 1]
        vmax = vs.max()
        for s, e in zip(mins[:-1], mins[1:]):
            seg = vs[s:e + 1]
            pk = seg.max()
            if pk < max(0.15, 0.25 * vmax):
                continue
            idx = np.nonzero(seg >= 0.25 * pk)[0]
            s2, e2 = s + idx[0], s + idx[-1] + 1  # speed sample i spans frames i..i+1
            dur = (e2 - s2) / FPS
            if not (0.2 <= dur <= 2.0):
                continue
            path = np.linalg.norm(np.diff(p[s2:e2 + 1], axis=0), axis=1).sum()
            cands.append((s2, e2, side, path))
    cands.sort(key=lambda c: -c[3])
    kept = []
    for c in cands:
        if all(c[1] <= k[0] or c[0] >= k[1] for k in kept):
            kept.append(c)
    kept.sort()
    sub = 'dataset-1' if name.startswith('dataset-1') else 'dataset-2'
    for s2, e2, side, path in kept:
        rows.append(f"{sub}/{name}.bvh,{s2 / FPS:.4f},{e2 / FPS:.4f},{side},bandai,auto-valley")
    stats.append((name, len(kept)))
out = sys.argv[1]
with open(out, 'w') as fh:
    fh.write("file,start_s,end_s,hand,speaker,label\n")
    fh.write("\n".join(rows) + "\n")
d = np.array([float(r.split(',')[2]) - float(r.split(',')[1]) for r in rows])
print("strokes", len(rows), "files with 0:", sum(1 for s in stats if s[1] == 0))
print("duration s: min %.2f p10 %.2f median %.2f p90 %.2f max %.2f" % (d.min(), *np.percentile(d, [10, 50, 90]), d.max()))
