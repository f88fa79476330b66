#!/usr/bin/env bash
# Regenerates the fuzz seed corpus fuzz/corpus/<target>/ with gf's own tools (tiny procedural
# models only; never a scan). Usage: fuzz/make_corpus.sh BUILD_DIR   (BUILD_DIR/bin holds the tools)
# Needs python3 for the binary PLY / STL seeds. Deterministic: the same tools give the same files
# (frames are written --no-timings).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=$(cd "${1:?usage: make_corpus.sh BUILD_DIR}" && pwd)/bin
src=$(dirname "$here")
c=$here/corpus
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rm -rf "$c"
mkdir -p "$c"/fuzz_mesh_{obj,off,ply,stl} "$c"/fuzz_h5_{mesh,greens,wavelet,sparse,frames,hier} \
         "$c"/fuzz_h5edit_{mesh,greens,wavelet,sparse,frames,hier} "$c"/fuzz_commands

# --- mesh readers: a tetrahedron in every dialect, the icosahedron, and text quirks ------------
cat > "$c/fuzz_mesh_obj/tetra.obj" <<'EOF'
v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
EOF
printf '# quirks\r\nmtllib missing.mtl\r\nv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nv 0 0 1\r\nvt 0 0\r\nvn 0 0 1\r\ng body\r\nusemtl m\r\nf\t1/1/1 3/1/1 2/1/1\r\nf -4/1 -3/1 -1/1\r\nf 1//1 4//1 3//1\r\nf 2 3 4\r\n' \
  > "$c/fuzz_mesh_obj/quirks.obj"
cp "$src/examples/icosahedron.obj" "$c/fuzz_mesh_obj/icosahedron.obj"
cat > "$c/fuzz_mesh_off/tetra.off" <<'EOF'
OFF
4 4 0
0 0 0
1 0 0
0 1 0
0 0 1
3 0 2 1
3 0 1 3
3 0 3 2
3 1 2 3
EOF
printf 'COFF\n# colours\n4 4 6\n0 0 0 1 0 0 1\n1 0 0 0 1 0 1\n0 1 0 0 0 1 1\n0 0 1 1 1 1 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n' \
  > "$c/fuzz_mesh_off/colours.off"
cat > "$c/fuzz_mesh_ply/tetra_ascii.ply" <<'EOF'
ply
format ascii 1.0
comment gf fuzz seed
element vertex 4
property double x
property double y
property double z
element face 4
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
0 1 0
0 0 1
3 0 2 1
3 0 1 3
3 0 3 2
3 1 2 3
EOF
cat > "$c/fuzz_mesh_stl/tetra_ascii.stl" <<'EOF'
solid tetra
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 0 1 0
  vertex 1 0 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 0 1
 endloop
endfacet
facet normal -1 0 0
 outer loop
  vertex 0 0 0
  vertex 0 0 1
  vertex 0 1 0
 endloop
endfacet
facet normal 1 1 1
 outer loop
  vertex 1 0 0
  vertex 0 1 0
  vertex 0 0 1
 endloop
endfacet
endsolid tetra
EOF
python3 - "$c" <<'EOF'
import struct, sys
c = sys.argv[1]
V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
hdr = (b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
       b"property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n")
body = b"".join(struct.pack("<3f", *v) for v in V) + b"".join(struct.pack("<B3i", 3, *f) for f in F)
open(f"{c}/fuzz_mesh_ply/tetra_binary.ply", "wb").write(hdr + body)
stl = b"binary tetra".ljust(80, b" ") + struct.pack("<I", len(F))
for f in F:
    stl += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *V[i]) for i in f) + b"\0\0"
open(f"{c}/fuzz_mesh_stl/tetra_binary.stl", "wb").write(stl)
# Edit scripts for the structure-aware targets: the empty script (the seed as it is) and a few
# fixed byte strings (what they do depends only on the bytes).
import random
rng = random.Random(9)
for kind in ("mesh", "greens", "wavelet", "sparse", "frames", "hier"):
    open(f"{c}/fuzz_h5edit_{kind}/empty", "wb").write(b"")
    for i in range(4):
        open(f"{c}/fuzz_h5edit_{kind}/script_{i}", "wb").write(bytes(rng.randrange(256) for _ in range(16 << i)))
EOF

# --- HDF5 kinds: the icosahedron at L = 1 (42 vertices), a torus with Warren weights ----------
ico=$src/examples/icosahedron.obj
"$bin/gf-subdivide" "$ico" --levels 1 --fix lowest:0.3 -q -o "$c/fuzz_h5_mesh/ico_L1.mesh.h5"
"$bin/gf-shape" torus --major 1 --minor 0.4 --nu 6 --nv 4 -o "$tmp/torus.obj" -q
"$bin/gf-subdivide" "$tmp/torus.obj" --levels 1 --weights warren --fix 'x<-0.9' -q -o "$c/fuzz_h5_mesh/torus_L1.mesh.h5"
"$bin/gf-shape" icosphere --levels 2 -o "$tmp/sphere.obj" -q
"$bin/gf-subdivide" "$tmp/sphere.obj" --fit --base-vertices 12 --levels 1 --fix lowest:0.2 -q -o "$c/fuzz_h5_mesh/fit_L1.mesh.h5"

