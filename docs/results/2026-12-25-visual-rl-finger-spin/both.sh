#!/usr/bin/env bash
# The state teacher first, then AAC on seed 1000 (core B of session 15). Resumable.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
mkdir -p ~/s2v-runs/finger-spin
"$HERE/teacher.sh" 1000 > ~/s2v-runs/finger-spin/teacher-1000.log 2>&1
"$HERE/aac.sh" 1000 > ~/s2v-runs/finger-spin/aac-1000.log 2>&1
