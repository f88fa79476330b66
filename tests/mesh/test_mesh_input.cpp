// Reading real-world mesh files: quirks that must not matter, and bad input that must be refused
// with a message naming the file and the problem.
#include <gtest/gtest.h>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"

using namespace gf;

namespace {
// Octahedron: closed, genus 0, outward.
const char* octa_obj =
    "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n"
    "f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n";

TriMesh load(const std::string& text, const std::string& name, MeshTopology* topo = nullptr) {
  return make_closed_manifold(parse_polygon_soup(text, name), name, topo);
}

// Expects gf::Error whose message names the file and contains `what`.
void expect_refused(const std::string& text, const std::string& name, const std::string& what) {
  try {
    load(text, name);
    ADD_FAILURE() << name << ": accepted, expected refusal mentioning '" << what << "'";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(name), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = 0; (p = s.find(from, p)) != std::string::npos; p += to.size()) s.replace(p, from.size(), to);
  return s;
}
}  // namespace

class MeshInput : public ::testing::Test {
 protected:
  void SetUp() override { set_verbosity(Verbosity::quiet); }
  void TearDown() override { set_verbosity(Verbosity::normal); }
};

TEST_F(MeshInput, ReadsAPlainObj) {
  MeshTopology t;
  const TriMesh m = load(octa_obj, "octa.obj", &t);
  EXPECT_EQ(m.num_vertices(), 6);
  EXPECT_EQ(m.num_faces(), 8);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.genus[0], 0);
  EXPECT_NEAR(signed_volume(m), 4.0 / 3.0, 1e-14);
}

TEST_F(MeshInput, QuirksDoNotMatter) {
  const TriMesh ref = load(octa_obj, "octa.obj");
  // CRLF line endings, tabs, comments, mtllib/usemtl/o/g/s records, v/vt/vn faces, vn/vt records,
  // negative (relative) indices, trailing spaces, blank lines.
  std::string quirky = "# exported\r\nmtllib missing.mtl\r\no thing\r\n";
  quirky += replace_all(replace_all(std::string(octa_obj), "\n", " \r\n"), "v ", "v\t");
  quirky = replace_all(quirky, "f 1 3 5", "f 1/1/1 3/2/2 5/3/3");
  quirky = replace_all(quirky, "f 3 2 5", "f 3//1 2//1 5//1");
  quirky = replace_all(quirky, "f 1 4 6", "f -6 -3 -1");
  quirky += "vt 0 0\r\nvn 0 0 1\r\nusemtl none\r\ns off\r\ng group\r\nl 1 2\r\n\r\n";
  const TriMesh m = load(quirky, "quirky.obj");
  ASSERT_EQ(m.num_vertices(), ref.num_vertices());
  ASSERT_EQ(m.num_faces(), ref.num_faces());
  EXPECT_EQ((m.V - ref.V).norm(), 0.0);
  EXPECT_EQ((m.F - ref.F).norm(), 0);
}

TEST_F(MeshInput, OffPlyStlRoundTrip) {
  const TriMesh ico = make_icosphere(1);
  for (auto fmt : {MeshFormat::obj, MeshFormat::off, MeshFormat::ply}) {
    const std::string name = fmt == MeshFormat::obj ? "a.obj" : fmt == MeshFormat::off ? "a.off" : "a.ply";
    const TriMesh back = load(format_mesh(ico, fmt), name);
    EXPECT_EQ((back.V - ico.V).norm(), 0.0) << name << ": 17 digits read back exactly";
    EXPECT_EQ((back.F - ico.F).norm(), 0) << name;
  }
  // STL has no shared vertices: CGAL merges coincident points; the surface must survive.
  const TriMesh stl = load(format_mesh(ico, MeshFormat::stl), "a.stl");
  EXPECT_EQ(stl.num_vertices(), ico.num_vertices());
  EXPECT_EQ(stl.num_faces(), ico.num_faces());
  EXPECT_NEAR(signed_volume(stl), signed_volume(ico), 1e-6);
  // Format sniffing for stdin.
  EXPECT_EQ(sniff_mesh_format(format_mesh(ico, MeshFormat::off)), MeshFormat::off);
  EXPECT_EQ(sniff_mesh_format(format_mesh(ico, MeshFormat::ply)), MeshFormat::ply);
  EXPECT_EQ(sniff_mesh_format(format_mesh(ico, MeshFormat::stl)), MeshFormat::stl);
  EXPECT_EQ(sniff_mesh_format(octa_obj), MeshFormat::obj);
  const TriMesh from_stdin = load(format_mesh(ico, MeshFormat::off), "-");
  EXPECT_EQ(from_stdin.num_faces(), ico.num_faces());
}

TEST_F(MeshInput, UnusedVerticesAreRemovedKeepingOrder) {
  const std::string text = std::string("v 9 9 9\n") + replace_all(octa_obj, "f ", "f ") + "v 7 7 7\n";
  // Shift face indices by one for the extra leading vertex.
  std::string shifted =
      "v 9 9 9\nv 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\nv 7 7 7\n"
      "f 2 4 6\nf 4 3 6\nf 3 5 6\nf 5 2 6\nf 4 2 7\nf 3 4 7\nf 5 3 7\nf 2 5 7\n";
  const TriMesh m = load(shifted, "unused.obj");
  const TriMesh ref = load(octa_obj, "octa.obj");
  EXPECT_EQ(m.num_vertices(), 6);
  EXPECT_EQ((m.V - ref.V).norm(), 0.0);
  EXPECT_EQ((m.F - ref.F).norm(), 0);
}

