"""Shared readers for the paper scripts (python3 standard library only).

Every reader takes a path the Makefile.models run wrote and fails with a message naming the file
and the problem (exit 1) instead of a traceback.
"""
import csv
import json
import math
import os
import sys


def fail(message):
    sys.stderr.write(f"{os.path.basename(sys.argv[0])}: {message}\n")
    sys.exit(1)


def read_obj(path):
    """Vertices (list of [x, y, z]) and triangles (list of [a, b, c], 0-based) of an OBJ file."""
    vertices, faces = [], []
    try:
        with open(path, encoding="utf-8") as f:
            for number, line in enumerate(f, 1):
                words = line.split()
                if not words or words[0].startswith("#"):
                    continue
                if words[0] == "v":
                    if len(words) < 4:
                        fail(f"{path}:{number}: a 'v' record needs 3 coordinates")
                    vertices.append([float(w) for w in words[1:4]])
                elif words[0] == "f":
                    idx = [int(w.split("/")[0]) for w in words[1:]]
                    if len(idx) != 3:
                        fail(f"{path}:{number}: not a triangle")
                    faces.append([i - 1 if i > 0 else len(vertices) + i for i in idx])
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    except ValueError as e:
        fail(f"{path}: {e}")
    if not vertices or not faces:
        fail(f"{path}: no vertices or no faces")
    return vertices, faces


def read_json(path, missing_ok=False):
    """A JSON file as a dict (None when missing_ok and the file does not exist)."""
    if missing_ok and not os.path.exists(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    except json.JSONDecodeError as e:
        fail(f"{path}: not JSON: {e}")


def read_csv(path, missing_ok=False):
    """A CSV file with a header as a list of dicts (None when missing_ok and absent)."""
    if missing_ok and not os.path.exists(path):
        return None
    try:
        with open(path, encoding="utf-8", newline="") as f:
            return list(csv.DictReader(f))
    except OSError as e:
        fail(f"{path}: {e.strerror}")


def write_text_atomic(path, text):
    """Writes text to path through a temporary file and a rename (never a partial file)."""
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    os.replace(tmp, path)


def write_csv_atomic(path, header, rows):
    import io
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["n/a" if v is None else v for v in r])
    write_text_atomic(path, buf.getvalue())


def num(x):
    """x as a float, or None for missing / null / 'n/a' / non-finite."""
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def add(a, b):
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def scale(a, s):
    return [a[0] * s, a[1] * s, a[2] * s]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def norm(a):
    return math.sqrt(dot(a, a))


def normalize(a):
    n = norm(a)
    return scale(a, 1.0 / n) if n > 0 else a


def vertex_normals(vertices, faces):
    """Area-weighted vertex normals (outward for gf's outward-oriented meshes)."""
    normals = [[0.0, 0.0, 0.0] for _ in vertices]
    for a, b, c in faces:
        n = cross(sub(vertices[b], vertices[a]), sub(vertices[c], vertices[a]))  # twice the area
        for i in (a, b, c):
            normals[i] = add(normals[i], n)
    return [normalize(n) for n in normals]


def bounding_box(vertices):
    lo = [min(v[k] for v in vertices) for k in range(3)]
    hi = [max(v[k] for v in vertices) for k in range(3)]
    return lo, hi
