#!/usr/bin/env bash
# Creates .venv and installs moser-repro with its test extras. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then "$PY" -m venv .venv; fi
.venv/bin/python -m pip install -q --upgrade pip
# torch first and pinned exactly, so the CPU wheel on disk is used instead of a CUDA download.
.venv/bin/python -m pip install -q "torch==2.13.0" || .venv/bin/python -m pip install -q "torch>=2.13,<2.15"
.venv/bin/python -m pip install -q -e ".[dev,plots,slurm,tensorboard]"
# Headless chromium for the report test (tests/test_report.py opens the HTML page in it); skipped,
# with a note, where there is no apt-get or no root. The test skips itself without a browser.
if ! command -v chromium >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
      || echo "setup.sh: could not install chromium; the report's browser test will be skipped" >&2
  else
    echo "setup.sh: chromium not found (needs apt-get as root); the report's browser test will be skipped" >&2
  fi
fi
# SLURM and munge for the SLURM backend's test (tests/test_slurm.py starts a private one-node
# cluster); the test installs them itself when missing, and skips where apt-get is impossible.
if ! command -v slurmctld >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null) \
    || echo "setup.sh: could not install slurm-wlm and munge; the SLURM test will be skipped" >&2
fi