TEST_F(MeshInput, InwardWindingIsTurnedOutward) {
  std::string inward;
  for (const std::string line :
       {"f 1 5 3", "f 3 5 2", "f 2 5 4", "f 4 5 1", "f 3 6 1", "f 2 6 3", "f 4 6 2", "f 1 6 4"})
    inward += line + "\n";
  const TriMesh m = load("v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n" + inward, "inward.obj");
  EXPECT_GT(signed_volume(m), 0);
}

TEST_F(MeshInput, BadInputIsRefusedWithAClearMessage) {
  const std::string verts = "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n";
  const std::string faces = std::string(octa_obj).substr(verts.size());
  expect_refused("", "empty.obj", "empty file");
  expect_refused("this is not a mesh\n", "garbage.obj", "not an OBJ statement");
  expect_refused("v 1 2\n", "short.obj", "fewer than 3");
  expect_refused("v 1 2 x\n", "word.obj", "not a number");
  expect_refused("\x01\x02\x03 binary junk", "junk.off", "not an OFF file");  // OFF header missing
  expect_refused(verts, "nofaces.obj", "no faces");
  // Open boundary: drop one face.
  expect_refused(verts + faces.substr(0, faces.rfind("f ")), "open.obj", "open boundary");
  // Non-manifold edge: an extra face on edge (1,3).
  expect_refused(verts + "v 5 5 5\n" + faces + "f 1 3 7\n", "nmedge.obj", "non-manifold edge");
  // Non-manifold vertex: two octahedra sharing one vertex.
  {
    std::string two = verts + "v 3 0 0\nv 2 1 0\nv 2 -1 0\nv 2 0 1\nv 2 0 -1\n" + faces;
    // Second octahedron around (2,0,0), with vertex 1 (1,0,0) as its -x tip.
    two += "f 7 9 10\nf 9 1 10\nf 1 8 10\nf 8 7 10\nf 9 7 11\nf 1 9 11\nf 8 1 11\nf 7 8 11\n";
    expect_refused(two, "nmvertex.obj", "non-manifold vertex");
  }
  // Non-triangle face.
  expect_refused("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n", "quad.obj", "only triangles");
  // Degenerate faces: repeated index, zero area.
  expect_refused(verts + faces + "f 1 1 2\n", "repeat.obj", "repeats a vertex");
  expect_refused(verts + "v 0.5 0 0\n" + faces + "f 1 7 2\n", "flat.obj", "zero area");
  // Duplicate face.
  expect_refused(verts + faces + "f 1 3 5\n", "dup.obj", "duplicates");
  // Inconsistent orientation: flip one face.
  expect_refused(verts + replace_all(faces, "f 1 3 5", "f 1 5 3"), "flipped.obj", "inconsistent orientation");
  // Non-finite coordinates.
  expect_refused(replace_all(verts, "v 1 0 0", "v nan 0 0") + faces, "nan.obj", "non-finite");
  expect_refused(replace_all(verts, "v 1 0 0", "v inf 0 0") + faces, "inf.obj", "non-finite");
  // Index out of range.
  expect_refused(verts + faces + "f 1 2 99\n", "range.obj", "");
  // Unknown extension.
  expect_refused(octa_obj, "mesh.xyz", "unknown mesh format");
}

// PLY input reaches CGAL's reader only after gf has walked its header and body: what CGAL trusts
// (declared property types, list lengths read from the data) is checked first (fuzz findings;
// the inputs themselves are in fuzz/corpus/fuzz_mesh_ply/regression-*).
TEST_F(MeshInput, PlyIsCheckedBeforeCgalReadsIt) {
  auto binary_tetra = [](bool big, const std::string& z_type, std::uint32_t last_count) {
    auto put = [big](std::string& out, const void* p, std::size_t n) {
      const char* c = static_cast<const char*>(p);
      for (std::size_t i = 0; i < n; ++i) out += c[big ? n - 1 - i : i];
    };
    std::string s = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty " + z_type +
                    " z\nelement face 4\nproperty list uint int vertex_indices\nend_header\n";
    const float V[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const std::int32_t F[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    for (const auto& v : V) {
      put(s, &v[0], 4);
      put(s, &v[1], 4);
      put(s, &v[2], 4);
    }
    for (int f = 0; f < 4; ++f) {
      const std::uint32_t k = f == 3 ? last_count : 3;
      put(s, &k, 4);
      for (int j = 0; j < 3; ++j) put(s, &F[f][j], 4);
    }
    return s;
  };
  for (const bool big : {false, true}) {
    const TriMesh m = load(binary_tetra(big, "float", 3), big ? "be.ply" : "le.ply");
    EXPECT_EQ(m.num_vertices(), 4);
    EXPECT_EQ(m.num_faces(), 4);
    EXPECT_NEAR(signed_volume(m), 1.0 / 6.0, 1e-7);
  }
  expect_refused(binary_tetra(false, "float", 2000000000u), "huge.ply", "longer than the file");
  expect_refused(binary_tetra(true, "float", 4), "long.ply", "longer than the file");
  expect_refused(binary_tetra(false, "uint", 3), "uintz.ply", "vertex coordinate 'z' must be float or double");
  expect_refused(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n0 0 0\n999999999 1 2 3\n",
      "ascii.ply", "longer than the file");
  expect_refused("ply\nformat ascii 1.0\nproperty float x\nend_header\n", "noelement.ply",
                 "a property before any element");
  // CGAL reads the format from line 2 only: a binary file that says 'ascii' later is refused.
  expect_refused("ply\nformat binary_little_endian 1.0\nformat ascii 1.0\nelement vertex 0\nend_header\n",
                 "twoformats.ply", "the format line is line 2");
  expect_refused("ply\ncomment first\nformat ascii 1.0\nelement vertex 0\nend_header\n", "late.ply",
                 "the format line is line 2");
}
