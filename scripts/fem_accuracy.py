#!/usr/bin/env python3
"""Accuracy of the FEM options against the BEM on the Loop sphere family (python3, standard library
plus the HDF5 command-line tools h5import and h5dump).

The models: examples/icosahedron.obj subdivided by `gf-subdivide --levels L` (L = 2, 3, 4: 162,
642, 2562 vertices) with one of two clamps (--clamp): `cut`, below z = -0.75 R (--fix
lowest:0.125, the lowest eighth of the height; the Loop surface of the unit icosahedron has radius
R ~ 0.72, so 'z<-0.75' fixes nothing), whose jagged edge changes irregularly from level to level;
`faces`, the vertices in the Loop domains of the two base faces beside the lowest base edge
(--fix file:), whose edge is the image of base edges, the same curve at every level. The load: a
smooth traction patch on top, t(x) = -e_z (1 - (r/a)^2)^2 for r = sqrt(x^2 + y^2) < a = 0.35 at
the free vertices with z > 0, given to `gf-precompute --columns none --rhs FILE` as one
specified-value field (E = 1, nu = 0.3), so that no GF column is computed and the 2562-vertex
FEM is cheap. Observables: the top vertex's u_z and the load-weighted mean u_z (weights t_i *
nodal area_i).

Each option's three levels are Richardson-extrapolated to its own limit (observed order
p = log2((f2 - f1) / (f3 - f2)) when it lies in [0.5, 4], else p = 1, the O(h) error of the
Dirichlet/Neumann junction at the clamp's edge, and the table says so). The report gives, per option
and level, the value, the relative distance to the option's own limit and to the BEM's limit, and
tetrahedra, nodes, seconds (gf-precompute's own assembly + factor + solve figures, from
--timings-json) and the peak resident memory of the gf-precompute process (wait4's ru_maxrss);
then the FEM-BEM limit differences and the acceptance of issue 20 (the default FEM's distance to
its limit <= the BEM's at 642 and 2562 vertices; FEM and BEM limits within 0.5%).

Options (--options, comma-free names separated by spaces):
  bem             the boundary element method
  default         --method fem with no --tet-* flag (the library's default)
  fem:o1          linear tetrahedra, surface kept, no volume bound, radius-edge ratio bound 1.5
                  (--tet-order 1 --tet-max-volume 0 --tet-quality 1.5: the default before issue 20)
  fem:o2          quadratic, no volume bound
  fem:o1:cC       linear with --tet-max-volume C * h^3 / (6 sqrt 2), h the mean surface edge length
                  (C * the volume of a regular tetrahedron of edge h); C a float, e.g. 1 or 0.125
  fem:o2:cC       quadratic, likewise
  any of the fem ones with :qQ appended: --tet-quality Q instead of 1.5

The measured seconds and memory depend on the machine; everything else is deterministic. With
--update FILE the report replaces the text between the markers
  <!-- fem_accuracy.py --clamp CLAMP begin --> and <!-- fem_accuracy.py --clamp CLAMP end -->
in FILE (docs/validation.md; CLAMP is cut or faces, --clamp); the seconds and memory columns are
left out there (--no-timings is implied) so that a rerun on another machine gives the same bytes.

Usage: scripts/fem_accuracy.py [--tools DIR] [--levels 2,3,4] [--options 'bem default fem:o1 ...']
                               [--clamp cut|faces] [-o FILE | -] [--update docs/validation.md]
                               [--keep DIR] [--no-timings]
--keep DIR keeps the models and each run's figures there, and a rerun reuses the figures of runs
with the same flags (delete them after rebuilding gf-precompute with other defaults). The default
--options take a few minutes per clamp on one core (the BEM at 2562 vertices, one dense LU, and
the FEM runs at 2562 vertices dominate).
Exit 0 on success (the acceptance is reported, not enforced); 1 with a message naming the tool or
command that failed.
"""
import argparse
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

