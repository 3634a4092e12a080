#!/usr/bin/env bash
# Creates .venv and installs moser-repro with its test extras. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then "$PY" -m venv .venv; fi
.venv/bin/python -m pip install -q --upgrade pip
# torch first and pinned exactly, so the CPU wheel on disk is used instead of a CUDA download.
.venv/bin/python -m pip install -q "torch==2.13.0" || .venv/bin/python -m pip install -q "torch>=2.13,<2.15"
.venv/bin/python -m pip install -q -e ".[dev,plots]"
