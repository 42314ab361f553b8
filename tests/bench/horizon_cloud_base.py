# Offline check of a cue before it becomes a weight (branch horizon10, src/vision/README.md):
# the heaviest candidate per frame lies on the truth, by weight x exp(-p / s), p the "cloud base"
# penalty max(0, mB - mA) (plain) or that times the texture sign max(0, (rho_b - rho_a) / (rho_b +
# rho_a + 0.02)) (tex). Input: the CSV files of `snomote-bench horizon --candidates FILE`.
# Usage: python3 tests/bench/horizon_cloud_base.py SIM.csv REAL.csv
import csv,math,sys,collections
def run(files):
    frames=collections.defaultdict(list)
    for f in files:
        for r in csv.DictReader(open(f)):
            frames[(r['dataset'],r['frame'])].append(r)
    def score(c,s,mode):
        w=float(c['weight'])
        if s==0: return w
        ra,rb=float(c['rho_a']),float(c['rho_b']); ma,mb=float(c['mA']),float(c['mB'])
        if ma<0 or mb<0: return w
        tex=max(0.0,(rb-ra)/(rb+ra+0.02))
        if mode=='tex': p=tex*max(0.0,mb-ma)
        else: p=max(0.0,mb-ma)
        return w*math.exp(-p/s)
    res=collections.defaultdict(dict)
    for mode in ['tex','plain']:
     for s in [0,4,8,16,32]:
        cnt=collections.Counter(); tot=collections.Counter()
        for (ds,fr),cs in frames.items():
            b=max(cs,key=lambda c:score(c,s,mode))
            tot[ds]+=1; cnt[ds]+=int(b['true'])
        res[(mode,s)]={d:cnt[d] for d in tot}
    for k,v in res.items(): print(k,' '.join(f"{d}:{n}" for d,n in sorted(v.items())))
run(sys.argv[1:])
