#!/usr/bin/env bash
# cmake/git_commit.cmake, the build-time stamp of the commit every result records, on a
# throw-away repository: a clean checkout gives its HEAD, an edit to a tracked file appends
# -dirty, an untracked file does not, a new commit is picked up without reconfiguring, a
# directory outside git gives "unknown", and a stamp that did not change is not rewritten
# (so a build after no commit recompiles nothing).
set -u -o pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
# A machine without git (a source tarball) builds with the stamp "unknown"; nothing to test.
command -v git > /dev/null || { echo "SKIPPED: no git"; exit 0; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAILED: $1"; fails=$((fails + 1)); fi; }
stamp() { cmake -DGIT="$(command -v git)" -DSOURCE="$1" -DOUT="$tmp/out.hpp" -P "$src/cmake/git_commit.cmake" &&
          sed -n 's/.*kGitCommit = "\(.*\)";/\1/p' "$tmp/out.hpp"; }
repo=$tmp/repo; mkdir -p "$repo"
git -C "$repo" init -q && git -C "$repo" config user.email t@t && git -C "$repo" config user.name t
echo a > "$repo/f" && git -C "$repo" add f && git -C "$repo" commit -qm one
head=$(git -C "$repo" rev-parse --short=12 HEAD)
check "clean checkout: its HEAD" '[ "$(stamp "$repo")" = "$head" ]'
before=$(stat -c %y "$tmp/out.hpp")
sleep 1.1
stamp "$repo" > /dev/null
check "unchanged stamp not rewritten" '[ "$(stat -c %y "$tmp/out.hpp")" = "$before" ]'
echo untracked > "$repo/g"
check "untracked file: still clean" '[ "$(stamp "$repo")" = "$head" ]'
echo b > "$repo/f"
check "edited tracked file: -dirty" '[ "$(stamp "$repo")" = "$head-dirty" ]'
git -C "$repo" commit -qam two
check "a new commit, no reconfigure" '[ "$(stamp "$repo")" = "$(git -C "$repo" rev-parse --short=12 HEAD)" ]'
mkdir -p "$tmp/plain"
check "outside git: unknown" '[ "$(GIT_CEILING_DIRECTORIES="$tmp" stamp "$tmp/plain")" = "unknown" ]'
[ "$fails" -eq 0 ] || exit 1
