#!/usr/bin/env python3
"""The paper's deformation pictures (Fig. 13, Fig. 22): a rigid sphere pressed into a model.

  poke.py scenario SURFACE.obj --at +z -o poke.txt
      A gf-simulate scenario (formats/stream.md): frame 0 undeformed, then a rigid sphere of
      radius RADIUS x the bounding-box diagonal pressed along the inward normal of the free vertex
      farthest along the --at axis, to DEPTH x the diagonal in FRAMES steps.
  poke.py scene SURFACE.obj FRAME.obj poke.txt -o poke.pov
      A POV-Ray scene: the undeformed model (grey, left) and the deformed last frame (right,
      coloured by displacement magnitude, the probe sphere drawn translucent), for
      `povray +Ipoke.pov +Opoke.png`.

SURFACE.obj is the model's finest mesh in gf's vertex order (gf-subdivide --export-mesh); FRAME.obj
a frame of gf-simulate --obj-frames (same order). Standard library only.
"""
import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import (add, bounding_box, cross, dot, fail, norm, normalize, read_obj, scale, sub,  # noqa: E402
                    vertex_normals, write_text_atomic)

AXES = {"x": 0, "y": 1, "z": 2}


def parse_axis(spec):
    if len(spec) != 2 or spec[0] not in "+-" or spec[1] not in AXES:
        fail(f"--at '{spec}': give +x, -x, +y, -y, +z or -z")
    u = [0.0, 0.0, 0.0]
    u[AXES[spec[1]]] = 1.0 if spec[0] == "+" else -1.0
    return u


def diagonal(vertices):
    lo, hi = bounding_box(vertices)
    return norm(sub(hi, lo))


def g17(x):
    return repr(float(x))


def cmd_scenario(a):
    V, F = read_obj(a.surface)
    N = vertex_normals(V, F)
    u = parse_axis(a.at)
    if a.up:
        parse_axis(a.up)
    v = max(range(len(V)), key=lambda i: dot(V[i], u))
    p, n = V[v], N[v]
    d = diagonal(V)
    r = a.radius * d
    lines = [
        "# gf paper poke (scripts/paper/poke.py): a rigid sphere pressed into the model",
        f"# surface {os.path.basename(a.surface)}: {len(V)} vertices, bounding-box diagonal {d:.6g}",
        f"# vertex {v} at ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g}), outward normal ({n[0]:.4f}, {n[1]:.4f}, {n[2]:.4f}), "
        f"farthest along {a.at}",
        f"# sphere radius {r:.6g} ({a.radius} diag), depth up to {a.depth * d:.6g} ({a.depth} diag) in {a.frames} steps",
        f"# poke-vertex {v}",
        f"# poke-up {a.up or a.at}",
        "solve",
    ]
    for k in range(1, a.frames + 1):
        depth = a.depth * d * k / a.frames
        c = add(p, scale(n, r - depth))
        lines.append(f"probe sphere {g17(c[0])} {g17(c[1])} {g17(c[2])} {g17(r)}")
        lines.append("solve")
    write_text_atomic(a.output, "\n".join(lines) + "\n")


def parse_poke(path):
    vertex, up, sphere = None, None, None
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                w = line.split()
                if len(w) == 3 and w[:2] == ["#", "poke-vertex"]:
                    vertex = int(w[2])
                elif len(w) == 3 and w[:2] == ["#", "poke-up"]:
                    up = w[2]
                elif len(w) == 6 and w[:2] == ["probe", "sphere"]:
                    sphere = [float(x) for x in w[2:6]]
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    if vertex is None or up is None or sphere is None:
        fail(f"{path}: not a poke.py scenario (needs '# poke-vertex', '# poke-up' and a 'probe sphere' line)")
    return vertex, up, sphere


# viridis at five stops: perceptually uniform, readable in grey.
VIRIDIS = [(0.267, 0.005, 0.329), (0.229, 0.322, 0.546), (0.128, 0.567, 0.551), (0.369, 0.789, 0.383), (0.993, 0.906, 0.144)]


def colour(t):
    t = min(max(t, 0.0), 1.0) * (len(VIRIDIS) - 1)
    i = min(int(t), len(VIRIDIS) - 2)
    f = t - i
    return tuple(VIRIDIS[i][k] * (1 - f) + VIRIDIS[i + 1][k] * f for k in range(3))


def vec(p):
    return f"<{p[0]:.7g},{p[1]:.7g},{p[2]:.7g}>"


def mesh2(V, F, offset, colours=None, grey=(0.78, 0.78, 0.8)):
    N = vertex_normals(V, F)
    out = ["mesh2 {", f"  vertex_vectors {{ {len(V)},"]
    out.append(",\n".join("    " + vec(add(p, offset)) for p in V))
    out.append("  }")
    out.append(f"  normal_vectors {{ {len(N)},")
    out.append(",\n".join("    " + vec(n) for n in N))
    out.append("  }")
    if colours:
        out.append(f"  texture_list {{ {len(colours)},")
        out.append(",\n".join(f"    texture {{ pigment {{ rgb <{c[0]:.4f},{c[1]:.4f},{c[2]:.4f}> }} finish {{ Shiny }} }}"
                              for c in colours))
        out.append("  }")
        out.append(f"  face_indices {{ {len(F)},")
        out.append(",\n".join(f"    <{a},{b},{c}>,{a},{b},{c}" for a, b, c in F))
        out.append("  }")
    else:
        out.append(f"  face_indices {{ {len(F)},")
        out.append(",\n".join(f"    <{a},{b},{c}>" for a, b, c in F))
        out.append("  }")
        out.append(f"  texture {{ pigment {{ rgb <{grey[0]},{grey[1]},{grey[2]}> }} finish {{ Shiny }} }}")
    out.append("}")
    return "\n".join(out)


