#!/usr/bin/env python3
"""The pressed sphere against Hertz, over depth and mesh resolution (python3, standard library only).

Builds the sphere models from the shipped examples/icosahedron.obj at several Loop levels
(gf-subdivide --levels L --fix lowest:0.15; L = 2, 3, 4: 162, 642, 2562 vertices; L = 5, 10242
vertices, with --max-level 5: its dense BEM needs about 7 GB and 15+ minutes), precomputes their
Green's functions by BEM (gf-precompute, E = 1, nu = 0.3), presses a rigid sphere into the top of
each through `gf-simulate --stream` (probe sphere, solve, contact, displacements, tractionat) and
compares the force with Hertz's F = 4/3 E* sqrt(R_e) d^(3/2). Writes a Markdown report with no
timestamps or timings, so reruns give the same bytes.

Usage: scripts/hertz.py [--tools DIR] [-o docs/hertz.md | -] [--max-level 4] [--radius 0.5]
                        [--depths 0.0025,0.005,...] [--min-contacts 7] [--keep DIR]
Exit 0 on success; 1 with a message naming the tool or command that failed.
"""
import argparse
import math
import os
import shlex
import shutil
import subprocess
import sys
import tempfile

from number_format import g4

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
TOOLS = ("gf-subdivide", "gf-precompute", "gf-simulate")
DEFAULT_DEPTHS = (0.0025, 0.005, 0.01, 0.02, 0.03, 0.04, 0.06, 0.08)
YOUNGS, POISSON = 1.0, 0.3
FIX = "lowest:0.15"
CONTACT_TOLERANCE = 1e-9  # gf-simulate's default, passed explicitly
MAX_CONTACT_ITERATIONS = 60  # gf-simulate's default, passed explicitly
FIT_MIN_CONTACTS = 3  # depths used for the exponent fit


class Failure(Exception):
    pass


def fail(message):
    sys.stderr.write(f"hertz.py: {message}\n")
    sys.exit(1)


def e4(x):
    """4 significant digits in scientific notation (forces)."""
    x = float(x) + 0.0
    return f"{x:.3e}"


def depth_text(d):
    return f"{d:g}"


class Tools:
    def __init__(self, folder):
        self.folder = folder
        self.paths = {}
        for t in TOOLS:
            p = os.path.join(folder, t)
            if not (os.path.isfile(p) and os.access(p, os.X_OK)):
                raise Failure(f"{t}: not found (or not executable) in {folder} (give the tools' folder with --tools DIR)")
            self.paths[t] = p

    def argv(self, tool, args):
        return [self.paths[tool]] + list(args)

    def version(self, tool):
        line = run(self.argv(tool, ["--version"]), tool, cwd=None).strip()
        return line.splitlines()[0] if line else "(no version)"


def shown(tool, args):
    """The command line as the report shows it: the tool by name, paths inside the repository
    relative to its root, the scratch folder's files by name."""
    words = [tool]
    for a in args:
        if os.path.isabs(a) and a.startswith(REPO + os.sep):
            a = os.path.relpath(a, REPO)
        words.append(a)
    return " ".join(shlex.quote(w) for w in words)


def run(argv, name, cwd, stdin_text=None):
    try:
        p = subprocess.run(argv, cwd=cwd, input=stdin_text, capture_output=True, text=True)
    except OSError as e:
        raise Failure(f"{name}: cannot run {argv[0]}: {e.strerror}")
    if p.returncode != 0:
        err = p.stderr.strip().splitlines()
        tail = ("; " + err[-1]) if err else ""
        raise Failure(f"{name} failed (exit {p.returncode}): {' '.join(shlex.quote(a) for a in argv)}{tail}")
    return p.stdout


def read_obj(path):
    vertices, faces = [], []
    with open(path, encoding="utf-8") as f:
        for line in f:
            w = line.split()
            if not w or w[0].startswith("#"):
                continue
            if w[0] == "v":
                vertices.append(tuple(float(x) for x in w[1:4]))
            elif w[0] == "f":
                faces.append(tuple(int(x.split("/")[0]) - 1 for x in w[1:4]))
    if not vertices or not faces:
        raise Failure(f"{path}: no vertices or no faces (gf-subdivide --export-mesh)")
    return vertices, faces


