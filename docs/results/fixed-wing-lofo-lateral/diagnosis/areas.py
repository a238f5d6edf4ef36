"""Steady-piece area of table NEW over table OLD (same grid and speed cells), median / best / worst per step."""
import sys, numpy as np
from premonitor.table import load_table
def area(v):   # (..., V, 2) shoelace
    x, y = v[..., 0], v[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, -1) - np.roll(x, -1, -1) * y, axis=-1))
new, old = load_table(sys.argv[1]), load_table(sys.argv[2])
for piece in (0, 1):
    r = area(new.vertices[:, :, :, piece]) / area(old.vertices[:, :, :, piece])     # (S, K, N)
    print(f"piece {piece} ({'steady' if piece == 0 else 'joined with the manoeuvre set'}): cells {r.shape[0] * r.shape[1]}, "
          f"polygons larger than OLD: {int(np.sum(r > 1 + 1e-9))} of {r.size}")
    for n in range(r.shape[2]):
        print(f"  step {n + 1:>2} ({0.4 * (n + 1):.1f} s): median {np.median(r[:, :, n]):.3f}, best {r[:, :, n].min():.3f}, worst {r[:, :, n].max():.3f}")
e = new.speed_edges
print("steady piece by speed band (cells whose lower edge is in [lo, hi) m/s): median ratio at 2 / 4 / 6 s")
for lo, hi in [(2, 10), (10, 14), (14, 18), (18, 22), (22, 26), (26, 30)]:
    sel = (e[:-1] >= lo) & (e[:-1] < hi)
    r = area(new.vertices[sel][:, :, :, 0]) / area(old.vertices[sel][:, :, :, 0])
    print(f"  {lo:>2}-{hi:<2} m/s: " + " / ".join(f"{np.median(r[:, :, n]):.3f}" for n in (4, 9, 14)))