from number_format import g4

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
FIX = "lowest:0.125"  # below z = -0.75 R: the Loop sphere's radius R is about 0.72, not 1
PATCH_RADIUS = 0.35
YOUNGS, POISSON = 1.0, 0.3
DEFAULT_OPTIONS = "bem default fem:o1 fem:o2 fem:o1:q1.2 fem:o2:q1.2 fem:o1:c1"
# Observed orders outside [MIN_ORDER, MAX_ORDER] are not trusted (a sequence not yet in its
# asymptotic range: the extrapolation would amplify the irregular O(h) clamp-edge error); p = 1 then.
MIN_ORDER, MAX_ORDER = 0.5, 4.0
BEGIN, END = "<!-- fem_accuracy.py --clamp {} begin -->", "<!-- fem_accuracy.py --clamp {} end -->"


class Failure(Exception):
    pass


def run(cmd, what):
    """Runs cmd; returns (stdout, stderr)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise Failure(f"{what} failed (exit {proc.returncode}): {' '.join(shlex.quote(c) for c in cmd)}\n{err}")
    return out, err


def run_measured(cmd, what, workdir):
    """Runs cmd with stdout/stderr to files and returns (stderr text, peak RSS bytes of the process)."""
    out_path, err_path = os.path.join(workdir, "stdout.txt"), os.path.join(workdir, "stderr.txt")
    with open(out_path, "w") as out, open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
    with open(err_path) as f:
        err_text = f.read()
    if proc.returncode != 0:
        raise Failure(f"{what} failed (exit {proc.returncode}): {' '.join(shlex.quote(c) for c in cmd)}\n{err_text}")
    return err_text, usage.ru_maxrss * 1024


def h5_read(path, dataset):
    """A dataset's values (flattened, row-major) as floats, through h5dump."""
    out, _ = run(["h5dump", "-y", "-w", "0", "-m", "%.17g", "-d", dataset, path], f"h5dump {dataset} of {path}")
    m = re.search(r"DATA\s*\{(.*?)\}", out, re.S)
    if not m:
        raise Failure(f"h5dump: no data for {dataset} in {path}")
    text = m.group(1).strip()
    return [float(v) for v in re.split(r"[,\s]+", text) if v] if text else []


def h5_write_specified(path, rows, workdir):
    """Writes the float64 dataset /specified (len(rows), len(rows[0])) with h5import."""
    data = os.path.join(workdir, "specified.txt")
    conf = os.path.join(workdir, "specified.conf")
    with open(data, "w") as f:
        for row in rows:
            f.write(" ".join(repr(float(v)) for v in row) + "\n")
    with open(conf, "w") as f:
        f.write("PATH specified\nINPUT-CLASS TEXTFP\nRANK 2\n")
        f.write(f"DIMENSION-SIZES {len(rows)} {len(rows[0])}\nOUTPUT-CLASS FP\nOUTPUT-SIZE 64\n")
    if os.path.exists(path):
        os.remove(path)
    run(["h5import", data, "-c", conf, "-o", path], "h5import")


def base_face_clamp(path, level):
    """The vertices of a gf-mesh file (any support) in the closed Loop domains of the two base faces
    beside the lowest base edge: D(v) = the base faces around a base vertex, D(a) & D(b) for the
    vertex splitting edge (a, b). The clamp's edge is then the image of base edges at every level."""
    base = h5_read(path, "/mesh/base_control_vertices")
    n0 = len(base) // 3
    f0 = [int(f) for f in h5_read(path, "/mesh/level_0/faces")]
    faces = [tuple(f0[k:k + 3]) for k in range(0, len(f0), 3)]
    low = sorted(range(n0), key=lambda i: base[3 * i + 2])[:2]
    clamp = {k for k, f in enumerate(faces) if low[0] in f and low[1] in f}
    domain = [{k for k, f in enumerate(faces) if i in f} for i in range(n0)]
    if level > 0:
        parents = [int(p) for p in h5_read(path, "/mesh/odd_parents")]
        for k in range(0, len(parents), 2):
            domain.append(domain[parents[k]] & domain[parents[k + 1]])
    return [i for i, d in enumerate(domain) if d & clamp]


