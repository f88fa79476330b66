#!/usr/bin/env python3
"""Long run of `gf-simulate --stream` (issue 9): N random commands, valid and invalid, contact on
and off, through one pipe, on a small model built here with gf's tools. Checks that the process
survives, that every command gets exactly one well-formed reply (`ok ...`, or `error LINE: ...`
with the right line; `displacements`: `ok N` and N lines; blank and comment lines: none), and
samples the resident size (VmRSS, /proc) as the run goes: it must stay flat once the bounded
caches are warm.

Usage: scripts/long_stream_run.py BUILD_DIR [--commands 1000000] [--levels 2] [--model FILE]
                                  [--seed 1] [--cache-mb 16] [--json FIGURES.json]
Exit 0 when every reply is well-formed and the process exits 0; 1 otherwise. Figures on stdout.
"""
import argparse
import json
import os
import random
import re
import subprocess
import sys
import tempfile
import threading
import time


def build_model(bin_dir, work, levels, kind):
    ico = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "icosahedron.obj")
    mesh = os.path.join(work, "long.mesh.h5")
    greens = os.path.join(work, "long.greens.h5")
    wavelet = os.path.join(work, "long.wavelet.h5")
    sparse = os.path.join(work, "long.sparse.h5")
    steps = [[f"{bin_dir}/gf-subdivide", ico, "--levels", str(levels), "--fix", "lowest:0.2", "-q", "-o", mesh],
             [f"{bin_dir}/gf-precompute", mesh, "-q", "-o", greens]]
    if kind == "sparse":
        steps += [[f"{bin_dir}/gf-wavelet", greens, "-q", "-o", wavelet],
                  [f"{bin_dir}/gf-threshold", wavelet, "--epsilon", "0.05", "-q", "-o", sparse]]
    for s in steps:
        subprocess.run(s, check=True)
    return (sparse if kind == "sparse" else greens), mesh


def vertex_table(bin_dir, model, n_hint=100000):
    """Asks the simulator which vertices are free: `displacement V` answers for every vertex in the
    mesh, `displace V 0 0 0` is refused for fixed ones."""
    p = subprocess.run([f"{bin_dir}/gf-simulate", model, "--stream", "-q"], input="displacements\nquit\n",
                       capture_output=True, text=True, check=True)
    n = int(p.stdout.splitlines()[0].split()[1])
    cmds = "".join(f"displace {v} 0 0 0\nrelease {v}\n" for v in range(n)) + "quit\n"
    p = subprocess.run([f"{bin_dir}/gf-simulate", model, "--stream", "-q"], input=cmds, capture_output=True, text=True, check=True)
    replies = p.stdout.splitlines()
    free = [v for v in range(n) if replies[2 * v] == "ok"]
    fixed = [v for v in range(n) if replies[2 * v] != "ok"]
    return n, free, fixed


def number(rng):
    r = rng.random()
    if r < 0.7:
        return f"{rng.uniform(-0.05, 0.05):.6g}"
    if r < 0.9:
        return f"{rng.uniform(-2, 2):.17g}"
    return rng.choice(["0", "-0", "1e-300", "3", "-1e3", "+2", ".5", "1e2"])


def bad_number(rng):
    return rng.choice(["nan", "inf", "-inf", "1e400", "x", "1,5", "0x", "--1", "", "1e", "\u00e9"])


