#!/usr/bin/env bash
# The instruction mix of the device functions whose (mangled) name matches REGEX in a
# binary's machine code: per function, the static count of SASS instructions, of FP64
# ones (DFMA, DMUL, DADD, DSETP, DMNMX, MUFU.*64*), and the most frequent opcodes (ties by name). Static counts,
# not executed ones: what a build flag (e.g. the multiply-add experiment, TUMBLER_CUDA_FMAD)
# changes in the code the step runs. Needs cuobjdump (the device machine has it; this VM's
# toolkit does not), or reads a disassembly from standard input with "-".
#   bash scripts/sass_mix.sh BINARY|- [REGEX (default: step_kernel)] [TOP (default 12)]
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: bash scripts/sass_mix.sh BINARY|- [REGEX] [TOP]" >&2; exit 2; }
bin=$1 regex=${2:-step_kernel} top=${3:-12}
if [ "$bin" = - ]; then cat; else cuobjdump -sass "$bin"; fi | awk -v re="$regex" -v top="$top" '
  function flush(   n, k, i, j, t, keys) {
    if (fn == "") return
    n = 0
    for (k in cnt) keys[++n] = k
    for (i = 2; i <= n; i++) { t = keys[i]; for (j = i - 1; j >= 1 && (cnt[keys[j]] < cnt[t] || (cnt[keys[j]] == cnt[t] && keys[j] > t)); j--) keys[j + 1] = keys[j]; keys[j + 1] = t }
    printf "%s: %d instructions, %d FP64 (DFMA %d, DMUL %d, DADD %d, DSETP %d, MUFU 64-bit %d)\n", fn, total, fp64, cnt["DFMA"], cnt["DMUL"], cnt["DADD"], cnt["DSETP"], mufu64
    printf "  top:"
    for (i = 1; i <= n && i <= top; i++) printf " %s %d", keys[i], cnt[keys[i]]
    printf "\n"
    delete cnt; fn = ""; total = 0; fp64 = 0; mufu64 = 0 }
  /Function : / { flush(); name = $NF; if (name ~ re) fn = name; next }
  fn != "" && /^[ \t]*\/\*[0-9a-f]+\*\/[ \t]+[@A-Z]/ {
    op = $2; if (op ~ /^@/) op = $3
    full = op; sub(/\..*/, "", op)
    cnt[op]++; total++
    if (op == "DFMA" || op == "DMUL" || op == "DADD" || op == "DSETP" || op == "DMNMX") fp64++
    if (op == "MUFU" && full ~ /64/) { mufu64++; fp64++ }
  }
  END { flush() }'
