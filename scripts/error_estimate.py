#!/usr/bin/env python3
"""The discretisation-error estimate of gf-precompute against the true error (python3, standard library only).

For each model (built here with gf-subdivide to L = 4): gf-precompute --check-error-estimate solves
the estimate's four smooth loads on every level 0..4 of the same surface and reports, for each
level l = 1, 2, the estimate a model of level l gets (levels l-2..l, Richardson;
lib/gf/precompute/error_estimate.h) and its true error against the Richardson limit of levels 3
and 4, in the estimate's two figures (free-free: relative RMS of the free displacements on
K(l-1); support: relative RMS of the weak boundary tractions near the support against level
l-1's hats). Also the estimate each model's own gf-greens file stores at L = 4. Writes the
Markdown table between the markers of docs/validation.md (or stdout with -o -). No timings in
the table, so reruns give the same bytes.

Models: the Loop sphere of examples/icosahedron.obj clamped at its lowest 15% (BEM, and the FEM
with gf-precompute's default options), and a thin cantilever plate (a 3 x 1 x 0.25 box, written
here, Loop-smoothed, clamped at its lowest 20% along x; BEM).

Usage: scripts/error_estimate.py [--tools DIR] [-o docs/validation.md | -] [--keep DIR]
Exit 0 on success; 1 with a message naming the command that failed.
"""
import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
BEGIN = "<!-- error-estimate table: scripts/error_estimate.py -->"
END = "<!-- end of error-estimate table -->"
LEVELS = 4


class Failure(Exception):
    pass


def run(args):
    r = subprocess.run(args, capture_output=True, text=True, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    if r.returncode != 0:
        raise Failure(f"{shlex.join(args)} exited {r.returncode}: {r.stderr.strip()}")
    return r.stdout


def write_box(path, sx, sy, sz):
    faces = [0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5]
    with open(path, "w") as f:
        for i in range(8):
            f.write("v %r %r %r\n" % ((0.5 if i & 1 else -0.5) * sx, (0.5 if i & 2 else -0.5) * sy,
                                      (0.5 if i & 4 else -0.5) * sz))
        for k in range(0, len(faces), 3):
            f.write("f %d %d %d\n" % (faces[k] + 1, faces[k + 1] + 1, faces[k + 2] + 1))


def models(work):
    box = os.path.join(work, "plate.obj")
    write_box(box, 3.0, 1.0, 0.25)
    ico = os.path.join(REPO, "examples", "icosahedron.obj")
    return [("sphere, lowest 15%", "BEM", ico, "lowest:0.15", []),
            ("sphere, lowest 15%", "FEM (default)", ico, "lowest:0.15", ["--method", "fem"]),
            ("thin plate 3 x 1 x 0.25, lowest 20% along x", "BEM", box, "lowest:0.2,x", [])]


def fmt(x):
    return f"{x:.3g}"


def table(tools, work):
    rows = []
    for name, method, obj, fix, extra in models(work):
        tag = f"m{len(rows)}"
        mesh = os.path.join(work, tag + ".mesh.h5")
        run([os.path.join(tools, "gf-subdivide"), obj, "--levels", str(LEVELS), "--fix", fix, "-q", "-o", mesh])
        checks, greens = os.path.join(work, tag + ".json"), os.path.join(work, tag + ".greens.h5")
        run([os.path.join(tools, "gf-precompute"), mesh, "--columns", "none", "--no-body-force", "--threads", "1",
             "--check-error-estimate", checks, "-q", "-o", greens] + extra)
        stats = json.loads(run([os.path.join(tools, "gf-stats"), greens, "--json"]))
        own = stats["error_estimate"]
        with open(checks) as f:
            levels = json.load(f)["levels"]
        rows.append((name, method, levels, own))
    out = [BEGIN, "",
           "| model | method | L | estimate free-free | true free-free | ratio | estimate support | true support | ratio | order |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for name, method, levels, own in rows:
        for c in levels:
            out.append(f"| {name} | {method} | {c['level']} | {fmt(c['estimate_free_free'])} | {fmt(c['true_free_free'])} | "
                       f"{fmt(c['estimate_free_free'] / c['true_free_free'])} | {fmt(c['estimate_support'])} | "
                       f"{fmt(c['true_support'])} | {fmt(c['estimate_support'] / c['true_support'])} | {c['order']} |")
        out.append(f"| {name} | {method} | {own['level']} (the file's own) | {fmt(own['free_free'])} | | | "
                   f"{fmt(own['support'])} | | | {own['order']} (p = {fmt(own['order_free_free'])}, "
                   f"{fmt(own['order_support'])}) |")
    out += ["", END]
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tools", default=os.path.join(REPO, "build", "bin"))
    ap.add_argument("-o", "--output", default=os.path.join(REPO, "docs", "validation.md"))
    ap.add_argument("--keep", help="keep the models in this folder")
    a = ap.parse_args()
    work = a.keep or tempfile.mkdtemp(prefix="gf-error-estimate-")
    os.makedirs(work, exist_ok=True)
    try:
        text = table(a.tools, work)
        if a.output == "-":
            sys.stdout.write(text)
            return 0
        with open(a.output) as f:
            doc = f.read()
        if BEGIN not in doc or END not in doc:
            raise Failure(f"{a.output}: no markers '{BEGIN}' ... '{END}'")
        head, rest = doc.split(BEGIN, 1)
        tail = rest.split(END, 1)[1]
        with open(a.output, "w") as f:
            f.write(head + text.rstrip("\n") + tail)
        return 0
    except (Failure, OSError, ValueError, KeyError) as e:
        sys.stderr.write(f"error_estimate.py: {e}\n")
        return 1
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
