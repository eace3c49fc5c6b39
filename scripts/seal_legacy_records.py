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
it), so a record is never left half-written. Files that already have a seal, and files
that are not HDF5, are left as they are.

Usage: scripts/seal_legacy_records.py CACHE_DIR_OR_FILE...
Verify afterwards by reading the records with tumbler (`tumbler report` of their study
gives the same tables byte for byte).
"""
import os
import re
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


def seal(path: str) -> bool:
    with open(path, "rb") as f:
        body = f.read()
    if not body.startswith(SIGNATURE):
        return False  # sealed already, or not an HDF5 file
    total = SEAL_BYTES + len(body)
    text = MAGIC + b"bytes %d\nfnv1a64 %016x\n" % (total, fnv1a_64(body))
    block = text + b"\0" * (SEAL_BYTES - len(text))
    tmp = "%s.tmp.%d.seal" % (path, os.getpid())
    with open(tmp, "wb") as f:
        f.write(block)
        f.write(body)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return True


def main(argv):
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    files = []
    for arg in argv[1:]:
        if os.path.isdir(arg):
            files += [os.path.join(arg, n) for n in sorted(os.listdir(arg)) if KEY_NAME.match(n)]
        else:
            files.append(arg)
    sealed = sum(seal(p) for p in files)
    print("sealed %d of %d records" % (sealed, len(files)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
