#!/usr/bin/env bash
# The tests that read numbers written by a run (tests/fixtures) or branch on the CPU's bf16 flags,
# under every precision path this machine offers: its own flags, none (precision 'auto' computes
# fp32, as on a CPU without native bf16), and each bf16 flag alone (auto plans and computes bf16;
# where the CPU lacks the flag torch emulates it, slower but the same decisions). A test that
# passes only on the machine its fixture came from fails here (docs/testing.md).
#
#   bash scripts/check_any_cpu.sh            # every path; exit 0 only if all pass
set -uo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl}
TESTS=(tests/test_layers.py tests/test_precision.py tests/test_projection.py tests/test_plots.py
       tests/test_report.py tests/test_bad_input.py tests/test_moser_train.py)
echo "this CPU's bf16 flags: $(grep -m1 -ow -e amx_bf16 -e avx512_bf16 /proc/cpuinfo | sort -u | tr '\n' ' ')"
status=0
for flags in native "" avx512_bf16 amx_bf16; do
  if [ "$flags" = native ]; then unset REPRODUCE_CPU_BF16_FLAGS; label="the CPU's own flags"
  else export REPRODUCE_CPU_BF16_FLAGS="$flags"; label="REPRODUCE_CPU_BF16_FLAGS='$flags'"; fi
  echo "== $label"
  .venv/bin/python -m pytest -q -p no:cacheprovider "${TESTS[@]}" 2>&1 | tail -2 || status=1
done
exit $status
