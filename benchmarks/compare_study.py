"""Two ``make study`` output folders compared file by file, apart from what a clock or a
checkout writes: the ``wall_s`` column of a csv, the commit line and wall-time lines of a md.

    python benchmarks/compare_study.py BEFORE_DIR AFTER_DIR     # DIFFER: none (53 vs 53 files)
"""
import csv
import hashlib
import io
import pathlib
import re
import sys


def norm(p: pathlib.Path) -> str:
    """The file's sha256 with the clock's and the checkout's parts taken out."""
    data = p.read_bytes()
    if p.suffix == ".csv":
        rows = list(csv.reader(io.StringIO(data.decode())))
        if rows and "wall_s" in rows[0]:
            k = rows[0].index("wall_s"); rows = [r[:k] + r[k+1:] for r in rows]
        return hashlib.sha256(repr(rows).encode()).hexdigest()
    if p.suffix == ".md":
        data = re.sub(rb"\* commit: `[^`]+`", b"", data)
        data = re.sub(rb"wall[^\n]*", b"", data)
    return hashlib.sha256(data).hexdigest()


a, b = map(pathlib.Path, sys.argv[1:3])
fa = {p.relative_to(a): p for p in a.rglob("*") if p.is_file()}
fb = {p.relative_to(b): p for p in b.rglob("*") if p.is_file()}
bad = sorted(set(fa) ^ set(fb))
for k in sorted(set(fa) & set(fb)):
    if norm(fa[k]) != norm(fb[k]): bad.append(k)
print("DIFFER:", [str(x) for x in bad] if bad else "none", f"({len(fa)} vs {len(fb)} files)")