class Stream:
    """One `gf-simulate --stream` session driven in lock step: a command, its reply line."""

    def __init__(self, argv, shown_command, cwd):
        self.shown = shown_command
        self.line = 0
        try:
            self.p = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, bufsize=1)
        except OSError as e:
            raise Failure(f"gf-simulate: cannot run {argv[0]}: {e.strerror}")

    def ask(self, command, extra_lines=0):
        self.line += 1
        try:
            self.p.stdin.write(command + "\n")
            self.p.stdin.flush()
        except BrokenPipeError:
            self._died(command)
        reply = self.p.stdout.readline()
        if not reply:
            self._died(command)
        reply = reply.rstrip("\n")
        if not reply.startswith("ok"):
            raise Failure(f"gf-simulate ({self.shown}): '{command}' answered '{reply}'")
        data = [self.p.stdout.readline().rstrip("\n") for _ in range(extra_lines)]
        return reply.split()[1:], data

    def _died(self, command):
        self.p.wait()
        err = self.p.stderr.read().strip().splitlines()
        raise Failure(f"gf-simulate ({self.shown}) ended (exit {self.p.returncode}) at '{command}'"
                      + (f": {err[-1]}" if err else ""))

    def close(self):
        try:
            self.p.stdin.write("quit\n")
            self.p.stdin.close()
        except BrokenPipeError:
            pass
        self.p.stdout.read()
        err = self.p.stderr.read()
        if self.p.wait() != 0:
            raise Failure(f"gf-simulate ({self.shown}) failed (exit {self.p.returncode}): {err.strip()}")


def hertz_force(d, R, R_body):
    e_star = YOUNGS / (1 - POISSON ** 2)
    r_e = 1.0 / (1.0 / R + 1.0 / R_body)
    return 4.0 / 3.0 * e_star * math.sqrt(r_e) * d ** 1.5, r_e


