"""Diagnostic only (docs/results/fixed-wing-lofo-lateral/README.md, "Diagnosis"): not a result."""
import sys, json; import os; sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from diag import rows
name, fold, table = sys.argv[1], sys.argv[2], sys.argv[3]
kw = json.loads(sys.argv[4]) if len(sys.argv) > 4 else {}
for k in ("sig", "fsig"):
    if k in kw: kw[k] = tuple(kw[k])
r, tp, cfg = rows(fold, table, per_point=True, **kw)
json.dump(r, open(os.path.join(os.environ.get("DIAG_OUT", "/tmp"), f"diag{fold}_{name}.json"), "w"))