m=$c/fuzz_h5_mesh/ico_L1.mesh.h5
"$bin/gf-precompute" "$m" -q -o "$c/fuzz_h5_greens/ico_L1.greens.h5"
"$bin/gf-precompute" "$m" --float32 --no-body-force -q -o "$c/fuzz_h5_greens/ico_L1_f32.greens.h5"
"$bin/gf-wavelet" "$c/fuzz_h5_greens/ico_L1.greens.h5" -q -o "$c/fuzz_h5_wavelet/ico_L1.wavelet.h5"
"$bin/gf-wavelet" "$c/fuzz_h5_greens/ico_L1_f32.greens.h5" --scheme lifted-butterfly --float32 -q -o "$c/fuzz_h5_wavelet/ico_L1_butterfly.wavelet.h5"
w=$c/fuzz_h5_wavelet/ico_L1.wavelet.h5
"$bin/gf-threshold" "$w" --epsilon 0.05 -q -o "$c/fuzz_h5_sparse/ico_L1.sparse.h5"
"$bin/gf-threshold" "$w" --epsilon 0.1 --quantize 8 -q -o "$c/fuzz_h5_sparse/ico_L1_q8.sparse.h5"
"$bin/gf-threshold" "$w" --epsilon 0.02 --quantize 16 -q -o "$c/fuzz_h5_sparse/ico_L1_q16.sparse.h5"
# hierarchies (levels 0 and 1): thresholded and quantized, and a dense one from --level 0
"$bin/gf-hier" "$c/fuzz_h5_greens/ico_L1_f32.greens.h5" --epsilon 0.05 --quantize 16 -q -o "$c/fuzz_h5_hier/ico_L1_q16.hier.h5"
"$bin/gf-precompute" "$m" -q --level 0 -o "$tmp/ico_L1_level0.greens.h5"
"$bin/gf-hier" "$tmp/ico_L1_level0.greens.h5" --dense -q -o "$c/fuzz_h5_hier/ico_L1_level0_dense.hier.h5"

# --- command streams (vertex 5 is on top of the icosahedron, 7 is fixed) -----------------------
cat > "$c/fuzz_commands/poke.txt" <<'EOF'
# a poke, read back, release
displace 5 0 0 -0.05
solve
displacement 5
tractionat 5
contact
release 5
solve
quit
EOF
cat > "$c/fuzz_commands/contact.txt" <<'EOF'
gravity 0 0 -1
probe sphere 0 0.9 0.9 0.3
solve
contact
probe plane 0 0 0.8 0 0 -1
solve
probe point 0 0.5 0.8
solve
proxy
probe off
normal 5 -0.01
normal 20 0.01 0 0 1
force 30 0 0 1
traction 32 1 0 0
bodyforce 0 0 0
solve
displacements
clear
help
EOF
cat > "$c/fuzz_commands/probe_tool.txt" <<'EOF'
probe tool 0 0.7 0.7 0 1 1 0.3 0.02
solve
probe tool 0 0.7 0.7 0 1 1 0.3 -0.01
solve
probe press 0 0.7 0.7 0 1 1 0.3 0.001
solve
probe press 0 0.7 0.7 0 0 0 0.3 1
probe tool 0 0.7 0.7 0 1 1 -1 0.02
probe press 0 0.7 0.7 0 1 1 0.3 1e300
probe off
solve
EOF
cat > "$c/fuzz_commands/errors.txt" <<'EOF'
displace 7 0 0 1
displace 99999 0 0 1
normal 5
traction 5 nan 0 0
probe sphere 0 0 0 -1
release 6
frobnicate
displace 5 0 0 1e308
solve

   # comment after blank line
EOF
printf 'displace 5 0 0 -0.01\ndisplace 5 0 0 -0.01\nnormal 5 0 1e-17 1 0\ndisplace 6 1 1 1\nsolve\n' > "$c/fuzz_commands/duplicates.txt"

# --- frames: a scenario on the dense model, and one on the sparse model with tractions ---------
"$bin/gf-simulate" "$c/fuzz_h5_greens/ico_L1.greens.h5" --scenario "$c/fuzz_commands/contact.txt" --no-timings -q \
  -o "$tmp/contact.frames.h5"
cp "$tmp/contact.frames.h5" "$c/fuzz_h5_frames/contact.frames.h5"
"$bin/gf-simulate" "$c/fuzz_h5_sparse/ico_L1.sparse.h5" --scenario "$c/fuzz_commands/poke.txt" --no-timings --float32 \
  --no-tractions -q -o "$tmp/poke.frames.h5"
cp "$tmp/poke.frames.h5" "$c/fuzz_h5_frames/poke_f32.frames.h5"
du -sh "$c"/* | sed "s|$c/||"
