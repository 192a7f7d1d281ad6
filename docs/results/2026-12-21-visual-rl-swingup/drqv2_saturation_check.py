import sys, glob, numpy as np, torch, s2v
from pathlib import Path
from s2v.policy import read_safetensors
run=sys.argv[1]
p=s2v.load_policy(run)
print(p.task, p.env_kwargs)
env=s2v.make_vec(p.task, 4, **p.env_kwargs)
obs,_=env.reset(seed=5)
rng=np.random.default_rng(0)
obss=[]
for t in range(150):
    a=rng.uniform(-1,1,size=(4,1)).astype(np.float32)
    obs,r,term,trunc,_=env.step(a)
    if t%10==0: obss.append({'rgb': obs.copy()})
f=sorted(glob.glob(run+'/checkpoints/ckpt-*.safetensors'))[-1]
T={k:torch.from_numpy(v.copy()).float() for k,v in read_safetensors(Path(f))[0].items() if not k.startswith('opt.') and v.dtype.kind=='f'}
def lin(x,n): return x@T[n+'.weight'].T+T[n+'.bias']
def trunk(x,n):
    h=lin(x,n+'.linear'); return torch.tanh(torch.nn.functional.layer_norm(h,(h.shape[-1],),T[n+'.norm.weight'],T[n+'.norm.bias'],1e-5))
def mlp(x,n,L=3):
    for i in range(L):
        x=lin(x,f'{n}.{i}')
        if i<L-1: x=torch.relu(x)
    return x
with torch.no_grad():
  for o in obss[:8]:
    rgb=torch.as_tensor(o['rgb']).float()/255.0
    feat=p.encoder(rgb)
    pre=p.head(p.trunk(feat))
    s=o['state'][:, :5] if 'state' in o else None
    qs=[]
    ct=trunk(feat,'critic.trunk')
    for a in np.linspace(-1,1,5):
        x=torch.cat([ct, torch.full((4,1),float(a))],1)
        qs.append(mlp(x,'critic.q1').squeeze(-1))
    qs=torch.stack(qs,1)
    print('pre-tanh', pre.squeeze(-1).numpy().round(2), 'Q(a=-1..1) env0', qs[0].numpy().round(1), 'env1', qs[1].numpy().round(1), 'feat std over batch', float(feat.std(0).mean()))
