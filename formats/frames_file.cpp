#include "formats/frames_file.h"

#include <cstdio>
#include <filesystem>

#include <fmt/core.h>

#include "gf/core/atomic_file.h"
#include "gf/core/error.h"

namespace gf::formats {

namespace {
std::string frame_group(std::size_t i) { return fmt::format("/frames/{:06d}", i); }
}  // namespace

std::string xdmf_sidecar_path(const std::string& h5_path) {
  std::string base = h5_path;
  if (base.size() > 3 && base.compare(base.size() - 3, 3, ".h5") == 0) base.resize(base.size() - 3);
  return base + ".xdmf";
}

std::string format_xdmf(const FramesFile& f, const std::string& h5) {
  const std::int64_t n = f.surface.num_vertices(), nf = f.surface.num_faces();
  const int precision = f.float32 ? 4 : 8;
  std::string x;
  x += "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n<Domain>\n";
  x += "<Grid Name=\"frames\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (std::size_t i = 0; i < f.frames.size(); ++i) {
    const std::string g = frame_group(i);
    x += fmt::format("<Grid Name=\"frame {}\" GridType=\"Uniform\">\n<Time Value=\"{}\"/>\n", i, i);
    x += fmt::format(
        "<Topology TopologyType=\"Triangle\" NumberOfElements=\"{}\">\n"
        "<DataItem Dimensions=\"{} 3\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">{}:/surface/faces</DataItem>\n"
        "</Topology>\n",
        nf, nf, h5);
    x += fmt::format(
        "<Geometry GeometryType=\"XYZ\">\n<DataItem Dimensions=\"{} 3\" NumberType=\"Float\" Precision=\"{}\" "
        "Format=\"HDF\">{}:{}/position</DataItem>\n</Geometry>\n",
        n, precision, h5, g);
    auto attribute = [&](const char* name) {
      x += fmt::format(
          "<Attribute Name=\"{}\" AttributeType=\"Vector\" Center=\"Node\">\n<DataItem Dimensions=\"{} 3\" "
          "NumberType=\"Float\" Precision=\"{}\" Format=\"HDF\">{}:{}/{}</DataItem>\n</Attribute>\n",
          name, n, precision, h5, g, name);
    };
    attribute("displacement");
    if (f.frames[i].traction.size() > 0) attribute("traction");
    x += "</Grid>\n";
  }
  x += "</Grid>\n</Domain>\n</Xdmf>\n";
  return x;
}

void write_frames_file(const std::string& path, const FramesFile& f, h5::Provenance provenance) {
  const std::int64_t n = f.surface.num_vertices();
  provenance.format = frames_format;
  provenance.version = frames_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  w.create_group("/surface");
  w.write_matrix("/surface/vertices", f.surface.V);
  w.write_matrix("/surface/faces", f.surface.F);
  w.create_group("/frames");
  w.attr("/frames", "count", static_cast<std::int64_t>(f.frames.size()));
  w.attr("/frames", "model", f.model);
  w.attr("/frames", "model_kind", f.model_kind);
  w.attr("/frames", "youngs_modulus", f.youngs_modulus);
  w.attr("/frames", "length_unit", std::string("model units"));
  w.attr("/frames", "traction_unit", std::string("the model's pressure unit"));
  const std::size_t F = f.frames.size();
  std::vector<double> force(3 * F), penetration(F), us(F);
  std::vector<std::int64_t> constraints(F), line(F), contact_ptr(F + 1, 0);
  std::vector<std::int32_t> contact, iterations(F), level(F);
  std::vector<std::uint8_t> degraded(F), inaccurate(F);
  std::vector<double> predicted(F);
  for (std::size_t i = 0; i < F; ++i) {
    const Frame& fr = f.frames[i];
    if (fr.displacement.rows() != n || fr.displacement.cols() != 3)
      throw Error(fmt::format("{}: frame {} has the wrong size", path, i));
    for (int a = 0; a < 3; ++a) force[3 * i + a] = fr.force[a];
    constraints[i] = fr.constraints;
    line[i] = fr.line;
    us[i] = fr.microseconds;
    iterations[i] = fr.contact_iterations;
    penetration[i] = fr.max_penetration;
    level[i] = fr.level;
    degraded[i] = fr.degraded ? 1 : 0;
    predicted[i] = fr.predicted_error;
    inaccurate[i] = fr.inaccurate ? 1 : 0;
    contact.insert(contact.end(), fr.contact.begin(), fr.contact.end());
    contact_ptr[i + 1] = static_cast<std::int64_t>(contact.size());
    h5::DatasetOptions opt;
    opt.store_float32 = f.float32;
    const std::string g = frame_group(i);
    w.create_group(g);
    w.write_matrix(g + "/position", Eigen::MatrixXd(f.surface.V + fr.displacement), opt);
    w.write_matrix(g + "/displacement", fr.displacement, opt);
    if (fr.traction.size() > 0) w.write_matrix(g + "/traction", fr.traction, opt);
  }
  w.write("/frames/force", force.data(), h5::Dims{F, 3});
  w.write("/frames/constraints", constraints);
  w.write("/frames/line", line);
  w.write("/frames/contact_ptr", contact_ptr);
  w.write("/frames/contact_vertices", contact);
  w.write("/frames/contact_iterations", iterations);
  w.write("/frames/max_penetration", penetration);
  w.write("/frames/level", level);
  w.write("/frames/degraded", degraded);
  if (f.error_model) {
    w.write("/frames/predicted_error", predicted);
    w.write("/frames/inaccurate", inaccurate);
  }
  if (f.timings) w.write("/frames/microseconds", us);
  w.commit();
  if (path == "-") return;
  PendingOutput pending(path);  // no frames file without its sidecar (an error or a signal removes it)
  write_file_atomic(xdmf_sidecar_path(path), format_xdmf(f, std::filesystem::path(path).filename().string()));
  pending.keep();
}

