#!/usr/bin/env python3
"""Checks that the library's dependencies run one way (docs/architecture.md).

Each source folder belongs to a component (lib/CMakeLists.txt); a file may include only headers
of its own component and of the components below it:

    runtime  <-  mesh, bem, fem, studies, view  <-  precompute  <-  cluster (GF_MPI)  <-  tools
    runtime  <-  capi (the C API: lib/gf/gf.h, lib/capi/; nothing above the runtime)

Inside the runtime the folders are layered too, each including only its own and lower ones:

    core  <-  mesh (its runtime part)  <-  wavelets  <-  formats  <-  models  <-  runtime

The runtime also may not include CGAL, TetGen or CHOLMOD headers. Prints one line per wrong
include (path:line: what and why) and exits 1, or prints a count and exits 0.
Usage: check_layering.py [REPOSITORY_ROOT]
"""
import os
import re
import subprocess
import sys

# Files of lib/mesh that the runtime component compiles (lib/CMakeLists.txt: mesh_runtime), and
# the headers of the mesh data the runtime's files hold (the mesh file records a fit report).
MESH_RUNTIME = {"support", "loop_subdivide", "closed_manifold", "multires_mesh", "polygon_soup", "fit_report"}
ALLOWED = {
    "runtime": {"runtime"},
    "mesh": {"runtime", "mesh"},
    "bem": {"runtime", "mesh", "bem"},
    "fem": {"runtime", "mesh", "fem"},
    "studies": {"runtime", "studies"},
    "capi": {"runtime", "capi"},
    "precompute": {"runtime", "mesh", "bem", "fem", "precompute"},
    "cluster": {"runtime", "mesh", "bem", "fem", "precompute", "cluster"},
    "view": {"runtime", "view"},
}
RUNTIME_LAYERS = ["core", "mesh", "wavelets", "formats", "models", "runtime"]
HEAVY = re.compile(r"#include\s*[<\"](CGAL/|tetgen\.h|cholmod)")
INCLUDE = re.compile(r"#include\s*[<\"]((?:gf|formats)/[^>\"]+)[>\"]")


def component_of(path):
    """The component a file of the library belongs to, or None outside the library."""
    parts = path.split("/")
    if parts[0] == "formats":
        return "runtime"
    if parts[0] != "lib":
        return None
    if path == "lib/gf/gf.h":
        return "capi"
    rest = parts[2:] if len(parts) > 2 and parts[1] == "gf" else parts[1:]
    if len(rest) < 2:
        return None
    folder, stem = rest[0], os.path.splitext(rest[-1])[0]
    if folder in ("core", "wavelets", "models", "runtime"):
        return "runtime"
    if folder == "mesh":
        return "runtime" if stem in MESH_RUNTIME else "mesh"
    return folder if folder in ALLOWED else None


def folder_of(path):
    """The folder a library file lives in: lib/gf/X/... and lib/X/... give X; formats/... gives formats."""
    parts = path.split("/")
    if parts[0] == "formats":
        return "formats"
    rest = parts[2:] if len(parts) > 2 and parts[1] == "gf" else parts[1:]
    return rest[0] if len(rest) >= 2 else None


def header_component(include):
    parts = include.split("/")
    if parts[0] == "formats":
        return "runtime"
    if include == "gf/gf.h":
        return "capi"
    return component_of("lib/gf/" + "/".join(parts[1:])) if len(parts) >= 3 else "runtime"


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    files = subprocess.check_output(["git", "ls-files", "--cached", "--others", "--exclude-standard", "lib", "formats"],
                                    cwd=root, text=True).split()
    problems, checked = [], 0
    for path in files:
        if not path.endswith((".h", ".cpp")):
            continue
        mine = component_of(path)
        if mine is None:
            continue
        with open(os.path.join(root, path), encoding="utf-8") as f:
            for number, line in enumerate(f, 1):
                if mine == "runtime" and HEAVY.search(line):
                    problems.append(f"{path}:{number}: the runtime includes {line.strip()}")
                m = INCLUDE.search(line)
                if not m:
                    continue
                checked += 1
                theirs = header_component(m.group(1))
                if theirs not in ALLOWED[mine]:
                    problems.append(f"{path}:{number}: {mine} includes {m.group(1)} of {theirs}")
                elif mine == "runtime" == theirs:
                    header = m.group(1)
                    here = folder_of(path)
                    there = "formats" if header.startswith("formats/") else header.split("/")[1]
                    if RUNTIME_LAYERS.index(there) > RUNTIME_LAYERS.index(here):
                        problems.append(f"{path}:{number}: {here} includes {header} of the higher layer {there}")
    for p in problems:
        print(p)
    if problems:
        return 1
    print(f"{checked} includes run one way")
    return 0


if __name__ == "__main__":
    sys.exit(main())
