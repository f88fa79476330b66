#!/usr/bin/env python3
"""Writes docs/RESULTS.md: the paper's tables and figures with ours beside them.

Reads only what a `make -f Makefile.models paper` run wrote under --paper (table1-3.csv,
figNN-*.csv, machine.json, per-model stats.json, sweep.csv, poke.txt and the pictures) and the
paper's own numbers (paper_numbers.py, from docs/algorithms.md §11). Standard library only.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import paper_numbers as P  # noqa: E402
from common import fail, num, read_csv, read_json, read_obj, write_text_atomic  # noqa: E402


def f(x, digits=3, unit=""):
    v = num(x)
    if v is None:
        return "n/a"
    if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        s = f"{v:.{digits}e}"
    elif abs(v) >= 100:
        s = f"{v:.0f}"
    else:
        s = f"{v:.{digits}g}"
    return s + unit


def t_us(x):
    """A time in microseconds, printed in µs, ms or s."""
    v = num(x)
    if v is None:
        return "n/a"
    if v < 1000:
        return f"{v:.3g} µs"
    if v < 1e6:
        return f"{v / 1e3:.3g} ms"
    return f"{v / 1e6:.3g} s"


def seconds(x):
    v = num(x)
    if v is None:
        return "n/a"
    if v < 60:
        return f"{v:.3g} s"
    if v < 3600:
        return f"{v / 60:.3g} min"
    return f"{v / 3600:.3g} h"


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join("n/a" if c is None or c == "" else str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


class Doc:
    def __init__(self, paper, out_path):
        self.paper = paper
        self.lines = []
        self.base = os.path.dirname(os.path.abspath(out_path))

    def link(self, path):
        return os.path.relpath(os.path.abspath(path), self.base)

    def add(self, *text):
        self.lines.extend(text)

    def figure(self, name, caption):
        png = os.path.join(self.paper, name + ".png")
        if not os.path.exists(png):
            self.add(f"*{name}: not drawn.*", "")
            return
        self.add(f"![{caption}]({self.link(png)})", "",
                 f"*{caption}* ([SVG]({self.link(os.path.join(self.paper, name + '.svg'))}), "
                 f"[CSV]({self.link(os.path.join(self.paper, name + '.csv'))}))", "")


def poke_info(path):
    info = {}
    if not os.path.exists(path):
        return info
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            w = line.split()
            if line.startswith("# vertex "):
                info["vertex"] = line[2:].strip()
            elif line.startswith("# sphere radius"):
                info["sphere"] = line[2:].strip()
            elif len(w) == 3 and w[1] == "poke-up":
                info["up"] = w[2]
    return info


def poke_picture(d, paper, m):
    """Model m's poke picture (NAME/poke.png) with its probe and links, when drawn."""
    png = os.path.join(paper, m, "poke.png")
    info = poke_info(os.path.join(paper, m, "poke.txt"))
    if os.path.exists(png):
        d.add(f"![{m} poked]({d.link(png)})", "",
              f"*{m}: {info.get('vertex', '')}; {info.get('sphere', '')}* "
              f"([frames]({d.link(os.path.join(paper, m, 'poke.frames.h5'))}), "
              f"[scenario]({d.link(os.path.join(paper, m, 'poke.txt'))}))", "")


def sweep_row(rows, scheme, eps):
    for r in rows or []:
        if r["scheme"] == scheme and num(r["epsilon"]) is not None and abs(num(r["epsilon"]) - eps) < 1e-12:
            return r
    return None


