#!/usr/bin/env python3
"""Compares metrics.jsonl (and rounds.jsonl) of two det runs with timing fields (time_*, *wall_s) removed."""
import json, sys, os
a, b = sys.argv[1], sys.argv[2]
ok = True
for m in ["sac", "ppo", "dagger", "aac", "drqv2"]:
    for name in ["metrics.jsonl", "rounds.jsonl"]:
        pa, pb = os.path.join(a, m, name), os.path.join(b, m, name)
        if not os.path.exists(pa):
            continue
        def rows(p):
            out = []
            for line in open(p):
                r = json.loads(line)
                out.append({k: v for k, v in r.items() if not (k.endswith("wall_s") or k.startswith("time_"))})
            return out
        ra, rb = rows(pa), rows(pb)
        same = ra == rb
        ok &= same
        print(f"{m:7s} {name:14s} rows {len(ra):3d} vs {len(rb):3d}: {'equal' if same else 'DIFFERENT'}")
sys.exit(0 if ok else 1)
