import json, sys, numpy as np
import os; sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ana import load, curve
r,b,t,d,seg,kind=load(sys.argv[1])
q=float(sys.argv[2]) if len(sys.argv)>2 else 0.333
# truncated posterior variants: drop weights below tau, renormalise (diagnostic, not sound)
def bound_trunc(tau):
    out=np.full(len(b),np.nan)
    for i,x in enumerate(r):
        if "per_point" not in x: continue
        w=np.array(x["w"]); pp=np.array(x["per_point"])  # (K,7)
        w2=np.where(w>=tau,w,0.0); w2/=w2.sum()
        out[i*7:(i+1)*7]=w2@pp
    return out
for tau in [0,1e-12,1e-9,1e-6,1e-4,1e-3,1e-2]:
    bt=bound_trunc(tau)
    fa,rec,th=curve(bt,t,0.891)
    al=bt>=0.95
    print("tau %g: best FA %.4f (rec %.3f th 1-%.2g); theta.95 recall %.3f FA %.4f"%(tau,fa,rec,1-th,al[t].mean(),al[~t].mean()))
# effective number of grid points
ne=[1/np.sum(np.array(x["w"])**2) for x in r if "w" in x]
print("effective grid points: median %.2f p10 %.2f p90 %.2f"%tuple(np.percentile(ne,[50,10,90])))
