"""Compare two ``same_bounds.py`` outputs bit for bit (NaN where NaN).  Usage: compare_bounds.py A.npz B.npz"""
import sys
import numpy as np
a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
assert (a["status"] == b["status"]).all()
for key in ("at", "within"):
    x, y = a[key], b[key]
    same = (x == y) | (np.isnan(x) & np.isnan(y))
    print(key, x.shape, "bit-identical" if same.all() else f"DIFFER in {np.count_nonzero(~same)} of {same.size}",
          "finite", int(np.isfinite(x).sum()), "nonzero", int((x > 0).sum()))
print("statuses", dict(zip(*np.unique(a["status"], return_counts=True))))
