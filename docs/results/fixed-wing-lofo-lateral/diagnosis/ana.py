import json, sys, numpy as np
DIST=[0,10,20,50,70,100,200]
def load(p):
    r=json.load(open(p)); b=[];t=[];d=[];seg=[];kind=[]
    for i,x in enumerate(r):
        if "bound" not in x: 
            bb=[np.nan]*7
        else: bb=x["bound"]
        b+=bb; t+=x["truth"]; d+=DIST; seg+=[i]*7; kind+=[x["kind"]]*7
    return r, np.array(b), np.array(t,bool), np.array(d), np.array(seg), np.array(kind)
def curve(b,t,target_recall):
    b=np.where(np.isnan(b),np.inf,b)
    ths=np.unique(np.concatenate([b,[np.inf]]))
    best=None
    for th in ths:
        al=b>=th; rec=al[t].mean(); fa=al[~t].mean()
        if rec>=target_recall-1e-12 and (best is None or fa<best[0]): best=(fa,rec,th)
    return best
if __name__=="__main__":
    p=sys.argv[1]; tr=float(sys.argv[2]) if len(sys.argv)>2 else 0.891
    r,b,t,d,seg,kind=load(p)
    print("collisions",t.sum(),"safe",(~t).sum())
    al=b>=0.95; print("theta .95 recall %.3f FA %.4f"%(al[t].mean(),al[~t].mean()))
    fa,rec,th=curve(b,t,tr); print("best FA at recall>=%.3f: FA %.4f (%d rows) recall %.3f th 1-%.3g"%(tr,fa,round(fa*(~t).sum()),rec,1-th))
    al=b>=th
    fr=np.where(al&~t)[0]
    for i in fr: 
        x=r[seg[i]]; print(" FA row seg",seg[i],x["kind"],"d",d[i],"speed %.1f sp %.2f"%(x["speed"],x["sp"]),"bound 1-%.2g"%(1-b[i]))
    miss=np.where(~al&t)[0]
    print("missed at that th:",len(miss), "of", t.sum())
