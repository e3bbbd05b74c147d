#!/usr/bin/env python
"""A probe of the plan's rows past its learned core: the shipped tail (a Halton sequence uniform in
solid angle, the same distribution as random directions) against one whose every other row is
near-specular (theta_h half-normal with 8 degrees' scale, theta_d uniform in cos up to 75
degrees), on the development materials only, at 50, 100 and 400 rows. Not shipped: the held-out
benchmark (benchmarks/sparse_acquisition.py) was not rerun with it.

    python benchmarks/experiments/plan_tail.py > benchmarks/results/DATE-plan-tail.json

Spheres as in sparse_fit_search.py (64x64, 128 lights, the three report environments' mean).
"""
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(HERE, "..", ".."))
from sparse_acquisition import DEV_NBRDF, DEV_RGL, Scorer, measured_csv
from brdfz.archive import LatentEntry
from brdfz.bench.paths import shared_path
from brdfz.archive.correction import correction_block
from brdfz.bench.envmap import report_envmaps
from brdfz.bench.render import LitSphere
from brdfz.corpus.nbrdf import NbrdfFits
from brdfz.formats.rgl import RglBsdf
from brdfz.formats.samples import read_samples
from brdfz.plan import plan_rows, angles_to_rows, CORE, tail_rows
from brdfz.geometry import cos_terms
from brdfz.runtime.entry_table import decode_entry
from brdfz.runtime.model import NPRuntime
from brdfz.runtime.sparse import fit_sparse_latent, halton
from statistics import NormalDist
rt=NPRuntime(); fits=NbrdfFits(); scenes=[LitSphere(e,64,128) for e in report_envmaps()]
def specular_rows(k):
    h=halton(4*k+50,3)[50:]
    nd=NormalDist()
    th=np.abs(np.array([nd.inv_cdf(0.5+0.5*v*0.999) for v in h[:,0]]))*np.radians(8)
    td=np.arccos(1-h[:,1]*(1-np.cos(np.radians(75))))
    pd=h[:,2]*np.pi
    ci,co=cos_terms(th,td,pd); ok=(ci>=np.cos(np.radians(80)))&(co>=np.cos(np.radians(80)))
    return angles_to_rows(th[ok][:k],td[ok][:k],pd[ok][:k])
def mixed(n):
    base=plan_rows(n,rt)[1]
    if n<=CORE: return base
    t=n-CORE; ks=t//2
    return np.concatenate([base[:CORE], tail_rows(t-ks), specular_rows(ks)])
res={}
for name in DEV_NBRDF+DEV_RGL:
    if name.endswith('_rgb'):
        b=RglBsdf.from_file(shared_path('data', 'rgl', name + '.bsdf')); ref,sampler=b.to_merl_table(),b.eval_rusinkiewicz
    else:
        ref,sampler=fits.table(name),(lambda a,b_,c,_n=name: fits.eval_fr(_n,a,b_,c))
    sc=Scorer(ref,scenes)
    for n in (50,100,400):
        for kind in ('plan','mixed'):
            rows=plan_rows(n,rt)[1] if kind=='plan' else mixed(n)
            p=os.path.join(os.environ.get('TMPDIR', '/tmp'), f'plan-tail-{os.getpid()}.csv'); open(p,'wb').write(measured_csv(rows,sampler))
            fit=fit_sparse_latent(rt,read_samples(p))
            e=LatentEntry(name,fit.z,rt.sha256,rt.name,{},correction=correction_block(None,fit.mean_cos))
            m=float(np.mean(list(sc.psnrs(decode_entry(e,runtime=rt)).values())))
            res.setdefault((kind,n),[]).append(m); print(name,n,kind,round(m,2),file=sys.stderr,flush=True)
names=list(DEV_NBRDF+DEV_RGL)
print(json.dumps({"command": "python benchmarks/experiments/plan_tail.py", "materials": names,
                  "psnr_mean": {f"{k}-{n}": [round(x, 2) for x in v] for (k, n), v in sorted(res.items())},
                  "summary": {f"{k}-{n}": {"all": round(float(np.mean(v)), 2), "nbrdf": round(float(np.mean(v[:6])), 2),
                                           "rgl": round(float(np.mean(v[6:])), 2)} for (k, n), v in sorted(res.items())}}, indent=1))
