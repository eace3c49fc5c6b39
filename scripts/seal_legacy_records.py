#!/usr/bin/env python3
"""Seals cache records written before the seal existed (session 34), in place.

A record is an HDF5 file; since session 34 every one is written behind a 512-byte seal
(study/hdf5_file.hpp: a magic line, the file's length and the FNV-1a 64 of every byte
after the block), checked before libhdf5 parses anything, because a flipped byte in
HDF5 1.10's unchecked metadata can crash the library inside a read. Records written
before then have no seal, and the reader takes such a file as it is. This script puts
the same block in front of each such record (HDF5 reads it as a user block), so that
damage to it from now on is found before libhdf5 sees it. The bytes after the block are
the record's bytes unchanged; the file is replaced atomically (a temporary renamed over
it), so a record is never left half-written; its mode is kept. Files that already have a
seal, and files that are not HDF5, are left as they are.

A seal vouches for the bytes behind it, so each file is first read whole by h5dump
(Debian's hdf5-tools) in a child process: a file it cannot read, or that crashes it, is
not sealed but listed, and the script exits 1. Without h5dump nothing is sealed unless
--unchecked is given. The values are checked again by tumbler itself when it reads a
sealed record (its digest). Only cache records (16 hex digits + .h5) in the directories
given are sealed: a checkpoint from before the seal is set aside by the run that finds
it, and its point starts again.

Usage: scripts/seal_legacy_records.py [--unchecked] CACHE_DIR_OR_FILE...
Then `tumbler report STUDY --cache DIR` of their study reads them.
"""
import os
import re
import shutil
import subprocess
import sys

SIGNATURE = b"\x89HDF\r\n\x1a\n"
SEAL_BYTES = 512
MAGIC = b"tumbler-hdf5-seal 1\n"
KEY_NAME = re.compile(r"^[0-9a-f]{16}\.h5$")


def fnv1a_64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def readable(path: str, h5dump: str) -> str:
    """'' where h5dump reads the whole file, else why not."""
    try:
        done = subprocess.run([h5dump, path], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=120)
    except subprocess.TimeoutExpired:
        return "h5dump did not finish in 120 s"
    if done.returncode < 0:
        return "h5dump died of signal %d reading it" % -done.returncode
    if done.returncode != 0:
        lines = done.stderr.decode(errors="replace").strip().splitlines()
        return "h5dump could not read it (exit %d%s)" % (done.returncode, ": " + lines[-1].strip()[:200] if lines else "")
    return ""


def seal(path: str, h5dump) -> str:
    """'sealed', 'skipped' (sealed already or not HDF5) or why it was not sealed."""
    with open(path, "rb") as f:
        body = f.read()
    if not body.startswith(SIGNATURE):
        return "skipped"
    if h5dump:
        why = readable(path, h5dump)
        if why:
            return why
    total = SEAL_BYTES + len(body)
    text = MAGIC + b"bytes %d\nfnv1a64 %016x\n" % (total, fnv1a_64(body))
    block = text + b"\0" * (SEAL_BYTES - len(text))
    tmp = "%s.tmp.%d.seal" % (path, os.getpid())
    mode = os.stat(path).st_mode & 0o7777
    with open(tmp, "wb") as f:
        f.write(block)
        f.write(body)
        f.flush()
        os.fsync(f.fileno())
    os.chmod(tmp, mode)
    os.replace(tmp, path)
    directory = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    try:
        os.fsync(directory)  # the rename itself on disk
    finally:
        os.close(directory)
    return "sealed"


def main(argv):
    args = argv[1:]
    unchecked = "--unchecked" in args
    args = [a for a in args if a != "--unchecked"]
    if not args:
        print(__doc__, file=sys.stderr)
        return 2
    h5dump = shutil.which("h5dump")
    if not h5dump and not unchecked:
        print("seal_legacy_records.py: h5dump (Debian's hdf5-tools) is needed to check each record "
              "before it is sealed; install it, or give --unchecked to seal without the check",
              file=sys.stderr)
        return 2
    files = []
    for arg in args:
        if os.path.isdir(arg):
            files += [os.path.join(arg, n) for n in sorted(os.listdir(arg)) if KEY_NAME.match(n)]
        else:
            files.append(arg)
    verdicts = {p: seal(p, None if unchecked else h5dump) for p in files}
    refused = {p: v for p, v in verdicts.items() if v not in ("sealed", "skipped")}
    for p, why in refused.items():
        print("not sealed: %s: %s" % (p, why), file=sys.stderr)
    print("sealed %d of %d records%s" % (sum(v == "sealed" for v in verdicts.values()), len(files),
                                         "" if unchecked else " (each read whole by h5dump first)"))
    return 1 if refused else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
