// The HDF5 layer and the gf-mesh format: round trips, determinism, refusals, corruption.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "formats/hdf5_file.h"
#include "formats/mesh_file.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "test_support.h"

using namespace gf;
using gf::test::scratch;

namespace {
formats::MeshFile sample_mesh_file() {
  formats::MeshFile m;
  const TriMesh base = make_torus(2.0, 0.7, 8, 6);
  m.topology = check_closed_manifold(base, "torus");
  m.mesh = loop_subdivide(base, 2);
  m.support = select_support(m.mesh, {"z<-0.3"}, "torus");
  return m;
}
h5::Provenance sample_provenance() {
  h5::Provenance p;
  p.writer = "test 0";
  p.command_line = "test --flag";
  p.parameters = h5::JsonObject().add("levels", 2).add("fix", std::vector<std::string>{"z<-0.3"}).str();
  p.inputs = {{"a.obj", "00ff"}, {"b.obj", "ee11"}};
  return p;
}
void expect_error_containing(const std::function<void()>& f, const std::string& what) {
  try {
    f();
    ADD_FAILURE() << "no error, expected '" << what << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(Formats, MeshFileRoundTrip) {
  const auto m = sample_mesh_file();
  const std::string path = scratch("rt.h5");
  formats::write_mesh_file(path, m, sample_provenance());
  const auto back = formats::read_mesh_file(path);
  EXPECT_EQ(back.mesh.levels, m.mesh.levels);
  EXPECT_EQ(back.mesh.level_count, m.mesh.level_count);
  EXPECT_EQ((back.mesh.V - m.mesh.V).norm(), 0.0);
  EXPECT_EQ((back.mesh.base_control - m.mesh.base_control).norm(), 0.0);
  for (int l = 0; l <= m.mesh.levels; ++l) EXPECT_EQ((back.mesh.faces[l] - m.mesh.faces[l]).norm(), 0);
  ASSERT_EQ(back.mesh.odd.size(), m.mesh.odd.size());
  for (std::size_t i = 0; i < m.mesh.odd.size(); ++i) {
    EXPECT_EQ(back.mesh.odd[i].a, m.mesh.odd[i].a);
    EXPECT_EQ(back.mesh.odd[i].h, m.mesh.odd[i].h);
  }
  ASSERT_TRUE(back.support);
  EXPECT_EQ(back.support->fixed, m.support->fixed);
  EXPECT_EQ(back.support->predicates, m.support->predicates);
  EXPECT_EQ(back.topology.genus, m.topology.genus);
  EXPECT_EQ(back.provenance.format, "gf-mesh");
  EXPECT_EQ(back.provenance.version, 1);
  EXPECT_EQ(back.provenance.command_line, "test --flag");
  ASSERT_EQ(back.provenance.inputs.size(), 2u);
  EXPECT_EQ(back.provenance.inputs[1].first, "b.obj");
  EXPECT_EQ(back.provenance.inputs[1].second, "ee11");
}

TEST(Formats, SameContentSameBytes) {
  const auto m = sample_mesh_file();
  formats::write_mesh_file(scratch("d1.h5"), m, sample_provenance());
  sleep(1);  // a timestamp, if any were written, would now differ
  formats::write_mesh_file(scratch("d2.h5"), m, sample_provenance());
  EXPECT_EQ(test::read_text(scratch("d1.h5")), test::read_text(scratch("d2.h5")));
}

TEST(Formats, ReaderRefusesOtherFormatsAndVersions) {
  const std::string path = scratch("fmt.h5");
  {
    h5::Writer w(path);
    h5::Provenance p = sample_provenance();
    p.format = "gf-other";
    p.version = 1;
    w.write_provenance(p);
    w.commit();
  }
  expect_error_containing([&] { formats::read_mesh_file(path); },
                          "is a 'gf-other' file, but a 'gf-mesh' file is needed");
  {
    h5::Writer w(path);
    h5::Provenance p = sample_provenance();
    p.format = "gf-mesh";
    p.version = 99;
    w.write_provenance(p);
    w.commit();
  }
  expect_error_containing([&] { formats::read_mesh_file(path); }, "format version 99 is not supported");
  test::write_text(scratch("text.h5"), "hello, not hdf5");
  expect_error_containing([&] { formats::read_mesh_file(scratch("text.h5")); }, "not an HDF5 file");
  expect_error_containing([&] { formats::read_mesh_file(scratch("missing.h5")); }, "cannot open");
  {
    h5::Writer w(path);
    w.write_provenance(sample_provenance());  // format "" written: not a mesh file
    w.commit();
  }
  expect_error_containing([&] { formats::read_mesh_file(path); }, "a 'gf-mesh' file is needed");
}

TEST(Formats, ShapesAndTypesAreChecked) {
  const std::string path = scratch("shape.h5");
  {
    h5::Writer w(path);
    std::vector<double> v(12, 1.0);
    w.write("/a", v.data(), h5::Dims{4, 3});
    std::vector<std::int32_t> i(4, 7);
    w.write("/i", i);
    std::vector<double> nan{1.0, std::nan("")};
    w.write("/nan", nan);
    w.commit();
  }
  h5::Reader r(path);
  EXPECT_EQ(r.read_matrix<double>("/a", 4, 3).sum(), 12.0);
  expect_error_containing([&] { r.read_matrix<double>("/a", 4, 4); }, "has shape (4, 3), expected (4, 4)");
  expect_error_containing([&] { r.read<double>("/i"); }, "holds integer values, floating-point expected");
  expect_error_containing([&] { r.read<double>("/nan"); }, "non-finite");
  expect_error_containing([&] { r.read<double>("/missing/x"); }, "missing");
  auto slab = r.read_slab<double>("/a", {1, 1}, {2, 2});
  EXPECT_EQ(slab.size(), 4u);
}

TEST(Formats, AFlippedByteIsDetectedByTheChecksum) {
  const std::string path = scratch("flip.h5");
  const auto m = sample_mesh_file();
  formats::write_mesh_file(path, m, sample_provenance());
  std::string bytes = test::read_text(path);
  // Flip one byte inside the vertex data: find the first vertex's x coordinate bytes.
  const double x0 = m.mesh.V(5, 0);
  std::string needle(reinterpret_cast<const char*>(&x0), sizeof x0);
  const auto at = bytes.find(needle);
  ASSERT_NE(at, std::string::npos);
  bytes[at + 3] ^= 0x10;
  test::write_text(path, bytes);
  expect_error_containing([&] { formats::read_mesh_file(path); }, "checksum");
}

TEST(Formats, TruncatedFilesAreRefused) {
  const std::string path = scratch("trunc.h5");
  formats::write_mesh_file(path, sample_mesh_file(), sample_provenance());
  const std::string bytes = test::read_text(path);
  for (double frac : {0.1, 0.5, 0.9}) {
    test::write_text(path, bytes.substr(0, static_cast<std::size_t>(frac * static_cast<double>(bytes.size()))));
    EXPECT_THROW(formats::read_mesh_file(path), Error) << frac;
  }
}

TEST(Formats, AFailedWriteLeavesNoFile) {
  const std::string path = scratch("never.h5");
  {
    h5::Writer w(path);
    w.write_provenance(sample_provenance());
    // Destroyed without commit (as when an exception unwinds a tool).
  }
  EXPECT_FALSE(test::file_exists(path));
  for (const auto& e : std::filesystem::directory_iterator(test::scratch_dir()))
    EXPECT_EQ(e.path().filename().string().find(".never.h5.tmp"), std::string::npos) << "temporary left behind";
  EXPECT_THROW(h5::Writer(scratch("no/such/folder/x.h5")), Error);
}

TEST(Formats, JsonQuoting) {
  EXPECT_EQ(h5::JsonObject().add("a", "x\"y\\z\n").add("n", 3).add("b", true).str(),
            "{\"a\": \"x\\\"y\\\\z\\n\", \"n\": 3, \"b\": true}");
}
