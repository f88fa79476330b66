#!/usr/bin/env python3
"""The conditioning check of the reference problem over support size and level (python3, standard
library only): writes docs/conditioning.md.

For the Loop sphere (examples/icosahedron.obj, gf-subdivide --levels L --fix lowest:F; L = 2, 3;
F = 0.15, 0.05, 0.02, 0.005) and, when the shared models are there, a scan with thin parts
(homer.obj: gf-subdivide --fit --base-vertices 150 --levels L --fix lowest:F,x, clamped at one
small patch at one end; L = 1, 2), precomputes the GFs by BEM (gf-precompute, E = 1, nu = 0.3,
one thread) and tabulates what gf-stats prints of the conditioning check: the support's size and
rim, cond_1(A), the rounding bound cond_1 x eps, the change of the free-free GFs when the rim is
freed (gf/core/support_sensitivity.h), and whether gf-precompute warned. No timings, so reruns give
the same bytes. About 5 minutes on one core.

Usage: scripts/conditioning.py [--tools DIR] [--models DIR] [-o docs/conditioning.md | -]
Exit 0 on success; 1 with a message naming the command that failed.
"""
import argparse
import os
import re
import math
import shlex
import struct
import subprocess
import sys
import tempfile

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SPHERE = [(L, F) for L in (2, 3) for F in ("0.15", "0.05", "0.02", "0.005")]
SCAN = [(L, F) for L in (1, 2) for F in ("0.2", "0.05", "0.02")]


class Failure(Exception):
    pass


