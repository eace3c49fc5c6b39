#!/usr/bin/env bash
# scripts/sass_mix.sh on a made-up disassembly in cuobjdump's layout: it counts the
# instructions of the functions that match (predicated ones too, not the encoding lines
# or the other functions), the FP64 ones by opcode, and only 64-bit MUFU as FP64.
# Exit 0 when all hold, else 1 with the failed checks.
set -u -o pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAILED: $1"; fails=$((fails + 1)); fi; }
cat > "$tmp/dis.sass" <<'SASS'
	code for sm_90
		Function : _ZN6engine4cuda11step_kernelILi4ELi4EdEEvNS0_10DeviceViewEiidNS0_13RebuildSignalE
	.headerflags	@"EF_CUDA_TEXMODE_UNIFIED EF_CUDA_64BIT_ADDRESS EF_CUDA_SM90 EF_CUDA_VIRTUAL_SM(EF_CUDA_SM90)"
        /*0000*/                   LDC R1, c[0x0][0x28] ;                     /* 0x00000a00ff017b82 */
                                                                              /* 0x000fe20000000800 */
        /*0010*/                   DFMA R4, R2, R6, R4 ;                      /* 0x0000000602047228 */
                                                                              /* 0x000fe20000000004 */
        /*0020*/              @!P0 DMUL R4, R2, R6 ;                          /* 0x0000000602048228 */
        /*0030*/                   DFMA R8, R2, R6, R4 ;                      /* 0x0000000602087228 */
        /*0040*/                   MUFU.RSQ64H R10, R3 ;                      /* 0x00000003000a7308 */
        /*0050*/                   MUFU.EX2 R11, R12 ;                        /* 0x0000000c000b7308 */
        /*0060*/               @P1 BRA 0x100 ;                                /* 0x0000000000001947 */
        /*0070*/                   DSETP.GT.AND P0, PT, R4, R6, PT ;          /* 0x000000060400722a */
		..........
		Function : _ZN6engine4cuda11count_contacts_kernelIdEEvNS0_10DeviceViewEi
        /*0000*/                   DADD R4, R2, R6 ;                          /* 0x0000000602047229 */
        /*0010*/                   EXIT ;                                     /* 0x000000000000794d */
SASS
out=$(bash "$src/scripts/sass_mix.sh" - step_kernel < "$tmp/dis.sass")
echo "$out"
check "one function matches" '[ "$(echo "$out" | grep -c instructions)" = 1 ]'
check "8 instructions, predicated ones too, no encoding lines" 'echo "$out" | grep -q "step_kernel.*: 8 instructions"'
check "FP64: 2 DFMA, 1 DMUL, 1 DSETP, 1 MUFU.RSQ64H (not MUFU.EX2)" \
  'echo "$out" | grep -q "5 FP64 (DFMA 2, DMUL 1, DADD 0, DSETP 1, MUFU 64-bit 1)"'
check "the most frequent opcodes first, ties by name" 'echo "$out" | grep -q "top: DFMA 2 MUFU 2 BRA 1 DMUL 1 DSETP 1 LDC 1$"'
all=$(bash "$src/scripts/sass_mix.sh" - kernel < "$tmp/dis.sass")
check "the other function only when it matches" 'echo "$all" | grep -q "count_contacts_kernel.*: 2 instructions, 1 FP64 (DFMA 0, DMUL 0, DADD 1"'
check "no input: exit 2" 'bash "$src/scripts/sass_mix.sh" > /dev/null 2>&1; [ $? = 2 ]'
[ $fails = 0 ] || exit 1