def patches_section(d, paper, models, stats):
    """Issue 16's acceptance tables from NAME/patches.json (gf-stats --contact-patches, Makefile.models)."""
    runs = [(m, read_json(os.path.join(paper, m, "patches.json"))) for m in models
            if os.path.exists(os.path.join(paper, m, "patches.json"))]
    if not runs:
        return
    d.add("## Contact patches: conditioning and solution error on compressed GFs", "",
          "`gf-stats MODEL --contact-patches --against DENSE` (lib/gf/studies/contact_patches.h): patches of s adjacent "
          "free vertices (breadth first over the mesh's edges from the seed vertex: the poke point, or Makefile.models' "
          "NAME_PATCH_SEED), each constrained whole (full, "
          "m = 3s) and along its vertex normals only (normal, m = s, as contact), pushed 10⁻³ × the diagonal along "
          "their mean normal. cond₁(C) = ‖C‖₁‖C⁻¹‖₁ of the capacitance matrix from a LU of C itself, on the dense "
          "and on the compressed GFs. The runtime refuses C above cond₁ = 1e12, or when its error model predicts a "
          "relative force error of 10 or more (the row then shows the unguarded LU solve's error); predicted: that "
          "model's force error (docs/algorithms.md §7), flagged `inaccurate` in the reply above 3 × the GF RMS. Errors "
          "of the compressed solve against the dense one, relative Frobenius norms: the constraint tractions, the "
          "displacements of every free vertex, and the total force. GF RMS: the compressed model's free-free RMS "
          "error (eq. 70, stats.json), the yardstick of issue 16.", "")
    rows = []
    for m, r in runs:
        gf_rms = (stats.get(m) or {}).get("rms_error")
        for c in r.get("patches") or []:
            cd, cc = num(c["reference"].get("cond_1")), num(c["model"].get("cond_1"))
            ratio = cc / cd if cd and cc is not None else None
            refused = "refused" if c["model"].get("refused") else "no"
            pe = num(c["model"].get("predicted_error"))
            flag = "inaccurate" if c["model"].get("inaccurate") else ("-" if pe is None else "no")
            rows.append([m, r.get("seed_vertex"), os.path.basename(r.get("model") or ""), c["kind"], c["vertices"],
                         f(cd) if cd is not None else "singular", f(cc) if cc is not None else "singular",
                         f(ratio, unit="x"), refused, f(pe), flag, f(c.get("traction_error_fro")),
                         f(c.get("displacement_error_fro")), f(c.get("force_error")), f(gf_rms)])
    d.add(table(["model", "seed", "compressed GFs", "constraints", "s", "cond₁ dense", "cond₁ compressed", "ratio",
                 "runtime refuses", "predicted force error", "flag", "traction error", "displacement error",
                 "force error", "GF RMS"], rows), "")
    rows = []
    for m, r in runs:
        sp = r.get("sphere")
        if not sp or not sp.get("frames"):
            continue
        fr = sp["frames"]
        last = fr[-1]
        solved = [x for x in fr if not x.get("refused")]
        worst = lambda key: max((num(x.get(key)) or 0.0) for x in solved) if solved else None  # noqa: E731
        gf_rms = num((stats.get(m) or {}).get("rms_error"))
        rows.append([m, f(sp.get("radius")), sp.get("target_contacts"), f"{last['reference_contacts']} / {'refused' if last.get('refused') else last['contacts']}",
                     len(fr), "yes" if sp.get("all_finest") else "no", sum(1 for x in fr if x.get("refused")),
                     f"{sum(1 for x in fr if not x.get('reference_converged'))} / {sum(1 for x in fr if not x.get('converged') and not x.get('refused'))}",
                     f(worst("displacement_error_fro")), f(worst("force_error")), f(2 * gf_rms if gf_rms else None)])
    if rows:
        d.add("A rigid sphere pressed in at the seed vertex (`--sphere-contacts N`: depths grown on the dense GFs until N "
              "vertices touch, replayed on the compressed ones; frictionless active set of `gf-simulate`, at most 60 "
              "rounds a frame, no time budget). Finest: every compressed frame solved at the finest level, neither "
              "refused nor degraded. Errors: the largest over the solved frames, relative Frobenius (displacements of "
              "the free vertices) and relative (total force), beside twice the GF RMS error (issue 16's bound).", "",
              table(["model", "radius (× diagonal)", "target contacts", "contacts at the last frame (dense / compressed)",
                     "frames", "finest", "refused frames", "unconverged frames (dense / compressed, of those solved)",
                     "displacement error", "force error", "2 × GF RMS"], rows), "")
        for m, r in runs:
            sp = r.get("sphere") or {}
            msgs = [x["refusal"] for x in sp.get("frames") or [] if x.get("refused")]
            if msgs:
                d.add(f"{m}: the compressed run refused {len(msgs)} frame(s); the first said: {msgs[0]}", "")