def run(cmd, env):
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise Failure(f"{shlex.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return p


def dataset(path, name, fmt, work, env):
    """A dataset of an HDF5 file as a list, through h5dump's little-endian binary output."""
    out = os.path.join(work, "dataset.bin")
    run(["h5dump", "-d", name, "-b", "LE", "-o", out, path], env)
    with open(out, "rb") as f:
        data = f.read()
    os.remove(out)
    size = struct.calcsize(fmt)
    return list(struct.unpack(f"<{len(data) // size}{fmt}", data))


def gravity_response(path, num_free, work, env):
    """{vertex: the displacements of the free vertex under unit body forces along x, y, z (9 values)}."""
    rows = dataset(path, "/greens/row_vertices", "i", work, env)
    b = dataset(path, "/greens/body_force", "d", work, env)
    m = 3 * len(rows)
    return {rows[r]: [b[axis * m + 3 * r + c] for axis in range(3) for c in range(3)] for r in range(num_free)}


def level_change(coarse, fine):
    """Relative change of the gravity response at the vertices free at both levels (coarse vertices
    keep their index under subdivision)."""
    common = [v for v in coarse if v in fine]
    num = sum((a - b) ** 2 for v in common for a, b in zip(coarse[v], fine[v]))
    den = sum(a * a for v in common for a in coarse[v])
    return math.sqrt(num / den)


def case(tools, work, env, name, subdivide_args):
    mesh = os.path.join(work, name + ".mesh.h5")
    greens = os.path.join(work, name + ".greens.h5")
    run([os.path.join(tools, "gf-subdivide")] + subdivide_args + ["-q", "-o", mesh], env)
    pre = run([os.path.join(tools, "gf-precompute"), mesh, "--threads", "1", "-o", greens], env)
    stats = run([os.path.join(tools, "gf-stats"), greens], env).stdout
    sup = re.search(r"support: (\d+) free, (\d+) fixed vertices", stats)
    cond = re.search(r"conditioning: cond_1 ~ (\S+) \(rounding bound cond_1 x eps (\S+),", stats)
    rim = re.search(r"freeing the support's rim \((\d+) vertices\) changes the free-free GFs by (\S+) ", stats)
    if not (sup and cond and rim):
        raise Failure(f"gf-stats printed no conditioning figures for {name}:\n{stats}")
    warned = [w for w in ("nearly singular", "support is too small") if w in pre.stderr]
    gravity = gravity_response(greens, int(sup.group(1)), work, env)
    os.remove(greens)
    os.remove(mesh)
    return {
        "gravity": gravity,
        "vertices": int(sup.group(1)) + int(sup.group(2)),
        "fixed": int(sup.group(2)),
        "rim": int(rim.group(1)),
        "cond": cond.group(1),
        "rounding": cond.group(2),
        "change": rim.group(2),
        "warns": ", ".join(warned) if warned else "no",
    }


def table(rows):
    out = ["| model | L | --fix | vertices | fixed | rim | cond_1(A) | cond_1 x eps | rim change | warns? "
           "| gravity response, L to L + 1 |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for model, L, fix, r in rows:
        fine = [q for m, l, f, q in rows if m == model and l == L + 1 and f == fix]
        change = f"{level_change(r['gravity'], fine[0]['gravity']):.3g}" if fine else ""
        out.append(f"| {model} | {L} | `{fix}` | {r['vertices']} | {r['fixed']} | {r['rim']} | {r['cond']} | "
                   f"{r['rounding']} | {r['change']} | {r['warns']} | {change} |")
    return "\n".join(out)


def reading(rows):
    """The paragraph that reads the table, its figures taken from the rows."""
    quiet = [r for _, _, _, r in rows if r["warns"] == "no"]
    warned = [r for _, _, _, r in rows if r["warns"] != "no"]
    groups = {}
    for model, L, _, r in rows:
        if r["fixed"] > 2:
            groups.setdefault((model, L), []).append(float(r["cond"]))
    cond_growth = max(max(g) / min(g) for g in groups.values())
    quiet_rim = max(float(r["change"]) for r in quiet)
    warned_rim = min(float(r["change"]) for r in warned)

    def gravity_range(group):
        values = []
        for model, L, fix, r in rows:
            fine = [q for m, l, f, q in rows if m == model and l == L + 1 and f == fix]
            if fine and r in group:
                values.append(level_change(r["gravity"], fine[0]["gravity"]))
        return f"{min(values):.2g} to {max(values):.2g}" if values else "(no pair of levels)"

    return f"""How to read it: over the supports of more than two fixed vertices of one model and level,
cond_1 changes by at most a factor {cond_growth:.3g}, and cond_1 x eps stays far below the threshold,
so it does not show a support too small for the answers to mean much; only one or two fixed
vertices make it large. The rim change does: where the support has several vertices inside its
rim it is at most {quiet_rim:.3g} (freeing a ring of elements of a support a few rings wide changes
the answers by that fraction, less as the level grows); where one vertex or none is inside the rim
it is at least {warned_rim:.3g} or infinite: without its rim the support is no support, and the
answers are set by how the support is discretised. The warning threshold, 100, lies in that gap.
The ground truth agrees in direction, less sharply: from L to L + 1 the gravity response changes
by {gravity_range(quiet)} where gf-precompute is quiet and by {gravity_range(warned)} where it warns (a
change of 1 or more: the coarse answer is mostly error). The change from L to L + 1 also holds the
change of the support itself (`lowest:F` selects more vertices at the finer level), so it
overstates the discretisation error."""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tools", default=os.path.join(REPO, "build", "bin"))
    ap.add_argument("--models", default=os.environ.get("GF_SHARED_MODELS", os.path.join(REPO, "..", "shared", "models")))
    ap.add_argument("-o", "--output", default=os.path.join(REPO, "docs", "conditioning.md"))
    a = ap.parse_args()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    rows = []
    try:
        with tempfile.TemporaryDirectory() as work:
            ico = os.path.join(REPO, "examples", "icosahedron.obj")
            for L, F in SPHERE:
                r = case(a.tools, work, env, f"sphere{L}_{F}", [ico, "--levels", str(L), "--fix", f"lowest:{F}"])
                rows.append(("sphere", L, f"lowest:{F}", r))
            scan = os.path.join(a.models, "homer.obj")
            if os.path.exists(scan):
                for L, F in SCAN:
                    r = case(a.tools, work, env, f"homer{L}_{F}",
                             [scan, "--fit", "--base-vertices", "150", "--levels", str(L), "--fix", f"lowest:{F},x"])
                    rows.append(("homer (fit, 150 base)", L, f"lowest:{F},x", r))
            else:
                sys.stderr.write(f"conditioning.py: {scan} not found: the scan rows are left out\n")
    except Failure as e:
        sys.stderr.write(f"conditioning.py: {e}\n")
        return 1
    text = f"""# Conditioning of the reference problem

Generated by `scripts/conditioning.py` (do not edit by hand). The BEM's GFs (gf-precompute, E = 1,
nu = 0.3) of the Loop sphere and of a fitted scan with thin parts clamped at one small patch at one
end, as the support shrinks and the level grows. Columns: the support's fixed vertices and its rim
(fixed vertices next to free ones); cond_1(A), LAPACK's estimate for the LU'd BEM system, and
cond_1 x eps, the relative rounding-error bound of the GFs; the rim change, the relative change
(Frobenius norm) of the free-free GFs when the rim is freed, computed from the existing LU
(gf/core/support_sensitivity.h; `inf`: the support is all rim); and whether gf-precompute warned
(thresholds: rim change above 100, cond_1 x eps above 1e-6). The last column is the ground truth
of "the answers mean little": the relative change (2-norm) of the response to a unit body force
(the stored B, displacements at the vertices free at both levels) from level L to level L + 1 with
the same `--fix`.

{table(rows)}

{reading(rows)}
"""
    if a.output == "-":
        sys.stdout.write(text)
    else:
        with open(a.output, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