def cmd_scene(a):
    V, F = read_obj(a.surface)
    D, FD = read_obj(a.frame)
    if len(D) != len(V) or FD != F:
        fail(f"{a.frame}: not a frame of {a.surface} (different vertices or faces)")
    vertex, up_spec, sphere = parse_poke(a.poke)
    u = parse_axis(up_spec)
    disp = [norm(sub(D[i], V[i])) for i in range(len(V))]
    umax = max(disp)
    if umax <= 0:
        fail(f"{a.frame}: the frame is not deformed (every displacement is zero)")
    lo, hi = bounding_box(V + D)
    c = scale(add(lo, hi), 0.5)
    n = vertex_normals(V, F)[vertex]
    # See the dent in profile: a poke from above is seen across the model's thinnest horizontal axis,
    # a little from above; a poke from the side from beside it (perpendicular to the poke, turned a
    # little towards it, a little from above).
    h = sub(n, scale(u, dot(n, u)))
    if norm(h) < 0.3:
        others = [k for k in range(3) if abs(u[k]) == 0]
        k = min(others, key=lambda k: hi[k] - lo[k])
        h = [0.0, 0.0, 0.0]
        h[k] = 1.0
        view = normalize(add(h, scale(u, 0.8)))
    else:
        h = normalize(h)
        side = normalize(cross(u, h))
        view = normalize(add(add(side, scale(h, 0.6)), scale(u, 0.35)))
    right = normalize(cross(u, view))
    up = normalize(cross(view, right))
    r = sphere[3]
    pts = V + D + [add(sphere[:3], scale(e, k * r)) for e in (right, up) for k in (-1.0, 1.0)]
    w = max(dot(sub(p, c), right) for p in pts) - min(dot(sub(p, c), right) for p in pts)
    hgt = max(dot(sub(p, c), up) for p in pts) - min(dot(sub(p, c), up) for p in pts)
    shift = 0.58 * w
    aspect = a.width / a.height
    vhalf = math.radians(10.0)  # half the vertical field of view
    hhalf = math.atan(math.tan(vhalf) * aspect)
    total_w = 2 * shift + w
    depth_extent = max(dot(sub(p, c), view) for p in pts)
    dist = depth_extent + 1.08 * max(total_w / 2 / math.tan(hhalf), hgt / 2 / math.tan(vhalf))
    left_off, right_off = scale(right, -shift), scale(right, shift)
    cols = [colour(x / umax) for x in disp]
    cam = add(c, scale(view, dist))
    sc = add(sphere[:3], right_off)
    scene = f"""// Generated by scripts/paper/poke.py from {os.path.basename(a.surface)}, {os.path.basename(a.frame)} and {os.path.basename(a.poke)}.
// Left: undeformed. Right: the last frame, coloured by |u| (viridis, 0 to {umax:.4g} model length units), the probe sphere translucent.
#version 3.7;
global_settings {{ assumed_gamma 1.0 ambient_light rgb <1,1,1> }}
#declare Shiny = finish {{ ambient 0.12 diffuse 0.75 specular 0.25 roughness 0.04 }}
background {{ rgb <1,1,1> }}
camera {{
  perspective
  location {vec(cam)}
  sky {vec(u)}
  right -x*{aspect:.6f}
  angle {2 * math.degrees(hhalf):.4f}
  look_at {vec(c)}
}}
light_source {{ {vec(add(cam, add(scale(up, dist), scale(right, -0.5 * dist))))} rgb <0.85,0.85,0.85> shadowless }}
light_source {{ {vec(add(cam, add(scale(up, 0.3 * dist), scale(right, 0.8 * dist))))} rgb <0.45,0.45,0.45> shadowless }}
{mesh2(V, F, left_off)}
{mesh2(D, F, right_off, cols)}
sphere {{ {vec(sc)}, {sphere[3]:.7g} texture {{ pigment {{ rgbf <1,1,1,0.55> }} finish {{ ambient 0.2 diffuse 0.5 specular 0.6 roughness 0.01 }} }} }}
"""
    write_text_atomic(a.output, scene)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    s = p.add_subparsers(dest="command", required=True)
    sc = s.add_parser("scenario", help="write a poke scenario for gf-simulate")
    sc.add_argument("surface")
    sc.add_argument("--at", default="+z", help="poke the vertex farthest along this axis: +x, -x, +y, -y, +z, -z")
    sc.add_argument("--up", default="", help="the picture's up axis (default: --at)")
    sc.add_argument("--radius", type=float, default=0.12, help="probe sphere radius, fraction of the bounding-box diagonal")
    sc.add_argument("--depth", type=float, default=0.08, help="deepest indentation, fraction of the bounding-box diagonal")
    sc.add_argument("--frames", type=int, default=3, help="indentation steps after the undeformed frame")
    sc.add_argument("-o", "--output", required=True)
    sn = s.add_parser("scene", help="write a POV-Ray scene of the undeformed and deformed model")
    sn.add_argument("surface")
    sn.add_argument("frame")
    sn.add_argument("poke")
    sn.add_argument("--width", type=int, default=960)
    sn.add_argument("--height", type=int, default=540)
    sn.add_argument("-o", "--output", required=True)
    a = p.parse_args()
    if a.command == "scenario":
        if a.frames < 1 or not (0 < a.radius) or not (0 < a.depth):
            fail("--frames must be >= 1, --radius and --depth > 0")
        cmd_scenario(a)
    else:
        cmd_scene(a)


if __name__ == "__main__":
    main()