def selections_section(d, paper, models):
    """Issue 16: the budget against the paper's rule at equal RMS, from NAME/selections.csv (gf-stats --sweep
    --selections paper,budget, Makefile.models SELECTION_MODELS) by scripts/selection_table.py."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    import selection_table  # noqa: E402
    runs = [(m, read_csv(os.path.join(paper, m, "selections.csv"))) for m in models
            if os.path.exists(os.path.join(paper, m, "selections.csv"))]
    if not runs:
        return
    d.add("## Coefficient selection: the RMS budget against the paper's rule", "",
          "`gf-stats GREENS --sweep --selections paper,budget` (lifted Linear): the paper's rule (eq. 31-33, "
          "`gf-threshold --selection paper`) at the swept ε, and the budget (`--rms-target R`, the default rule: one "
          "weighted cut over the whole matrix, level 0 included, each column's MAX capped, checked by reconstruction; "
          "docs/algorithms.md §7) at each R, each with the paper's rule at the ε where its RMS is R beside it. At each "
          "budget row's measured free-free RMS error (eq. 70), the kept free-free blocks and the MAX error (eq. 71) "
          "of each rule, the paper's interpolated log-log between its sweep points (scripts/selection_table.py). "
          "Fewer blocks: paper / budget; MAX growth: budget / paper (issue 16: at least 1.5x fewer, at most 1.5x "
          "growth).", "")
    for m, rows in runs:
        t = selection_table.table(rows or [], [])
        if not t:
            d.add(f"{m}: no RMS level spanned by both sweeps ({d.link(os.path.join(paper, m, 'selections.csv'))}).", "")
            continue
        d.add(f"### {m}", "", table(["scheme", "RMS error", "paper: kept blocks", "paper: MAX", "budget: kept blocks",
                                     "budget: MAX", "fewer blocks", "MAX growth"],
                                    [[r[0], f(r[1]), f"{r[2]:.0f}", f(r[3]), f"{r[4]:.0f}", f(r[5]), f(r[6], unit="x"),
                                      f(r[7], unit="x")] for r in t]), "",
              f"{m}: the budget keeps {min(r[6] for r in t):.3g}x to {max(r[6] for r in t):.3g}x fewer blocks at "
              f"equal RMS from {100 * t[0][1]:.3g}% to {100 * t[-1][1]:.3g}%; the MAX error grows by at most "
              f"{max(r[7] for r in t):.3g}x.", "")
        png = os.path.join(paper, m, "selections.png")
        if os.path.exists(png):
            d.add(f"![{m}: error against compression, both rules]({d.link(png)})", "")


def hier_budget_section(d, paper, models):
    """Issue 16: the hierarchy at the default selection (gf-hier --rms-target R), NAME/hier/budget-rmsR.json."""
    rows = []
    for m in models:
        folder = os.path.join(paper, m, "hier")
        if not os.path.isdir(folder):
            continue
        for name in sorted(os.listdir(folder)):
            if not (name.startswith("budget-rms") and name.endswith(".json")):
                continue
            j = read_json(os.path.join(folder, name))
            R = name[len("budget-rms"):-len(".json")]
            for lev in (j.get("hierarchy") or {}).get("levels", []):
                rows.append([m, R, lev.get("level"), lev.get("columns"), f(num(lev.get("compression")), unit="x"),
                             f(num(lev.get("rms_error"))), f(num(lev.get("max_error"))), lev.get("kept_blocks")])
    if rows:
        d.add("Hierarchical GFs at the default selection (`gf-hier --rms-target R`: the budget on every level, level 0 "
              f"included). The paper's Dragon 3 at level 0: about {P.DRAGON_HIER['compression']:g}x at "
              f"{100 * P.DRAGON_HIER['rms']:g}% RMS error ({P.DRAGON_HIER['columns']} columns).", "",
              table(["model", "R", "constraint level", "columns", "compression", "RMS error", "MAX error", "kept blocks"],
                    rows), "")


def large_section(d, paper, out, models):
    """Models beyond dense memory (issue 17, `make -f Makefile.models dragon4`): sizes, the H-matrix BEM's
    figures and times, compression with errors sampled on solved columns, runtime, and the poke."""
    d.add("## Models beyond dense memory: the dragon at L = 4", "")
    built = [m for m in models if os.path.exists(os.path.join(out, f"{m}.precompute.json"))]
    if not built:
        d.add(f"Not built: {', '.join(models) or 'no scan'} (`make -f Makefile.models dragon4`, hours; it is not part of "
              "`make paper`).", "")
        return
    d.add("Built by `make -f Makefile.models dragon4` (not part of `make paper`: hours): the hierarchical-matrix BEM "
          "(`gf-precompute --solver hmatrix`) and the streamed compression of every level and of the finest model from one "
          "factorisation (`--hierarchy --finest-output`), the paper's rule at ε. No dense GFs exist, so the errors are "
          "measured exactly on columns drawn at random as they are solved (`--sample-errors`, the estimate of "
          "`gf-stats --sample`, with its 95% interval).", "")
    rows, comp, runtime = [], [], []
    for m in built:
        t = read_json(os.path.join(out, f"{m}.precompute.json")) or {}
        mesh = read_json(os.path.join(paper, m, "mesh.json")) or {}
        st = read_json(os.path.join(paper, m, "stats.json")) or {}
        hier = read_json(os.path.join(paper, m, "hier.json")) or {}
        tim = read_json(os.path.join(paper, m, "timing-sparse.json")) or {}
        n = num(t.get("vertices"))
        dense = num(t.get("hmatrix_dense_entries"))
        phases = [num(t.get(k)) or 0 for k in ("assembly_seconds", "factor_seconds", "solve_seconds",
                                               "compression_seconds", "error_estimate_seconds")]
        stored = num(t.get("hmatrix_assembled_entries"))
        factor = num(t.get("hmatrix_factor_entries"))
        solved = num(t.get("solved_columns"))
        rows.append([m, t.get("vertices"), t.get("free"), t.get("gf_columns"),
                     f(72 * n * n / 1e9, unit=" GB") if n else "n/a",
                     f(num(mesh.get("dense_free_free_float32_bytes")) / 1e9 if mesh.get("dense_free_free_float32_bytes")
                       else None, unit=" GB"),
                     f"{f(100 * stored / dense)}% ({f(8 * stored / 1e9, unit=' GB')})" if stored and dense else "n/a",
                     f"{f(100 * factor / dense)}% ({f(8 * factor / 1e9, unit=' GB')})" if factor and dense else "n/a",
                     " / ".join(seconds(x) for x in phases[:4]) + f"; estimate {seconds(phases[4])}",
                     seconds(sum(phases)),
                     f"{f(num(t.get('peak_resident_bytes')) / 1e9 if t.get('peak_resident_bytes') else None, unit=' GB')} / "
                     f"{f(num(t.get('predicted_bytes')) / 1e9 if t.get('predicted_bytes') else None, unit=' GB')}",
                     t_us(1e6 * phases[2] / solved) if solved else "n/a", f(t.get("max_residual"))])
        levels = (hier.get("hierarchy") or {}).get("levels") or []
        comp.append([m, st.get("epsilon"), f"{st.get('kept_blocks')} / {st.get('dense_blocks')}",
                     f(st.get("compression"), unit="x"),
                     f(num(st.get("file_bytes")) / 1e6 if st.get("file_bytes") else None, unit=" MB"),
                     f"{f(t.get('sampled_rms_error'))} [{f(t.get('sampled_rms_ci95_low'))}, {f(t.get('sampled_rms_ci95_high'))}]",
                     f(t.get("sampled_max_error_lower_bound")),
                     f"{t.get('sampled_columns')} of {t.get('sampled_population')}",
                     ", ".join(f"{lv.get('level')}: {f(lv.get('compression'), unit='x')}" for lv in levels) or "n/a",
                     f(num(hier.get("file_bytes")) / 1e6 if hier.get("file_bytes") else None, unit=" MB")])
        runtime.append([m, tim.get("unavailable") and f"n/a ({tim['unavailable']})" or t_us(tim.get("point_full_us")),
                        t_us(tim.get("column_sum_us")), tim.get("patch_size"), t_us(tim.get("patch_full_us")),
                        t_us(tim.get("capacitance_update_us")), t_us(tim.get("capacitance_factor_us"))])
    d.add(table(["model", "vertices n", "free", "GF columns", "dense system (72 n²)", "dense free-free GFs (float32)",
                 "H-matrix system stored", "H-LU factors", "assembly / H-LU / solve / compression", "precompute in all",
                 "peak resident / planned", "solve per right-hand side", "largest sampled residual"], rows), "",
          "Times are gf-precompute's (`NAME.precompute.json`): assembly is the row sweep, the H-matrix's entries (ACA+) "
          "and every batch's right-hand sides; the solve covers every level's columns (the hierarchy's coarse levels add "
          "about a third); estimate: the discretisation-error estimate's coarse solves. Peak resident: the process's "
          "getrusage peak; planned: the memory plan made before the run, without the H-matrix (unknown until assembled) "
          "and the kept blocks.", "")
    d.add(table(["model", "ε", "kept / dense free-free blocks", "compression", "sparse file",
                 "RMS error (sampled, 95% interval)", "MAX error (at least)", "columns sampled",
                 "hierarchy: compression by level", "hierarchy file"], comp), "")
    d.add(table(["model", "point contact, full update", "one GF column summed", "patch s", "patch, full update",
                 "capacitance update", "capacitance factorisation"], runtime), "",
          "From `gf-simulate --timing-json` on the finest model, as Table II's wavelet columns.", "")
    for m in built:
        poke_picture(d, paper, m)
        view = os.path.join(paper, m, "view.txt")
        if os.path.exists(view):
            with open(view, encoding="utf-8") as fh:
                lines = [x.strip() for x in fh if x.strip()]
            last = lines[-1] if lines else "no output"
            png = os.path.join(paper, m, "view.png")
            if os.path.exists(png) and not last.startswith("SKIP"):
                d.add(f"![{m} poked in gf-view]({d.link(png)})", "",
                      f"*{m} in gf-view (headless chromium, `scripts/view_poke.sh`): a mouse drag and a press in force mode; "
                      f"the force the page shows against gf-simulate --stream's for the same command: {last}* "
                      f"([checks]({d.link(view)}))", "")
            else:
                d.add(f"*{m} in gf-view: {last}*", "")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--paper", required=True)
    ap.add_argument("--models", required=True)
    ap.add_argument("--figures", default="")
    ap.add_argument("--scans", default="")
    ap.add_argument("--missing-scans", default="")
    ap.add_argument("--out", default="", help="the models' folder (default: the paper folder's parent)")
    ap.add_argument("--fig12", default="", help="MODEL:FRAMES ... drawn at levels of detail")
    ap.add_argument("--fig12-levels", default="")
    ap.add_argument("--large", default="", help="models beyond dense memory (make dragon4), shown when built")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    paper = a.paper
    models = a.models.split()
    figures = set(a.figures.split())
    machine = read_json(os.path.join(paper, "machine.json"))
    settings = machine.get("settings", {})
    t1 = read_csv(os.path.join(paper, "table1.csv"))
    t2 = read_csv(os.path.join(paper, "table2.csv"))
    t3 = read_csv(os.path.join(paper, "table3.csv"))
    stats = {m: read_json(os.path.join(paper, m, "stats.json")) for m in models}
    sweeps = {m: read_csv(os.path.join(paper, m, "sweep.csv")) for m in models}
    if not t1 or not t2:
        fail(f"{paper}: table1.csv or table2.csv is empty")
    d = Doc(paper, a.output)

    d.add("# Results: the paper's tables and figures, reproduced",
          "",
          "Generated by `scripts/paper/results.py` from the files that `make -f Makefile.models paper` wrote in "
          f"`{paper}`; do not edit by hand (the next `make paper` overwrites it). The paper's numbers are those restated "
          "in algorithms.md §11 (James & Pai, ACM TOG 22(1), 2003); every other number comes from the run's files. "
          "Plots are PNG with an SVG and the CSV beside each; generated files are not committed, so the links work "
          "in a checkout where the run was made.",
          "")

    # ---- machine
    d.add("## Machine", "",
          table(["", "ours", "paper"], [
              ["processors (nproc)", machine.get("nproc"), "1 (Rabbit 4: 8)"],
              ["CPU", machine.get("cpu"), "Pentium III 450 MHz"],
              ["memory", f"{machine.get('memory_gb')} GB", "256 MB"],
              ["system", machine.get("os"), "Windows 98, Sun JDK 1.2.2 (about 51 MFlop/s)"],
              ["software", f"{machine.get('gf_version')}; C++20, OpenBLAS/LAPACK; {machine.get('gnuplot')}; "
                           f"{machine.get('povray')}", "Java"],
          ]), "",
          "Timings were taken with the timed steps (gf-precompute, gf-simulate --timing-json, bench_wavelets) holding the "
          "run's lock alone, so no other job of the same make ran beside them; other programs on the machine could.", "")

    # ---- models
    rows = []
    for m in models:
        s = settings.get(m, {})
        rows.append([m, f"`{s.get('src')}`", s.get("fit") or "-", s.get("levels"), f"`{s.get('fix')}`", s.get("method"),
                     s.get("scheme"), s.get("epsilon")])
    d.add("## Models", "", table(["model", "source", "fit (gf-subdivide --fit)", "L", "support (--fix)", "GFs", "wavelets",
                                   "ε"], rows), "")
    d.add("icosahedron2, icosahedron and icosahedron4 are the project's procedural Loop sphere at L = 2, 3, 4: they have "
          "the paper's rabbit vertex counts (162, 642, 2562), so they stand beside Rabbit 2, 3, 4 below; they are not the "
          "rabbit (a sphere's GFs are smoother, its support another).")
    if a.missing_scans.split():
        d.add("", f"Not built: {', '.join(a.missing_scans.split())} (no scan in `{a.scans}`, or left out with SCAN_MODELS).")
    d.add("")

    # ---- Table I
    rows = []
    for r in t1:
        rows.append([r["model"], r["faces"], r["vertices"], r["free"], r["free_per_level"].replace(" ", ", "),
                     f(r["dense_free_free_mb"]), r["tetra_estimate"],
                     r["paper_model"] or "-", r["paper_faces"], r["paper_vertices"], r["paper_free"],
                     (r["paper_per_level"] or "").replace(" ", ", ") or "n/a", r["paper_dense_mb"], r["paper_tetra"]])
    d.add("## Table I: model sizes", "",
          table(["model", "faces", "vertices n", "free domain", "new free per level", "dense MB", "tetra (est.)",
                 "paper", "faces", "n", "free", "per level", "MB", "tetra"], rows), "",
          "Dense MB: the free-free GF block Ξ_ΛpΛp in float32 (free² × 36 bytes), as in the paper. Tetra (est.): the "
          "paper's footnote-6 estimate, the model's volume over a regular tetrahedron with the mean face area "
          "(0.4136 a^(3/2)), from our fitted surface. Per level: the free vertices new at each level (level 0 first).", "")

    # ---- Table II
    rows = []
    for r in t2:
        rows.append([r["model"], r["free"], r["gf_columns"], r["method"], seconds(r["precompute_s"]),
                     f"{f(r['assembly_s'])} / {f(r['factor_s'])} / {f(r['solve_s'])}",
                     t_us(r["point_force_us_dense"]), t_us(r["point_full_us_dense"]),
                     t_us(r["point_full_us_sparse"]), t_us(r["reference_frame_us"]),
                     r["paper_model"] or "-", r["paper_precompute"], f(r["paper_sim_ms"], unit=" ms")])
    d.add("## Table II: precomputation and point-contact solve times", "",
          table(["model", "free", "GF columns", "method", "precompute", "assembly / LU / solve (s)",
                 "point contact, force (dense)", "point contact, full update (dense)", "full update (wavelet, ε)",
                 "direct solve of one frame", "paper", "paper precompute", "paper Sim"], rows), "",
          "Precompute: gf-precompute's own timings (the free vertices' columns and the body force, one LU). "
          "Point contact: `gf-simulate --timing-json`, medians: one vertex pushed by a probe, the force only and the force "
          "plus every vertex's displacement (the paper's Sim is the point-contact response of the free boundary). Direct "
          "solve: one frame by re-assembling and factoring the switched BEM system (`--reference`), what the CMA saves. "
          "n/a: the gf-simulate that ran has no `--timing-json`, or the step was not run for the model.", "")
    rows = [[r["model"], r["patch_size"], t_us(r["patch_full_us_dense"]), t_us(r["patch_full_us_sparse"]),
             t_us(r["capacitance_update_us_dense"]), t_us(r["capacitance_update_us_sparse"]),
             t_us(r["capacitance_factor_us_dense"])] for r in t2]
    d.add("Beyond the paper's table, from the same files: a patch of s free vertices held and moved each frame (solve and "
          "every displacement), one vertex added to or removed from s constraints (the capacitance update, §5.4), and "
          "factoring the patch's capacitance matrix from scratch.", "",
          table(["model", "patch s", "patch, full update (dense)", "patch, full update (wavelet)",
                 "capacitance update (dense)", "capacitance update (wavelet)", "capacitance factorisation (dense)"], rows), "")
    if all(num(r["point_force_us_dense"]) is None for r in t2):
        d.add("**The runtime columns are n/a:** the gf-simulate of this run had no `--timing-json`; a `make paper` with a "
              "gf-simulate that has it fills them in (the timing files depend on the gf-simulate binary).", "")

    # ---- Table III
    d.add("## Table III: selective block extraction by levels", "")
    if t3 and t3[0].get("levels") not in (None, "", "n/a"):
        rows = [[r["levels"], r["scheme"], t_us(r["cold_us_per_block"]), t_us(r["sweep_us_per_block"]),
                 t_us(r["full_inverse_us_per_block"]), t_us(r["dense_block_read_us"]),
                 t_us(r["paper_us_per_block"])] for r in t3]
        d.add(table(["levels", "wavelets", "one block, cold", "one block, shared memo (column sweep)",
                     "full inverse, per block", "dense block read", "paper (Linear)"], rows), "",
              "From `bench_wavelets` (selective/…): one 3x3 block of W⁻¹x at one vertex of the icosahedron sphere at L = 2, 3, 4, "
              "cold (the memo forgotten before each query: the paper's pessimistic case) and sweeping a whole column in "
              "random order with a shared memo; baselines: the full inverse transform per block and reading one block of "
              "a dense matrix.", "")
    else:
        why = (t3[0].get("paper_us_per_block") if t3 else None) or "no benchmark output"
        d.add(f"**Not measured: {why}.** Build the benchmarks (`cmake --build BUILD --target bench`) and run `make paper` "
              f"again; the paper's figures are {', '.join(f'{v:g} µs ({k} levels)' for k, v in sorted(P.TABLE3.items()))}.", "")

    # ---- compression summary
    rows = []
    for m in models:
        s = stats[m]
        fr = s.get("fixed_rows") or {}
        rows.append([m, s.get("scheme"), s.get("epsilon"), f"{s.get('kept_blocks')} / {s.get('dense_blocks')}",
                     f(s.get("compression"), unit="x"), f(s.get("rms_error")), f(s.get("max_error")), f(fr.get("rms_error")),
                     f(num(s.get("file_bytes")) / 1e6 if num(s.get("file_bytes")) else None, unit=" MB"),
                     f(num(s.get("against_bytes")) / 1e6 if num(s.get("against_bytes")) else None, unit=" MB")])
    d.add("## Compression at the run's ε (the simulated models)", "",
          table(["model", "wavelets", "ε", "kept / dense free-free blocks", "compression", "RMS error", "MAX error",
                 "fixed rows RMS", "sparse file", "dense GF file"], rows), "")
    rows = []
    for m in ("rabbit4", "icosahedron4"):
        if m in sweeps:
            for eps, pc in sorted(P.FIG14_RABBIT4.items()):
                r = sweep_row(sweeps[m], "lifted-linear", eps)
                rows.append([m, eps, f(r["compression"], unit="x") if r else "n/a", f(r["rms_error"]) if r else "n/a",
                             f"{pc:g}x"])
    if rows:
        d.add("Lifted Linear at the paper's three thresholds (Fig. 13; the paper gives compression only):", "",
              table(["model", "ε", "compression", "RMS error", "paper Rabbit 4"], rows), "")
    for m in ("rabbit2", "icosahedron2"):
        if m in sweeps:
            r = sweep_row(sweeps[m], "lifted-linear", 0.1)
            if r:
                k, n = int(r["kept_blocks"]), int(r["dense_blocks"])
                d.add(f"{m} at ε = 0.1 (lifted Linear): {k} of {n} free-free blocks kept ({100 * k / n:.1f}%); the paper's "
                      f"Rabbit 2: {P.RABBIT2_EPS010['kept']} of {P.RABBIT2_EPS010['dense']} "
                      f"({100 * P.RABBIT2_EPS010['kept'] / P.RABBIT2_EPS010['dense']:.1f}%).", "")

    # ---- Fig. 14-15
    d.add("## Fig. 14-15: error against compression and against ε, every scheme", "",
          "`gf-stats --sweep` on each model's dense GFs: the free-free block thresholded at every ε with every scheme "
          "(lifted schemes dark, unlifted light, as in the paper). The paper shows Rabbit 4 (L = 4) only, without "
          "numbers in the text; rabbit4 (or icosahedron4 without the scans) is the one to compare.", "")
    for m in models:
        d.figure(f"fig14-{m}", f"Fig. 14, {m}: RMS and MAX error against compression")
        d.figure(f"fig15-{m}", f"Fig. 15, {m}: RMS and MAX error against ε")

    # ---- Fig. 16
    d.add("## Fig. 16: inter-level ratio of speedup factors", "")
    fams = sorted(x[len("fig16-"):] for x in figures if x.startswith("fig16-"))
    if not fams:
        d.add("Not drawn: no family with two adjacent levels among the models.", "")
    for fam in fams:
        rows_ = read_csv(os.path.join(paper, f"fig16-{fam}.csv")) or []
        if rows_:
            cols = [c for c in rows_[0].keys() if c != "rms_error"]
            pick = [r for r in rows_ if num(r["rms_error"]) in (0.01, 0.02, 0.05, 0.1)]
            d.add(table(["RMS error"] + [f"speedup ratio {c}" for c in cols],
                        [[r["rms_error"]] + [f(r[c]) for c in cols] for r in pick]), "")
        d.figure(f"fig16-{fam}", f"Fig. 16, {fam}: speedup(4m)/speedup(m) at equal RMS error (lifted Linear)")
    d.add("Speedup(m) = m²/nnz (eq. 72); the ratio of adjacent levels at equal RMS error (eq. 73), interpolated along "
          "each level's ε sweep. The paper plots it without numbers in the text: a ratio of 4 means nnz grows linearly "
          "with m, less than 4 an m log^α m growth, and it observes little gain in the ratio once the RMS error passes "
          "a few percent.", "")

    # ---- Fig. 17
    d.add("## Fig. 17: fast summation time per GF against kept blocks", "")
    f17 = sorted(x[len("fig17-"):] for x in figures if x.startswith("fig17-"))
    if not f17:
        d.add("Not drawn: FIG17_MODELS is empty.", "")
    for m in f17:
        rows_ = read_csv(os.path.join(paper, f"fig17-{m}.csv")) or []
        t2m = next((r for r in t2 if r["model"] == m), {})
        d.add(table(["ε", "kept blocks per column", "free-free compression", "fast summation per column",
                     "inverse transform (once per full evaluation)"],
                    [[r["epsilon"], f(r["kept_blocks_per_column"], 4), f(r["free_free_compression"], unit="x"),
                      t_us(r["fast_summation_us_per_column"]), t_us(r["inverse_transform_us"])]
                     for r in rows_]), "",
              f"Dense column: {f(t2m.get('column_sum_us_dense'), unit=' µs')} per GF column ({t2m.get('free')} free "
              f"vertices); paper (Rabbit 3, {P.FIG17['domain']}-vertex domain): {P.FIG17['dense_ms']} ms dense, "
              f"{P.FIG17['inverse_fwt_ms']} ms for the lifted Linear inverse transform, fast summation proportional to the "
              "kept blocks.", "")
        d.figure(f"fig17-{m}", f"Fig. 17, {m}: fast summation time per GF column against kept blocks")

    # ---- Fig. 18-21
    d.add("## Fig. 18-21: hierarchical GFs", "")
    hier = sorted(x[len("fig18-"):] for x in figures if x.startswith("fig18-"))
    if not hier:
        d.add("**Not yet:** gf-hier (issue 6) is not in this build, so Makefile.models' hierarchical hook (HIER, "
              "GF_HIER) was off. With gf-hier built, `make paper` adds fig18/fig19 per model in HIER_MODELS "
              f"(the paper: Rabbit 4, Fig. 18-19; Dragon 3 at level 0, {P.DRAGON_HIER['columns']} columns, about "
              f"{P.DRAGON_HIER['compression']:g}x at {100 * P.DRAGON_HIER['rms']:g}% RMS error, Fig. 20-21).", "")
    for m in hier:
        rows_ = read_csv(os.path.join(paper, f"fig18-{m}.csv")) or []
        if m == "rabbit2":
            lv = {r["level"]: r for r in rows_ if r["scheme"] == "lifted-linear" and num(r["epsilon"]) == 0.1}
            if lv:
                top = max(int(k) for k in lv)
                d.add(f"rabbit2 at ε = 0.1 (lifted Linear), kept free-free blocks by constraint level: "
                      + ", ".join(f"level {k}: {lv[k]['kept_blocks']}" for k in sorted(lv, key=int))
                      + f"; the paper's Rabbit 2: {P.RABBIT2_EPS010['kept']} (level {top}), "
                      f"{P.RABBIT2_EPS010['hier'][0]} (level {top - 1}), {P.RABBIT2_EPS010['hier'][1]} (level {top - 2}).", "")
        if m.startswith("dragon"):
            pts = sorted((num(r["rms_error"]), num(r["compression"])) for r in rows_
                         if r["level"] == "0" and num(r["rms_error"]) and num(r["compression"]))
            near = min(pts, key=lambda p: abs(p[0] - P.DRAGON_HIER["rms"])) if pts else None
            if near:
                d.add(f"{m}, constraint level 0: compression {near[1]:.3g}x at {100 * near[0]:.2g}% RMS error (the nearest "
                      f"threshold run); the paper: about {P.DRAGON_HIER['compression']:g}x at "
                      f"{100 * P.DRAGON_HIER['rms']:g}% ({P.DRAGON_HIER['columns']} level-0 columns).", "")
        what = "Fig. 20-21" if m.startswith("dragon") else "Fig. 18-19"
        d.figure(f"fig18-{m}", f"{what}, {m}: hierarchical wavelet GF error against compression per constraint level")
        d.figure(f"fig19-{m}", f"{what}, {m}: hierarchical wavelet GF error against ε per constraint level")

    hier_budget_section(d, paper, models)

    # ---- issue 16: selections, contact patches
    selections_section(d, paper, models)
    patches_section(d, paper, models, stats)

    # ---- pictures
    d.add("## Fig. 13 / 22: deformed models", "",
          "A rigid sphere pressed into each model (`gf-simulate --scenario`, frictionless contact by an active set, the "
          "wavelet GFs at the run's ε), rendered by POV-Ray from the OBJ frames: left undeformed, right the deepest "
          "frame coloured by displacement magnitude (viridis, zero dark), the probe translucent.", "")
    for m in models:
        poke_picture(d, paper, m)

    # ---- Fig. 12: level of detail
    fig12 = [w.split(":") for w in a.fig12.split()]
    levels12 = a.fig12_levels.split()
    if fig12 and levels12:
        d.add("## Fig. 12: level of detail", "",
              "The same poke on the sparse GFs, drawn from the displacements of constraint level l only (a partial "
              "inverse transform of the wavelet GFs, paper §9.1), refined to the finest mesh by Loop subdivision plus "
              "the rest shape's detail (displacement mapping, §9.2; `gf-simulate --detail-level`). The difference is "
              "against the full solution's frame, relative to its largest displacement.", "")
        rows = []
        for m, frames in fig12:
            full = os.path.join(paper, m, "poke_obj", f"frame_{int(frames):06d}.obj")
            surface = os.path.join(a.out or os.path.dirname(paper.rstrip("/")), f"{m}.surface.obj")
            if not (os.path.exists(full) and os.path.exists(surface)):
                continue
            V, _ = read_obj(surface)
            X, _ = read_obj(full)
            umax = max(sum((x[k] - v[k]) ** 2 for k in range(3)) ** 0.5 for x, v in zip(X, V))
            for l in levels12:
                obj = os.path.join(paper, m, f"detail-l{l}_obj", f"frame_{int(frames):06d}.obj")
                png = os.path.join(paper, m, f"detail-l{l}.png")
                if not (os.path.exists(obj) and os.path.exists(png)):
                    continue
                Y, _ = read_obj(obj)
                diff = [sum((y[k] - x[k]) ** 2 for k in range(3)) ** 0.5 for x, y in zip(X, Y)]
                rms = (sum(e * e for e in diff) / len(diff)) ** 0.5
                rows.append([m, l, f(max(diff) / umax), f(rms / umax)])
                d.add(f"![{m} at level of detail {l}]({d.link(png)})", "",
                      f"*{m}, drawn from level {l}: max difference {f(max(diff) / umax)}, RMS {f(rms / umax)} of the largest "
                      f"displacement* ([frames]({d.link(os.path.join(paper, m, f'detail-l{l}.frames.h5'))}))", "")
        if rows:
            d.add(table(["model", "level", "max difference", "RMS difference"], rows), "")

    # ---- issue 17: models beyond dense memory
    if a.large.split():
        large_section(d, paper, a.out or os.path.dirname(paper.rstrip("/")), a.large.split())

    # ---- missing measurements
    notes = machine.get("notes") or []
    if notes:
        d.add("## Measurements that are missing", "",
              "Shown as n/a above; each file records why (under the paper folder):", "")
        d.add(*[f"- `{n['file']}`: {n['reason']}" for n in notes])
        d.add("")

    # ---- differences
    diffs = [
        "**Hardware and language.** The paper timed Java 1.2 on a 450 MHz Pentium III (about 51 MFlop/s); we time "
        f"C++ with OpenBLAS on {machine.get('nproc')} cores of a {machine.get('cpu')}. Times are comparable only as "
        "ratios within one machine (fast against dense summation, CMA against a direct solve).",
        "**Precomputation.** Both use a BEM, but ours is one LAPACK LU and one multi-right-hand-side solve of the whole "
        "system in memory; the paper's BEM took hours (Rabbit 4 on 8 processors).",
    ]
    r2 = {r["model"]: r for r in t1}
    for m in ("rabbit2", "rabbit3", "rabbit4", "dragon3"):
        r = r2.get(m)
        if r and r["paper_free"]:
            diffs.append(
                f"**{m} sizes.** Faces and vertices match the paper ({r['faces']}, {r['vertices']}) by construction (the same "
                f"base size and levels); the free domain is {r['free']} against the paper's {r['paper_free']}, because our "
                f"support (`{settings.get(m, {}).get('fix')}`) and our fit of the scan (CGAL edge collapse to the base mesh, "
                "control points fitted to the scan, normal projection, folds relaxed along the scan; docs/fit.md) are not "
                "the paper's, whose support and fitting the text describes only in pictures.")
    diffs += [
        "**Compression and errors.** The threshold is the paper's (eq. 31-33, level-dependent, per column and domain) and "
        "the errors are eq. 70-71 on the free-free block; differences in compression at a given ε come from the different "
        "meshes and supports (a larger support makes the free-free GFs smoother), and for the spheres from the shape.",
        "**Fig. 16** needs three levels of one model: our sphere family always, the rabbit with the scans.",
        "**Pictures.** The paper renders hierarchical and thresholded GF responses in its own viewer; ours are POV-Ray "
        "renderings of gf-simulate frames (contact with a sphere probe), not the same load.",
    ]
    d.add("## What differs, and why", "")
    d.add(*["- " + x for x in diffs])
    d.add("")
    write_text_atomic(a.output, "\n".join(d.lines))


if __name__ == "__main__":
    main()