class Model:
    def __init__(self, tools, level, workdir, clamp):
        self.level = level
        self.clamp = clamp
        self.path = os.path.join(workdir, f"sphere{level}.{clamp}.mesh.h5")
        subdivide = [os.path.join(tools, "gf-subdivide"), os.path.join(REPO, "examples", "icosahedron.obj"),
                     "--levels", str(level), "-o", self.path]
        run(subdivide + ["--fix", FIX], f"gf-subdivide --levels {level}")
        if clamp == "faces":
            index_file = os.path.join(workdir, f"clamp{level}.txt")
            with open(index_file, "w") as f:
                f.write("\n".join(str(i) for i in base_face_clamp(self.path, level)) + "\n")
            run(subdivide + ["--fix", "file:" + index_file], f"gf-subdivide --levels {level} --fix file:")
        v = h5_read(self.path, "/mesh/vertices")
        self.n = len(v) // 3
        self.x = [v[3 * i:3 * i + 3] for i in range(self.n)]
        faces = [int(f) for f in h5_read(self.path, f"/mesh/level_{level}/faces")]
        area = h5_read(self.path, f"/mesh/level_{level}/nodal_area")
        fixed = [int(f) for f in h5_read(self.path, "/support/fixed")]
        edges = set()
        for k in range(0, len(faces), 3):
            a, b, c = faces[k:k + 3]
            for i, j in ((a, b), (b, c), (c, a)):
                edges.add((min(i, j), max(i, j)))
        self.mean_edge = sum(math.dist(self.x[i], self.x[j]) for i, j in edges) / len(edges)
        self.top = max(range(self.n), key=lambda i: self.x[i][2])
        self.load = [0.0] * self.n
        for i, (px, py, pz) in enumerate(self.x):
            r2 = (px * px + py * py) / PATCH_RADIUS**2
            if pz > 0 and r2 < 1 and not fixed[i]:
                self.load[i] = (1 - r2)**2
        self.weights = [self.load[i] * area[i] for i in range(self.n)]
        self.num_fixed = sum(fixed)
        field = [0.0] * (3 * self.n)
        for i in range(self.n):
            field[3 * i + 2] = -self.load[i] / YOUNGS
        self.rhs = os.path.join(workdir, f"sphere{level}.{clamp}.rhs.h5")
        h5_write_specified(self.rhs, [field], workdir)

    def regular_tet_volume(self):
        return self.mean_edge**3 / (6 * math.sqrt(2))


def option_flags(name, model):
    if name == "bem":
        return []
    if name == "default":
        return ["--method", "fem"]
    parts = name.split(":")
    if parts[0] != "fem" or len(parts) < 2 or parts[1] not in ("o1", "o2"):
        raise Failure(f"unknown option '{name}' (bem, default, fem:o1|o2[:cC][:qQ])")
    flags = ["--method", "fem", "--tet-order", parts[1][1], "--tet-max-volume", "0", "--tet-quality", "1.5"]
    for p in parts[2:]:
        if p.startswith("c"):
            flags[5] = f"{float(p[1:]) * model.regular_tet_volume():.6g}"
        elif p.startswith("q"):
            flags[7] = p[1:]
        else:
            raise Failure(f"unknown option part '{p}' in '{name}'")
    return flags


def solve(tools, model, name, workdir):
    out = os.path.join(workdir, f"{name.replace(':', '_')}_{model.level}.{model.clamp}.greens.h5")
    cached = out + ".result.json"
    if os.path.exists(cached):  # --keep: an earlier run's figures for the same option and level
        with open(cached) as f:
            rec = json.load(f)
        if rec.get("flags") == option_flags(name, model):
            return rec
    timings = out + ".timings.json"
    cmd = [os.path.join(tools, "gf-precompute"), model.path, "--columns", "none", "--rhs", model.rhs,
           "--no-body-force", "--youngs", str(YOUNGS), "--poisson", str(POISSON), "--threads", "1",
           "--timings-json", timings, "-o", out] + option_flags(name, model)
    _, peak = run_measured(cmd, f"gf-precompute ({name}, L = {model.level})", workdir)
    rows = [int(r) for r in h5_read(out, "/greens/row_vertices")]
    resp = h5_read(out, "/greens/responses")
    uz = [0.0] * model.n
    for k, vtx in enumerate(rows):
        uz[vtx] = resp[3 * k + 2]
    with open(timings) as f:
        t = json.load(f)
    rec = {
        "top": uz[model.top],
        "mean": sum(w * u for w, u in zip(model.weights, uz)) / sum(model.weights),
        "seconds": sum(float(t.get(k, 0)) for k in ("assembly_seconds", "factor_seconds", "solve_seconds")),
        "peak_bytes": peak,
        "tets": int(t.get("tetrahedra", 0)),
        "nodes": int(t.get("nodes", 0)),
        "flags": option_flags(name, model),
    }
    os.remove(out)
    with open(cached, "w") as f:
        json.dump(rec, f)
    return rec