class Generator:
    def __init__(self, rng, n, free, fixed, contact, constrained):
        self.rng, self.n, self.free, self.fixed, self.contact = rng, n, free, fixed, contact
        self.constrained = constrained  # user-constrained vertices, shared by the phases

    def valid(self):
        r, rng = self.rng.random(), self.rng
        v = rng.choice(self.free)
        if r < 0.14:
            self.constrained.add(v)
            return f"displace {v} {number(rng)} {number(rng)} {number(rng)}", "ok"
        if r < 0.20:
            self.constrained.add(v)
            if rng.random() < 0.5:
                return f"normal {v} {number(rng)}", "ok"
            return f"normal {v} {number(rng)} {rng.uniform(-1, 1):.6g} {rng.uniform(-1, 1):.6g} 1", "ok"
        if r < 0.26:
            if self.constrained and rng.random() < 0.8:
                w = rng.choice(sorted(self.constrained))
                self.constrained.discard(w)
                return f"release {w}", "ok"
            kind = "ok" if v in self.constrained else "error"
            self.constrained.discard(v)
            return f"release {v}", kind
        if r < 0.33:
            return f"traction {v} {number(rng)} {number(rng)} {number(rng)}", "ok"
        if r < 0.36:
            return f"force {v} {number(rng)} {number(rng)} {number(rng)}", "ok"
        if r < 0.39:
            return f"gravity 0 0 {number(rng)}", "ok"
        if r < 0.41:
            return f"bodyforce {number(rng)} 0 {number(rng)}", "ok"
        if r < 0.47:
            if not self.contact:
                return "probe off", "ok"
            k = rng.random()
            if k < 0.4:
                return f"probe sphere {rng.uniform(-0.3, 0.3):.6g} {rng.uniform(-0.3, 0.3):.6g} {rng.uniform(0.9, 1.3):.6g} {rng.uniform(0.05, 0.5):.6g}", "ok"
            if k < 0.7:
                return f"probe plane 0 0 {rng.uniform(0.8, 1.0):.6g} {rng.uniform(-0.2, 0.2):.6g} 0 -1", "ok"
            if k < 0.9:
                return f"probe point {rng.uniform(-0.2, 0.2):.6g} {rng.uniform(-0.2, 0.2):.6g} {rng.uniform(0.85, 1.05):.6g}", "ok"
            return "probe off", "ok"
        if r < 0.70:
            return "solve", None  # ok, or refused (a singular set) with an error
        if r < 0.78:
            return f"displacement {rng.randrange(self.n)}", "ok"
        if r < 0.83:
            return f"tractionat {rng.randrange(self.n)}", "ok"
        if r < 0.88:
            return "contact", "ok"
        if r < 0.92:
            return "proxy", "ok"
        if r < 0.95:
            self.constrained.clear()
            return "clear", "ok"
        if r < 0.9505:
            return "displacements", "ok"
        if r < 0.96:
            return "help", "ok"
        if r < 0.98:
            return "# a comment " + number(rng), "none"
        return rng.choice(["", "   ", "\t"]), "none"

    def invalid(self):
        rng = self.rng
        v = rng.choice(self.free)
        choices = [
            lambda: f"displace {rng.choice(self.fixed)} 0 0 0.01",
            lambda: f"displace {self.n + rng.randrange(1000)} 0 0 0",
            lambda: f"displace {v} {bad_number(rng)} 0 0",
            lambda: f"displace {v} 0 0",
            lambda: f"traction -{rng.randrange(1, 10)} 0 0 0",
            lambda: f"traction {v} 0 0 0 0",
            lambda: f"normal {v}",
            lambda: f"normal {v} 0.1 0 0 0",
            lambda: f"probe sphere 0 0 1 {rng.choice(['0', '-1', 'nan'])}",
            lambda: f"probe cube 0 0 0",
            lambda: f"probe",
            lambda: rng.choice(["frobnicate", "SOLVE", "solve now", "quit please", "displacement", "tractionat x"]),
            lambda: "".join(chr(rng.randrange(33, 127)) for _ in range(rng.randrange(1, 40))),
            lambda: "displace " + "9" * rng.randrange(10, 40) + " 0 0 0",
            lambda: "x" * rng.randrange(1000, 20000),
            lambda: f"displacement {rng.choice(['-1', '1.5', '1e3', str(2**31), str(2**63)])}",
        ]
        line = rng.choice(choices)()
        if line.lstrip().startswith("#") or not line.strip():
            line = "bad" + line
        return line, "error"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--commands", type=int, default=1_000_000)
    ap.add_argument("--levels", type=int, default=2)
    ap.add_argument("--kind", choices=["dense", "sparse"], default="dense")
    ap.add_argument("--model")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cache-mb", type=float, default=16)
    ap.add_argument("--invalid", type=float, default=0.2, help="fraction of invalid commands")
    ap.add_argument("--json")
    ap.add_argument("--save-commands", help="also write the commands sent to this file")
    a = ap.parse_args()
    bin_dir = os.path.join(os.path.abspath(a.build), "bin")
    rng = random.Random(a.seed)
    with tempfile.TemporaryDirectory() as work:
        model = a.model or build_model(bin_dir, work, a.levels, a.kind)[0]
        n, free, fixed = vertex_table(bin_dir, model)
        # Alternate phases of contact on and off, 10 000 commands each.
        constrained = set()
        gens = [Generator(rng, n, free, fixed, True, constrained), Generator(rng, n, free, fixed, False, constrained)]
        proc = subprocess.Popen([f"{bin_dir}/gf-simulate", model, "--stream", "-q", "--cache-mb", str(a.cache_mb)],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=1 << 20)
        expected = []  # per sent line: (line number, kind, is displacements)
        sent = [0]
        problems = []
        rss = []  # (commands answered, VmRSS kB)
        hwm = [None]  # VmHWM kB, last sample
        answered = [0]
        solve_errors = {}
        counts = {"ok": 0, "error": 0, "solve_ok": 0, "solve_error": 0, "none": 0}
        lock = threading.Lock()
        done = threading.Event()

        def status(field):
            try:
                with open(f"/proc/{proc.pid}/status") as f:
                    for l in f:
                        if l.startswith(field):
                            return int(l.split()[1])
            except OSError:
                return None

        def monitor():
            while not done.wait(0.5):
                v, h = status("VmRSS:"), status("VmHWM:")
                if v is not None:
                    with lock:
                        rss.append((answered[0], v))
                        hwm[0] = h

        saved = open(a.save_commands, "w", encoding="utf-8", errors="surrogateescape") if a.save_commands else None

        def writer():
            try:
                for i in range(a.commands):
                    g = gens[(i // 10000) % 2]
                    line, kind = g.invalid() if rng.random() < a.invalid else g.valid()
                    with lock:
                        expected.append((i + 1, kind, line.split()[:1] == ["displacements"], line.split() == ["solve"], line))
                    proc.stdin.write((line + "\n").encode("utf-8", "surrogateescape"))
                    if saved:
                        saved.write(line + "\n")
                proc.stdin.write(b"quit\n")
                with lock:
                    expected.append((a.commands + 1, "ok", False, False, "quit"))
                proc.stdin.close()
            except BrokenPipeError:
                problems.append("gf-simulate closed its input early (crashed?)")

        t0 = time.time()
        threads = [threading.Thread(target=writer, daemon=True), threading.Thread(target=monitor, daemon=True)]
        for t in threads:
            t.start()
        idx = 0
        out = proc.stdout
        while True:
            with lock:
                have = idx < len(expected)
                item = expected[idx] if have else None
            if not have:
                if not threads[0].is_alive() and idx >= len(expected):
                    break
                time.sleep(0.001)
                continue
            number_, kind, is_disp, is_solve, sent_line = item
            idx += 1
            if kind == "none":
                counts["none"] += 1
                continue
            reply = out.readline().decode("utf-8", "replace")
            if not reply:
                problems.append(f"no reply to line {number_} (process ended)")
                break
            if not reply.endswith("\n"):
                problems.append(f"line {number_}: unterminated reply {reply!r}")
            if reply.startswith("error "):
                counts["error"] += 1
                if is_solve:
                    counts["solve_error"] += 1
                    key = re.sub(r"(?<![A-Za-z])[-+]?[0-9][0-9.e+-]*", "N", reply.split(": ", 1)[-1].strip())[:90]
                    solve_errors[key] = solve_errors.get(key, 0) + 1
                if not reply.startswith(f"error {number_}: ") or len(reply) < len(f"error {number_}: ") + 2:
                    problems.append(f"line {number_}: malformed error reply {reply!r}")
                if kind == "ok":
                    problems.append(f"line {number_}: a valid command was refused: {sent_line[:80]!r} -> {reply.strip()}")
            elif reply == "ok\n" or reply.startswith("ok "):
                counts["ok"] += 1
                if is_solve:
                    counts["solve_ok"] += 1
                if kind == "error":
                    problems.append(f"line {number_}: an invalid command was accepted: {sent_line[:80]!r} -> {reply.strip()}")
                if "nan" in reply or "inf" in reply and not reply.startswith("ok see"):
                    problems.append(f"line {number_}: non-finite number in {reply.strip()}")
                if is_disp:
                    for _ in range(int(reply.split()[1])):
                        out.readline()
            else:
                problems.append(f"line {number_}: reply is neither ok nor error: {reply!r}")
            with lock:
                answered[0] = number_
            if len(problems) > 20:
                break
        extra = out.read()
        if extra:
            problems.append(f"{len(extra)} bytes of output after the last expected reply")
        err = proc.stderr.read().decode("utf-8", "replace")
        rc = proc.wait()
        done.set()
        wall = time.time() - t0
        if rc != 0:
            problems.append(f"gf-simulate exited with {rc}: {err[-2000:]}")
        # Resident size after the first 1% of the commands (caches warm) and at the end.
        def rss_at(frac):
            target = frac * a.commands
            best = None
            for k, v in rss:
                if k >= target:
                    return v
                best = v
            return best
        fig = {
            "model": os.path.basename(model), "vertices": n, "free": len(free), "commands": a.commands,
            "replies_ok": counts["ok"], "replies_error": counts["error"], "no_reply_lines": counts["none"],
            "solves_ok": counts["solve_ok"], "solves_refused": counts["solve_error"],
            "wall_seconds": round(wall, 1), "rss_kb_first": rss[0][1] if rss else None,
            "rss_kb_at_1pct": rss_at(0.01), "rss_kb_at_10pct": rss_at(0.10), "rss_kb_at_50pct": rss_at(0.5),
            "rss_kb_end": rss[-1][1] if rss else None, "vmhwm_kb": hwm[0], "rss_samples": len(rss),
            "solve_refusals": solve_errors, "problems": problems[:20], "exit_code": rc,
        }
        print(json.dumps(fig, indent=1))
        if a.json:
            with open(a.json, "w") as f:
                json.dump(fig, f, indent=1)
        return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
