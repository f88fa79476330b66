// The gf-mesh file (formats/gf-mesh.md): a multiresolution mesh, its support and, for fitted
// scans, the fit report. Later formats embed the same /mesh and /support groups, so that every
// file carries the geometry its data refer to.
#pragma once
#include <optional>
#include <string>

#include "formats/hdf5_file.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_report.h"
#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"

namespace gf::formats {

inline constexpr const char* mesh_format = "gf-mesh";
inline constexpr std::int64_t mesh_format_version = 1;

struct MeshFile {
  MultiresMesh mesh;
  MeshTopology topology;
  std::optional<Support> support;
  std::optional<FitReport> fit;
  h5::Provenance provenance;  // when read
};

// The /mesh, /support and /fit groups, in any gf file.
void write_mesh_groups(h5::Writer& w, const MeshFile& m);
MeshFile read_mesh_groups(const h5::Reader& r);  // validates shapes and indices

// A whole gf-mesh file. `provenance.format` and `.version` are filled in here.
void write_mesh_file(const std::string& path, const MeshFile& m, h5::Provenance provenance);
MeshFile read_mesh_file(const std::string& path);

}  // namespace gf::formats
