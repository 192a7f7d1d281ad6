#!/usr/bin/env bash
# The official DrQ-v2 agent (facebookresearch/drqv2 at /tmp/drqv2-official) on s2v's cartpole-swingup
# pixels, tuning seed 1003, 6000 frames (500 updates), gauge every 25 updates.
set -euo pipefail
cd ~/s2v-runs/drqv2-official-ref
exec nice -n 10 /work/main/.deps/pyvenv-py/bin/python /work/main/docs/results/2026-12-21-visual-rl-swingup/drqv2_reference.py \
  /tmp/drqv2-official seed1003.jsonl --seed 1003 --frames 6000 --log-every 25 --eval-every 6000 --eval-episodes 10
# The same with PyTorch's default init (as s2v) instead of the official orthogonal init:
#   ... drqv2_reference.py /tmp/drqv2-official seed1003-default-init.jsonl --seed 1003 --frames 6000 --log-every 25 --eval-every 6000 --eval-episodes 10 --init default