FramesFile read_frames_file(const std::string& path) {
  h5::Reader r(path);
  r.require_format(frames_format, frames_format_version);
  FramesFile f;
  f.surface.V = r.read_matrix<double>("/surface/vertices", -1, 3);
  f.surface.F = r.read_matrix<std::int32_t>("/surface/faces", -1, 3);
  const std::int64_t n = f.surface.V.rows();
  if (f.surface.F.size() > 0 && (f.surface.F.minCoeff() < 0 || f.surface.F.maxCoeff() >= n))
    throw Error(fmt::format("{}: /surface/faces refers to vertices outside /surface/vertices ({})", path, n));
  const std::int64_t count = r.attr_int("/frames", "count");
  if (count < 0) throw Error(fmt::format("{}: /frames count is {}", path, count));
  f.model = r.attr_string("/frames", "model");
  f.model_kind = r.attr_string("/frames", "model_kind");
  f.youngs_modulus = r.attr_double("/frames", "youngs_modulus");
  const std::uint64_t F = static_cast<std::uint64_t>(count);
  const std::vector<double> force = r.read_shape<double>("/frames/force", h5::Dims{F, 3});
  const std::vector<std::int64_t> constraints = r.read_shape<std::int64_t>("/frames/constraints", h5::Dims{F});
  const std::vector<std::int64_t> line = r.read_shape<std::int64_t>("/frames/line", h5::Dims{F});
  const std::vector<std::int64_t> ptr = r.read_shape<std::int64_t>("/frames/contact_ptr", h5::Dims{F + 1});
  const std::vector<std::int32_t> contact = r.read<std::int32_t>("/frames/contact_vertices");
  const std::vector<std::int32_t> iterations = r.read_shape<std::int32_t>("/frames/contact_iterations", h5::Dims{F});
  const std::vector<double> penetration = r.read_shape<double>("/frames/max_penetration", h5::Dims{F});
  const std::vector<std::int32_t> level = r.read_shape<std::int32_t>("/frames/level", h5::Dims{F});
  const std::vector<std::uint8_t> degraded = r.read_shape<std::uint8_t>("/frames/degraded", h5::Dims{F});
  f.timings = r.exists("/frames/microseconds");
  f.error_model = r.exists("/frames/predicted_error");
  const std::vector<double> predicted =
      f.error_model ? r.read_shape<double>("/frames/predicted_error", h5::Dims{F}) : std::vector<double>(F, 0.0);
  const std::vector<std::uint8_t> inaccurate =
      f.error_model ? r.read_shape<std::uint8_t>("/frames/inaccurate", h5::Dims{F}) : std::vector<std::uint8_t>(F, 0);
  const std::vector<double> us =
      f.timings ? r.read_shape<double>("/frames/microseconds", h5::Dims{F}) : std::vector<double>(F, 0.0);
  if (ptr.front() != 0 || ptr.back() != static_cast<std::int64_t>(contact.size()))
    throw Error(fmt::format("{}: /frames/contact_ptr does not match /frames/contact_vertices", path));
  for (std::uint64_t i = 0; i < F; ++i)
    if (ptr[i + 1] < ptr[i]) throw Error(fmt::format("{}: /frames/contact_ptr is not ascending", path));
  for (std::uint64_t i = 0; i < F; ++i) {
    Frame fr;
    const std::string g = frame_group(i);
    fr.displacement = r.read_matrix<double>(g + "/displacement", n, 3);
    if (r.exists(g + "/traction")) fr.traction = r.read_matrix<double>(g + "/traction", n, 3);
    fr.force = Eigen::Vector3d(force[3 * i], force[3 * i + 1], force[3 * i + 2]);
    fr.constraints = constraints[i];
    fr.line = line[i];
    fr.microseconds = us[i];
    fr.contact_iterations = iterations[i];
    fr.max_penetration = penetration[i];
    fr.level = level[i];
    fr.degraded = degraded[i] != 0;
    fr.predicted_error = predicted[i];
    fr.inaccurate = inaccurate[i] != 0;
    fr.contact.assign(contact.begin() + ptr[i], contact.begin() + ptr[i + 1]);
    for (std::int32_t v : fr.contact)
      if (v < 0 || v >= n) throw Error(fmt::format("{}: frame {} has contact vertex {} outside the mesh", path, i, v));
    f.frames.push_back(std::move(fr));
  }
  return f;
}

}  // namespace gf::formats
