#!/usr/bin/env python3
"""Fits of the shared scans onto subdivision connectivity (python3, standard library only).

Runs the built `gf-subdivide --fit --base-vertices 150 --levels 3` on each scan of ../shared/models
(bunny_closed, kitten, spot, fandisk, dragon_20k, homer, cow; a scan that is absent is skipped and
listed as such), reads the fit report it prints (fit_summary, lib/mesh/mesh_summary.cpp), checks
the exported finest mesh for self-intersections with `tetgen -d` (when tetgen is installed), and
writes a Markdown table between the markers of docs/fit.md (or to stdout with -o -). Its last
column is the wall-clock seconds of each gf-subdivide run (OPENBLAS_NUM_THREADS=1; they vary with
the machine and its load; --no-seconds leaves the column out, and then reruns give the same bytes).

Acceptance (issue 20, item 5): every fitted vertex within 0.1% of the bounding-box diagonal of the
scan, scan to fit at most 2%, no flipped triangle, and no self-intersection. The "meets" column
says which of these a fit meets.

Usage: scripts/fit_scans.py [--tools DIR] [--models DIR] [-o docs/fit.md | -] [--no-seconds]
Exit 0 on success (whether or not a fit meets the acceptance); 1 when a tool fails unexpectedly.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
MODELS = ("bunny_closed", "kitten", "spot", "fandisk", "dragon_20k", "homer", "cow")
BASE_VERTICES, LEVELS = 150, 3
BEGIN, END = "<!-- fit_scans.py: begin -->", "<!-- fit_scans.py: end -->"
VERTEX_LIMIT, SCAN_LIMIT = 0.1, 2.0  # percent of the diagonal

PATTERNS = {
    "scan": re.compile(r"fit: scan to fitted surface: max ([0-9.e+-]+)%, mean ([0-9.e+-]+)%"),
    "vertex": re.compile(
        r"fit: fitted vertices to scan: max ([0-9.e+-]+)%, mean ([0-9.e+-]+)%; (\d+) vertices relaxed along the "
        r"scan, (\d+) held back"
    ),
    "triangles": re.compile(r"fit: triangles: min angle ([0-9.e+-]+) deg, worst radius ratio [0-9.e+-]+, flipped (\d+)"),
}


def fail(message):
    sys.stderr.write(f"fit_scans.py: {message}\n")
    sys.exit(1)


def self_intersections(tetgen, mesh):
    """Pairs of intersecting faces tetgen -d finds in `mesh` (an OFF file), or None without tetgen."""
    if tetgen is None:
        return None
    run = subprocess.run([tetgen, "-d", mesh], capture_output=True, text=True, cwd=os.path.dirname(mesh))
    out = run.stdout + run.stderr
    if "No faces are intersecting" in out:
        return 0
    m = re.search(r"(\d+)\s+pairs? of faces", out)
    if m:
        return int(m.group(1))
    fail(f"tetgen -d {mesh}: cannot read its answer:\n{out[-2000:]}")


def fit(tool, tetgen, scan, scratch):
    name = os.path.splitext(os.path.basename(scan))[0]
    off = os.path.join(scratch, name + ".off")
    command = [tool, scan, "--fit", "--base-vertices", str(BASE_VERTICES), "--levels", str(LEVELS),
               "-o", os.path.join(scratch, name + ".h5"), "--export-mesh", off]
    start = time.monotonic()
    run = subprocess.run(command, capture_output=True, text=True, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    seconds = time.monotonic() - start
    if run.returncode != 0:
        message = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else f"exit {run.returncode}"
        return {"name": name, "refused": message.replace(os.path.dirname(scan) + "/", ""), "seconds": seconds}
    row = {"name": name, "seconds": seconds}
    for key, pattern in PATTERNS.items():
        m = pattern.search(run.stderr)
        if not m:
            fail(f"{' '.join(command)}: no '{key}' line in its fit report:\n{run.stderr}")
        row[key] = m.groups()
    row["repaired"] = "repaired the scan" in run.stderr
    row["intersections"] = self_intersections(tetgen, off)
    return row


def table(rows, with_seconds):
    head = ("| scan | relaxed / held back | fit to scan max / mean (%) | scan to fit max / mean (%) | min angle (deg) "
            "| flipped | self-intersecting pairs | meets |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    if with_seconds:
        lines[0] = head + " seconds |"
        lines[1] += "---|"
    for r in rows:
        if "absent" in r:
            lines.append(f"| {r['name']} | absent: skipped |" + " |" * (lines[1].count("|") - 3))
            continue
        if "refused" in r:
            lines.append(f"| {r['name']} | refused: {r['refused']} |" + " |" * (lines[1].count("|") - 3))
            continue
        vmax, vmean, relaxed, held = r["vertex"]
        smax, smean = r["scan"]
        angle, flipped = r["triangles"]
        si = r["intersections"]
        checks = {
            "vertices": float(vmax) <= VERTEX_LIMIT,
            "scan": float(smax) <= SCAN_LIMIT,
            "flips": int(flipped) == 0,
            "intersections": si == 0,
        }
        missed = [k for k, ok in checks.items() if not ok]
        meets = "all" if not missed else "not: " + ", ".join(missed)
        name = r["name"] + (" (repaired)" if r["repaired"] else "")
        line = (f"| {name} | {relaxed} / {held} | {vmax} / {vmean} | {smax} / {smean} | {angle} | {flipped} "
                f"| {'n/a' if si is None else si} | {meets} |")
        if with_seconds:
            line += f" {r['seconds']:.1f} |"
        lines.append(line)
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tools", default=os.path.join(REPO, "build", "bin"))
    parser.add_argument("--models", default=os.path.normpath(os.path.join(REPO, "..", "shared", "models")))
    parser.add_argument("-o", "--output", default=os.path.join(REPO, "docs", "fit.md"))
    parser.add_argument("--no-seconds", action="store_true", help="leave out the column of wall-clock seconds")
    args = parser.parse_args()
    tool = os.path.join(args.tools, "gf-subdivide")
    if not os.access(tool, os.X_OK):
        fail(f"{tool} is not built (cmake --build build --target gf-subdivide)")
    tetgen = shutil.which("tetgen")
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for name in MODELS:
            scan = os.path.join(args.models, name + ".obj")
            if not os.path.exists(scan):
                rows.append({"name": name, "absent": True})
                continue
            rows.append(fit(tool, tetgen, scan, scratch))
            sys.stderr.write(f"fit_scans.py: {name} done\n")
    text = table(rows, not args.no_seconds)
    if args.output == "-":
        sys.stdout.write(text)
        return
    with open(args.output, encoding="utf-8") as f:
        doc = f.read()
    if BEGIN not in doc or END not in doc:
        fail(f"{args.output}: the markers {BEGIN} and {END} are missing")
    before, rest = doc.split(BEGIN, 1)
    _, after = rest.split(END, 1)
    with open(args.output, "w", encoding="utf-8") as f:
        f.write(before + BEGIN + "\n" + text + END + after)


if __name__ == "__main__":
    main()