def richardson(values):
    """(limit, order, clean) from the last three values of a sequence at h, h/2, h/4."""
    f1, f2, f3 = values[-3:]
    d1, d2 = f2 - f1, f3 - f2
    if d2 != 0 and 2**MIN_ORDER <= d1 / d2 <= 2**MAX_ORDER:
        p = math.log2(d1 / d2)
        return f3 + d2 / (2**p - 1), p, True
    return f3 + d2, 1.0, False


def pct(x):
    return f"{100 * x:.2f}%"


def describe(name):
    if name == "bem":
        return "BEM"
    if name == "default":
        return "FEM default (no --tet-* flag)"
    parts = name.split(":")
    s = "linear" if parts[1] == "o1" else "quadratic"
    bound = "no volume bound"
    extra = ""
    for p in parts[2:]:
        if p.startswith("c"):
            bound = f"volume <= {p[1:]} V_reg(h)"
        else:
            extra = f", --tet-quality {p[1:]}"
    return f"FEM {s}, {bound}{extra}"


def report(models, options, results, timings):
    lines = []
    w = lines.append
    clamp = ("`--fix lowest:0.125` (z < -0.75 R)" if models[0].clamp == "cut" else
             "`--fix file:` the Loop domains of the two base faces beside the lowest base edge")
    w(f"Loop sphere family (`examples/icosahedron.obj`, `gf-subdivide --levels L`), clamp {clamp}, "
      f"traction patch t = -e_z (1 - (r/{PATCH_RADIUS})^2)^2 on top as one `--rhs` field, E = {YOUNGS:g}, "
      f"nu = {POISSON:g}. V_reg(h) = h^3 / (6 sqrt 2), h the mean surface edge length. Generated by "
      "`scripts/fem_accuracy.py`.")
    w("")
    w("| L | vertices | fixed | mean edge h | V_reg(h) |")
    w("|---|---|---|---|---|")
    for m in models:
        w(f"| {m.level} | {m.n} | {m.num_fixed} | {g4(m.mean_edge)} | {g4(m.regular_tet_volume())} |")
    limits = {}
    for obs in ("top", "mean"):
        for name in options:
            limits[(name, obs)] = richardson([results[(name, m.level)][obs] for m in models])
    for obs, title in (("top", "top vertex u_z"), ("mean", "load-weighted mean u_z")):
        bem_limit = limits[("bem", obs)][0]
        w("")
        w(f"**{title}** (E-scaled). Own limit: the option's Richardson limit; BEM limit: "
          f"{g4(bem_limit)}.")
        w("")
        head = "| option | L | value | to own limit | to BEM limit | tetrahedra | nodes |"
        sep = "|---|---|---|---|---|---|---|"
        if timings:
            head += " seconds | peak memory |"
            sep += "---|---|"
        w(head)
        w(sep)
        for name in options:
            lim, _, _ = limits[(name, obs)]
            for m in models:
                r = results[(name, m.level)]
                row = (f"| {describe(name)} | {m.level} | {g4(r[obs])} | {pct(abs(r[obs] - lim) / abs(lim))} | "
                       f"{pct(abs(r[obs] - bem_limit) / abs(bem_limit))} | {r['tets'] or '-'} | {r['nodes'] or '-'} |")
                if timings:
                    row += f" {r['seconds']:.2f} | {r['peak_bytes'] / 2**20:.0f} MiB |"
                w(row)
        w("")
        w("| option | limit | observed order | FEM - BEM limit |")
        w("|---|---|---|---|")
        for name in options:
            lim, p, clean = limits[(name, obs)]
            order = f"{p:.2f}" if clean else "outside [0.5, 4]: p = 1 assumed"
            diff = "-" if name == "bem" else pct((lim - bem_limit) / abs(bem_limit))
            w(f"| {describe(name)} | {g4(lim)} | {order} | {diff} |")
    if "default" in options and "bem" in options:
        w("")
        w("**Acceptance (issue 20):** the default FEM's distance to its own limit is at most the BEM's "
          "at the two finest levels, and the two limits agree within 0.5%.")
        w("")
        w("| observable | L | default FEM to its limit | BEM to its limit | holds |")
        w("|---|---|---|---|---|")
        for obs in ("top", "mean"):
            fl, bl = limits[("default", obs)][0], limits[("bem", obs)][0]
            for m in models[-2:]:
                df = abs(results[("default", m.level)][obs] - fl) / abs(fl)
                db = abs(results[("bem", m.level)][obs] - bl) / abs(bl)
                w(f"| {obs} | {m.level} | {pct(df)} | {pct(db)} | {'yes' if df <= db else 'no'} |")
        w("")
        w("| observable | default FEM limit | BEM limit | difference | within 0.5% |")
        w("|---|---|---|---|---|")
        for obs in ("top", "mean"):
            fl, bl = limits[("default", obs)][0], limits[("bem", obs)][0]
            d = abs(fl - bl) / abs(bl)
            w(f"| {obs} | {g4(fl)} | {g4(bl)} | {pct(d)} | {'yes' if d <= 0.005 else 'no'} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tools", default=os.path.join(REPO, "build", "bin"))
    ap.add_argument("--levels", default="2,3,4")
    ap.add_argument("--options", default=DEFAULT_OPTIONS)
    ap.add_argument("-o", "--output", default="-")
    ap.add_argument("--update", help="replace the marked block of this Markdown file (no timings)")
    ap.add_argument("--keep", help="keep the models in this directory")
    ap.add_argument("--no-timings", action="store_true")
    ap.add_argument("--clamp", default="cut", choices=("cut", "faces"),
                    help="cut: --fix lowest:0.125 (z < -0.75 R); faces: the Loop domains of the two base faces "
                    "beside the lowest base edge (a clamp edge that is the same curve at every level)")
    a = ap.parse_args()
    levels = [int(s) for s in a.levels.split(",")]
    options = a.options.split()
    if len(levels) < 3:
        sys.stderr.write("fem_accuracy.py: --levels needs at least three levels for the extrapolation\n")
        sys.exit(2)
    if "bem" not in options:
        sys.stderr.write("fem_accuracy.py: --options needs bem (the reference of the comparison)\n")
        sys.exit(2)
    for tool in ("gf-subdivide", "gf-precompute"):
        if not os.access(os.path.join(a.tools, tool), os.X_OK):
            sys.stderr.write(f"fem_accuracy.py: {os.path.join(a.tools, tool)}: not found (build it, or --tools)\n")
            sys.exit(1)
    for tool in ("h5dump", "h5import"):
        if not shutil.which(tool):
            sys.stderr.write(f"fem_accuracy.py: {tool} not found (the HDF5 tools package)\n")
            sys.exit(1)
    workdir = a.keep or tempfile.mkdtemp(prefix="fem_accuracy.")
    os.makedirs(workdir, exist_ok=True)
    try:
        models = [Model(a.tools, L, workdir, a.clamp) for L in levels]
        results = {}
        for name in options:
            for m in models:
                t0 = time.time()
                results[(name, m.level)] = solve(a.tools, m, name, workdir)
                r = results[(name, m.level)]
                sys.stderr.write(f"fem_accuracy.py: {name} L={m.level}: top {r['top']:.6g} mean {r['mean']:.6g} "
                                 f"tets {r['tets']} ({time.time() - t0:.1f} s wall, "
                                 f"{r['peak_bytes'] / 2**20:.0f} MiB)\n")
        text = report(models, options, results, timings=not a.no_timings)
        if a.update:
            quiet = report(models, options, results, timings=False)
            begin, end = BEGIN.format(a.clamp), END.format(a.clamp)
            with open(a.update) as f:
                doc = f.read()
            if begin not in doc or end not in doc:
                raise Failure(f"{a.update}: no '{begin}' ... '{end}' block to replace")
            head, rest = doc.split(begin, 1)
            _, tail = rest.split(end, 1)
            with open(a.update, "w") as f:
                f.write(head + begin + "\n" + quiet + end + tail)
        if a.output == "-":
            sys.stdout.write(text)
        else:
            with open(a.output, "w") as f:
                f.write(text)
    except Failure as e:
        sys.stderr.write(f"fem_accuracy.py: {e}\n")
        sys.exit(1)
    finally:
        if not a.keep:
            shutil.rmtree(workdir, ignore_errors=True)


if __name__ == "__main__":
    main()
