#!/usr/bin/env bash
# Builds what one device call needs to test and time every change waiting in bench/pending/
# (or the patches named, without .patch) against the current code:
#   .devpack.tar.xz                    the current pack (scripts/device_pack.sh)
#   .devpack_pending_NAME.tar.xz       tumbler and cuda_tests of the tree with NAME.patch
#                                      applied (about 2 MB each; the libraries are the
#                                      current pack's)
# then prints the `run` that takes them (scripts/device_pending.sh on the device). Each
# patch is applied to the checkout, built in build/ and taken out again (git apply -R), so
# the tree must have no uncommitted changes to tracked files; build/ is left with the last
# patch's objects, and the next build rebuilds what it touched.
#   bash scripts/pending_packs.sh [NAME ...]
set -euo pipefail
cd "$(dirname "$0")/.."
[ -z "$(git status --porcelain --untracked-files=no)" ] ||
  { echo "pending_packs.sh: the checkout has uncommitted changes to tracked files; commit or stash them first" >&2; exit 2; }
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
  for p in bench/pending/*.patch; do names+=("$(basename "$p" .patch)"); done
fi
for n in "${names[@]}"; do
  git apply --check "bench/pending/$n.patch" ||
    { echo "pending_packs.sh: bench/pending/$n.patch does not apply to $(git rev-parse --short HEAD)" >&2; exit 2; }
done
bash scripts/device_pack.sh
export PATH=/usr/local/cuda/bin:$PATH
rm -f .devpack_pending_*.tar.xz
carry='".devpack.tar.xz"'
for n in "${names[@]}"; do
  p=bench/pending/$n.patch
  git apply "$p"
  # Taken out again whatever happens, so that a failed build leaves the checkout clean.
  trap 'git apply -R "$p"' EXIT
  cmake --build build -j"$(nproc)" --target tumbler cuda_tests
  stage=$(mktemp -d)
  mkdir -p "$stage/.devpack_pending_$n/bin"
  cp build/app/tumbler build/tests/cuda_tests "$stage/.devpack_pending_$n/bin/"
  tar -C "$stage" -cf - ".devpack_pending_$n" | xz -T0 -6 > ".devpack_pending_$n.tar.xz"
  rm -rf "$stage"
  git apply -R "$p"
  trap - EXIT
  carry="$carry, \".devpack_pending_$n.tar.xz\""
done
ls -l .devpack.tar.xz .devpack_pending_*.tar.xz
echo "run: command \"bash scripts/device_pending.sh\", carry [$carry]"
