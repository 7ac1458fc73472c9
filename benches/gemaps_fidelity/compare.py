"""Per-functional agreement of ours with openSMILE, pooled over each collection (run.sh's CSVs).

Usage: compare.py [--tag TAG] [--all] [--worst FEATURE]
For each collection x set: Pearson r per functional, how many have r >= 0.99, and the median
|ours - ref| as a fraction of the reference's P10-P90 spread (linear quantiles, as in
tests/gemaps_opensmile.rs); functionals below r 0.99 or above 1 % are listed (--all: every one).
--worst FEATURE lists the 10 segments with the largest |error| of that functional instead.
"""
import argparse, os
import numpy as np

OUT = os.environ.get("OUT", "/tmp/gemaps_fidelity")
SETS = ("eGeMAPSv02", "GeMAPSv01b")


def load(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
        rows = [[float(v) for v in line.split(",")] for line in f if line.strip()]
    return header, np.array(rows)


def collection(coll, set_name, tag):
    """(feature names, ours, reference, row labels) over every file of a collection."""
    ours, refs, labels = [], [], []
    for line in open(f"{OUT}/{coll}/manifest.txt"):
        name = line.split()[0]
        h, r = load(f"{OUT}/{coll}/{name}.{set_name}.ref.csv")
        h2, o = load(f"{OUT}/{coll}/{name}.{set_name}.{tag}.csv")
        assert h[3:] == h2[3:] and r.shape == o.shape, name
        refs.append(r[:, 3:])
        ours.append(o[:, 3:])
        labels += [f"{name} {s:.2f}-{e:.2f}" for s, e in o[:, 1:3]]
    return h[3:], np.vstack(ours), np.vstack(refs), labels


def pearson(a, b):
    if np.std(a) == 0 or np.std(b) == 0:
        return 1.0 if np.allclose(a, b) else 0.0
    return float(np.corrcoef(a, b)[0, 1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tag", default="ours")
    ap.add_argument("--all", action="store_true")
    ap.add_argument("--worst")
    a = ap.parse_args()
    for coll in ("spont", "read"):
        for set_name in SETS:
            names, ours, refs, labels = collection(coll, set_name, a.tag)
            if a.worst:
                if a.worst not in names:
                    continue
                k = names.index(a.worst)
                err = np.abs(ours[:, k] - refs[:, k])
                print(f"{coll} {set_name} {a.worst}")
                for i in np.argsort(-err)[:10]:
                    print(f"   {labels[i]:50s} ours {ours[i, k]:.6g} ref {refs[i, k]:.6g}")
                continue
            n_r, n_err, r_min, listed = 0, 0, 1.0, []
            for k, name in enumerate(names):
                r = pearson(ours[:, k], refs[:, k])
                spread = np.quantile(refs[:, k], 0.9) - np.quantile(refs[:, k], 0.1)
                med = np.median(np.abs(ours[:, k] - refs[:, k]))
                rel = med / spread if spread > 0 else (0.0 if med < 1e-9 else np.inf)
                n_r += r >= 0.99
                n_err += rel <= 0.01
                r_min = min(r_min, r)
                if a.all or r < 0.99 or rel > 0.01:
                    listed.append(f"   {name:42s} r = {r:.4f}  median err / spread = {rel:.4f}")
            n = len(names)
            print(f"{coll:5s} {set_name:10s} {len(refs):3d} segments: r >= 0.99 {n_r}/{n} "
                  f"({100 * n_r / n:.1f} %), lowest r {r_min:.4f}, median err <= 1 % "
                  f"{n_err}/{n} ({100 * n_err / n:.1f} %)")
            print("\n".join(listed))


if __name__ == "__main__":
    main()