def fit_exponent(points):
    """Least-squares slope of log F over log d."""
    if len(points) < 2:
        return None
    xs = [math.log(d) for d, _ in points]
    ys = [math.log(f) for _, f in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx


def study_level(tools, work, level, depths, R, commands):
    ico = os.path.join(REPO, "examples", "icosahedron.obj")
    if not os.path.isfile(ico):
        raise Failure(f"{ico}: missing (the shipped icosahedron)")
    mesh_obj, mesh_h5, greens = f"sphere{level}.obj", f"sphere{level}.mesh.h5", f"sphere{level}.greens.h5"
    sub_args = [ico, "--levels", str(level), "--fix", FIX, "--export-mesh", mesh_obj, "-q", "-o", mesh_h5]
    pre_args = [mesh_h5, "--method", "bem", "--youngs", f"{YOUNGS:g}", "--poisson", f"{POISSON:g}", "--no-body-force",
                "-q", "-o", greens]
    sim_args = [greens, "--stream", "--contact-tolerance", f"{CONTACT_TOLERANCE:g}",
                "--max-contact-iterations", str(MAX_CONTACT_ITERATIONS), "-q"]
    commands += [shown("gf-subdivide", sub_args), shown("gf-precompute", pre_args), shown("gf-simulate", sim_args)]
    sys.stderr.write(f"hertz.py: level {level}: gf-subdivide, gf-precompute (BEM) ...\n")
    run(tools.argv("gf-subdivide", sub_args), "gf-subdivide", cwd=work)
    run(tools.argv("gf-precompute", pre_args), "gf-precompute", cwd=work)

    V, F = read_obj(os.path.join(work, mesh_obj))
    top = max(range(len(V)), key=lambda i: (V[i][2], -i))
    tx, ty, tz = V[top]
    ring = set()
    for f in F:
        if top in f:
            ring.update(f)
    ring.discard(top)
    h = sum(math.dist(V[top], V[w]) for w in ring) / len(ring)
    # The mesh's radius of curvature at the top towards each first-ring vertex: r^2 / (2 dz).
    ring_radii = [((V[w][0] - tx) ** 2 + (V[w][1] - ty) ** 2) / (2 * (tz - V[w][2])) for w in ring]
    lo = [min(v[k] for v in V) for k in range(3)]
    hi = [max(v[k] for v in V) for k in range(3)]
    tolerance = CONTACT_TOLERANCE * math.dist(lo, hi)

    sys.stderr.write(f"hertz.py: level {level}: {len(V)} vertices, pressing at {len(depths)} depths ...\n")
    sim = Stream(tools.argv("gf-simulate", sim_args), shown("gf-simulate", sim_args), cwd=work)
    rows = []
    for d in depths:
        # A cold start at every depth: 'probe off' + 'solve' empties the contact set, so that the
        # result does not depend on the order of the depths.
        sim.ask("probe off")
        sim.ask("solve")
        c = (tx, ty, tz + R - d)
        sim.ask(f"probe sphere {c[0]!r} {c[1]!r} {c[2]!r} {R!r}")
        words, _ = sim.ask("solve")
        if len(words) < 6 or words[0] != "force" or words[4] != "constraints":
            raise Failure(f"gf-simulate: unexpected reply to 'solve': ok {' '.join(words)}")
        fx, fy, fz = (float(w) for w in words[1:4])
        words, _ = sim.ask("contact")
        contact = [int(w) for w in words[1:]]
        if len(contact) != int(words[0]):
            raise Failure(f"gf-simulate: 'contact' replied {words[0]} vertices but listed {len(contact)}")
        words, data = sim.ask("displacements", extra_lines=len(V))
        if int(words[0]) != len(V):
            raise Failure(f"gf-simulate: {words[0]} displacements for a mesh of {len(V)} vertices")
        u = [tuple(float(x) for x in line.split()) for line in data]
        # Penetration of the deformed surface into the obstacle, over every vertex.
        penetration = max(R - math.dist(c, tuple(V[i][k] + u[i][k] for k in range(3))) for i in range(len(V)))
        # Contact tractions: compressive means n . p >= 0, n from the obstacle's centre to the node.
        worst_pull, max_press, r_contact = 0.0, 0.0, 0.0
        for v in contact:
            words, _ = sim.ask(f"tractionat {v}")
            p = [float(w) for w in words[:3]]
            x = [V[v][k] + u[v][k] for k in range(3)]
            n = [x[k] - c[k] for k in range(3)]
            ln = math.sqrt(sum(a * a for a in n))
            lam = sum(n[k] * p[k] for k in range(3)) / ln
            worst_pull = min(worst_pull, lam)
            max_press = max(max_press, lam)
            r_contact = max(r_contact, math.hypot(V[v][0] - tx, V[v][1] - ty))
        hz, r_e = hertz_force(d, R, tz)
        a = math.sqrt(r_e * d)
        rows.append(dict(d=d, contacts=len(contact), force=-fz, lateral=math.hypot(fx, fy), hertz=hz, ratio=-fz / hz,
                         a=a, across=2 * a / h, r_contact=r_contact, penetration=penetration,
                         tensile=worst_pull < -1e-9 * max_press))
    sim.close()
    return dict(level=level, vertices=len(V), top=top, top_z=tz, top_xy=(tx, ty), h=h, tolerance=tolerance,
                ring_radii=(min(ring_radii), max(ring_radii)), valence=len(ring),
                r_e=hertz_force(1.0, R, tz)[1], rows=rows)


def summarize(res, K):
    rows = res["rows"]
    fit = [(r["d"], r["force"]) for r in rows if r["contacts"] >= FIT_MIN_CONTACTS]
    res["exponent"] = fit_exponent(fit)
    res["fit_depths"] = [d for d, _ in fit]
    good = [r for r in rows if r["contacts"] >= K]
    res["good"] = good
    res["max_dev"] = max((abs(r["ratio"] - 1) for r in good), default=None)
    res["max_dev_all"] = max(abs(r["ratio"] - 1) for r in rows)
    checks = []
    for a, b in zip(rows, rows[1:]):
        if not b["force"] > a["force"]:
            checks.append(f"the force does not grow from d = {depth_text(a['d'])} to {depth_text(b['d'])} "
                          f"({e4(a['force'])} to {e4(b['force'])})")
        if b["contacts"] < a["contacts"]:
            checks.append(f"the contact set shrinks from d = {depth_text(a['d'])} to {depth_text(b['d'])} "
                          f"({a['contacts']} to {b['contacts']} vertices)")
    for r in rows:
        if r["penetration"] > res["tolerance"]:
            checks.append(f"d = {depth_text(r['d'])}: a vertex penetrates the obstacle by {g4(r['penetration'])} "
                          f"(tolerance {g4(res['tolerance'])})")
        if r["tensile"]:
            checks.append(f"d = {depth_text(r['d'])}: a contact traction pulls")
        if r["lateral"] > 1e-6 * r["force"]:
            checks.append(f"d = {depth_text(r['d'])}: lateral force {g4(r['lateral'])} (vertical {e4(r['force'])})")
        if r["force"] <= 0:
            checks.append(f"d = {depth_text(r['d'])}: the obstacle does not push the body down (force {e4(r['force'])})")
    res["checks"] = checks


def pct(x):
    return "n/a" if x is None else f"{g4(100 * x)}%"


def paragraph(results, K):
    """What the numbers show, worded from the numbers (no claim is written by hand)."""
    out = []
    one = [(res, r) for res in results for r in res["rows"] if r["contacts"] == 1]
    if one:
        lo = min(r["ratio"] for _, r in one)
        hi = max(r["ratio"] for _, r in one)
        linear = all(abs(r["force"] / r["d"] / (s["force"] / s["d"]) - 1) < 1e-6
                     for res in results for r in res["rows"] for s in res["rows"] if r["contacts"] == s["contacts"] == 1)
        falling = all(b["ratio"] < a["ratio"] for res in results for a, b in zip(res["rows"], res["rows"][1:])
                      if a["contacts"] == b["contacts"] == 1)
        text = (f"Where a single vertex touches ({len(one)} of the {sum(len(res['rows']) for res in results)} solves), "
                f"the ratio to Hertz is {g4(lo)} to {g4(hi)}")
        if linear:
            text += ("; the force is linear in d there (that vertex's point-load stiffness, against Hertz's d^1.5)"
                     + (", so the ratio falls as d grows" if falling else ""))
        out.append(text + ".")
    # Agreement against the patch's size in mesh spacings.
    bands = [(0, 1), (1, 2), (2, 3), (3, math.inf)]
    parts = []
    for b0, b1 in bands:
        sel = [r for res in results for r in res["rows"] if b0 <= r["across"] < b1]
        if not sel:
            continue
        dev = max(abs(r["ratio"] - 1) for r in sel)
        label = f"2a/h ≥ {b0}" if b1 == math.inf else f"{b0} ≤ 2a/h < {b1}"
        parts.append(f"{label}: {pct(dev)} ({len(sel)} solves)")
    if parts:
        out.append("The largest |ratio − 1| by the Hertz patch's diameter 2a in edge lengths h at the top, "
                   "over all resolutions: " + "; ".join(parts) + ".")
    known = [res for res in results if res["max_dev"] is not None]
    if known:
        text = ", ".join(f"{pct(res['max_dev'])} on {res['vertices']} vertices (d = "
                         f"{', '.join(depth_text(r['d']) for r in res['good'])})" for res in known)
        out.append(f"Where at least {K} vertices touch, the largest |ratio − 1| is {text}.")
        # Resolutions compared at the same depths: those where each of them has K contacts.
        if len(known) >= 2:
            common = [d for d in (r["d"] for r in known[0]["rows"])
                      if all(any(r["d"] == d and r["contacts"] >= K for r in res["rows"]) for res in known)]
            if common:
                devs = [max(abs(r["ratio"] - 1) for r in res["rows"] if r["d"] in common) for res in known]
                trend = ""
                if all(b < a for a, b in zip(devs, devs[1:])):
                    trend = ": it falls with refinement"
                elif all(b > a for a, b in zip(devs, devs[1:])):
                    trend = ": it grows with refinement"
                out.append(f"At the depths where all of these have at least {K} contacts "
                           f"(d = {', '.join(depth_text(d) for d in common)}), it is "
                           + ", ".join(f"{pct(m)} on {res['vertices']}" for m, res in zip(devs, known)) + trend + ".")
        for res in known:
            rows = res["rows"]
            worst = max(res["good"], key=lambda r: abs(r["ratio"] - 1))
            i = rows.index(worst)
            if i > 0 and rows[i - 1]["contacts"] == worst["contacts"]:
                out.append(f"On {res['vertices']} vertices that largest deviation (ratio {g4(worst['ratio'])}, d = "
                           f"{depth_text(worst['d'])}) is at a depth where the contact set has not grown since "
                           f"d = {depth_text(rows[i - 1]['d'])} ({worst['contacts']} vertices at both); the ratios over "
                           f"the depths with at least {K} contacts run "
                           + " → ".join(g4(r["ratio"]) for r in res["good"]) + ".")
            else:
                out.append(f"On {res['vertices']} vertices the ratios over the depths with at least {K} contacts run "
                           + " → ".join(g4(r["ratio"]) for r in res["good"]) + ".")
    none = [res["vertices"] for res in results if res["max_dev"] is None]
    if none:
        out.append(f"On {', '.join(str(n) for n in none)} vertices no depth of the range has {K} contact vertices.")
    ex = [(res["vertices"], res["exponent"], res["fit_depths"]) for res in results if res["exponent"] is not None]
    if ex:
        out.append("The fitted exponent k of F ∝ d^k (Hertz: 1.5) is "
                   + ", ".join(f"{g4(k)} on {n} vertices ({len(ds)} depths)" for n, k, ds in ex) + ".")
    return " ".join(out)


def report(results, args, commands, versions, K, depths):
    L = []
    w = L.append
    rerun = "scripts/hertz.py --tools build/bin -o docs/hertz.md" + (f" --max-level {args.max_level}" if args.max_level != 4 else "")
    w("# The pressed sphere against Hertz")
    w("")
    w(f"Generated by `scripts/hertz.py`; do not edit by hand. Rerun from the repository root with "
      f"`{rerun}` (add `--max-level 5` for the 10242-vertex model: its dense BEM needs about 7 GB and "
      f"15+ minutes). The output has no timestamps or timings: a rerun on the same build gives the same bytes.")
    w("")
    w("## What was run")
    w("")
    w("Tools: " + ", ".join(f"`{v}`" for v in versions) + ".")
    w("")
    w(f"The sphere models: the shipped `examples/icosahedron.obj` Loop-subdivided L times, the lowest 15% "
      f"of the vertices fixed (the support), Green's functions by collocation BEM with E = {YOUNGS:g}, "
      f"ν = {POISSON:g}. In a scratch folder (`examples/` is the repository's), per level L:")
    w("")
    w("```")
    for c in commands:
        w(c)
    w("```")
    w("")
    w(f"A rigid sphere of radius R = {args.radius:g} is pressed into the top of each model: centred above the top "
      f"vertex (the vertex of largest z; on these meshes it sits at x = y = 0), at depth d below that vertex's z, "
      f"through gf-simulate's command stream ([formats/stream.md](../formats/stream.md)), per depth:")
    w("")
    w("```")
    w("probe off")
    w("solve                      # empties the contact set: every depth starts cold")
    w("probe sphere X Y Z_TOP+R-d R")
    w("solve                      # ok force FX FY FZ constraints S us T: F = -FZ")
    w("contact                    # ok K V1 ... VK: the contact vertices")
    w("displacements              # for the penetration check")
    w("tractionat V               # for every contact vertex: compressive?")
    w("```")
    w("")
    w(f"Frictionless contact by the simulator's active set (contact tolerance {CONTACT_TOLERANCE:g} × the "
      f"bounding-box diagonal, at most {MAX_CONTACT_ITERATIONS} rounds). Hertz: F = 4/3 E* √R_e d^(3/2), "
      f"E* = E/(1−ν²), 1/R_e = 1/R + 1/R_body, with R_body the top vertex's z: the subdivided icosahedron is "
      f"centred at the origin, so this is the body's radius at its top if it were a sphere (a Loop surface is "
      f"only nearly one). The Hertz contact radius is a = √(R_e d); h is the mean length of the edges at the "
      f"top vertex, so 2a/h is the Hertz patch's diameter in edge lengths. The exponent k of F ∝ d^k is a "
      f"least-squares fit of log F over log d over the depths with at least {FIT_MIN_CONTACTS} contact vertices.")
    w("")
    w("## Results by resolution")
    for res in results:
        w("")
        w(f"### L = {res['level']}: {res['vertices']} vertices")
        w("")
        w(f"Top vertex {res['top']} (valence {res['valence']}) at z = R_body = {g4(res['top_z'])}; "
          f"R_e = {g4(res['r_e'])}; h = {g4(res['h'])}. The mesh's radius of curvature at the top towards its "
          f"first ring, r²/(2Δz), is {g4(res['ring_radii'][0])} to {g4(res['ring_radii'][1])}.")
        w("")
        w("| depth d | contact vertices | 2a/h | force | Hertz | ratio |")
        w("|---|---|---|---|---|---|")
        for r in res["rows"]:
            w(f"| {depth_text(r['d'])} | {r['contacts']} | {g4(r['across'])} | {e4(r['force'])} | {e4(r['hertz'])} | "
              f"{g4(r['ratio'])} |")
        w("")
        if res["checks"]:
            w("Checks: **" + "; ".join(res["checks"]) + "**.")
        else:
            w("Checks: the force grows with every depth and the contact set never shrinks; no vertex penetrates the "
              "obstacle beyond the tolerance; every contact traction pushes; the lateral force is below 10⁻⁶ of the "
              "vertical.")
    w("")
    w("## Summary")
    w("")
    valences = sorted({res["valence"] for res in results})
    w(f"Agreement is counted only where at least K = {K} vertices touch: a contact patch needs a few vertices "
      f"across it (at least three along a diameter) before nodal tractions can resemble Hertz's pressure "
      f"distribution; with fewer, the force is a point or line load on the discretisation. The top vertex has "
      f"valence {' or '.join(str(v) for v in valences)} here, so the top vertex with its whole first ring, the "
      f"smallest such patch, is {' or '.join(str(v + 1) for v in valences)} vertices.")
    w("")
    w(f"| L | vertices | depths with ≥ {K} contacts | max \\|ratio − 1\\| there | max \\|ratio − 1\\| over all depths | "
      f"fitted k (depths with ≥ {FIT_MIN_CONTACTS} contacts) |")
    w("|---|---|---|---|---|---|")
    for res in results:
        good = ", ".join(depth_text(r["d"]) for r in res["good"]) or "none"
        k = "n/a" if res["exponent"] is None else (
            f"{g4(res['exponent'])} (d = {depth_text(res['fit_depths'][0])} .. {depth_text(res['fit_depths'][-1])})")
        w(f"| {res['level']} | {res['vertices']} | {good} | {pct(res['max_dev'])} | {pct(res['max_dev_all'])} | {k} |")
    w("")
    w(paragraph(results, K))
    w("")
    return "\n".join(L)


def main():
    ap = argparse.ArgumentParser(description="The pressed sphere against Hertz, over depth and mesh resolution.")
    ap.add_argument("--tools", default=os.path.join(REPO, "build", "bin"),
                    help="folder of the gf tools (default: build/bin under the repository root)")
    ap.add_argument("-o", "--output", default=os.path.join(REPO, "docs", "hertz.md"), help="Markdown output ('-': stdout)")
    ap.add_argument("--min-level", type=int, default=2, help="coarsest Loop level (default 2: 162 vertices)")
    ap.add_argument("--max-level", type=int, default=4, choices=(2, 3, 4, 5),
                    help="finest Loop level (default 4: 2562 vertices; 5: 10242 vertices, about 7 GB and 15+ minutes)")
    ap.add_argument("--radius", type=float, default=0.5, help="the rigid sphere's radius R (default 0.5)")
    ap.add_argument("--depths", default=",".join(f"{d:g}" for d in DEFAULT_DEPTHS),
                    help="comma-separated depths below the top vertex (default %(default)s)")
    ap.add_argument("--min-contacts", type=int, default=7, help="K: contact vertices for a depth to count in the summary")
    ap.add_argument("--keep", metavar="DIR", help="build the models in DIR and keep them (default: a removed temporary folder)")
    args = ap.parse_args()
    try:
        depths = sorted(float(x) for x in args.depths.split(","))
    except ValueError:
        fail(f"--depths: not a comma-separated list of numbers: {args.depths}")
    if not depths or any(not (d > 0 and math.isfinite(d)) for d in depths):
        fail("--depths: give positive depths")
    if not (args.radius > 0 and math.isfinite(args.radius)):
        fail("--radius: give a positive radius")
    if not 2 <= args.min_level <= args.max_level:
        fail(f"--min-level {args.min_level}: give 2 .. --max-level ({args.max_level})")
    if args.keep:
        work = os.path.abspath(args.keep)
        os.makedirs(work, exist_ok=True)
    else:
        work = tempfile.mkdtemp(prefix="gf-hertz-")
    try:
        tools = Tools(os.path.abspath(args.tools))
        versions = [tools.version(t) for t in TOOLS]
        results, commands = [], []
        for level in range(args.min_level, args.max_level + 1):
            res = study_level(tools, work, level, depths, args.radius, commands)
            summarize(res, args.min_contacts)
            results.append(res)
        text = report(results, args, commands, versions, args.min_contacts, depths)
    except Failure as e:
        fail(str(e))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        tmp = args.output + ".tmp"
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, args.output)
        sys.stderr.write(f"hertz.py: wrote {args.output}\n")


if __name__ == "__main__":
    main()
