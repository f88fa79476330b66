// The gf-frames file (formats/gf-frames.md): the frames of a simulation (gf-simulate --scenario),
// one per `solve`: positions, displacements, tractions, the constraint force, the contact set and
// the solve's timing, with the undeformed surface; and its XDMF sidecar, so that ParaView or
// meshio open the animation directly.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/hdf5_file.h"
#include "gf/core/tri_mesh.h"

namespace gf::formats {

inline constexpr const char* frames_format = "gf-frames";
inline constexpr std::int64_t frames_format_version = 1;

struct Frame {
  Eigen::MatrixXd displacement;  // n x 3, length units
  Eigen::MatrixXd traction;      // n x 3, pressure units (empty when not recorded)
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  std::int64_t constraints = 0;
  std::vector<std::int32_t> contact;  // contact vertices (obstacle or probe)
  std::int64_t line = 0;              // scenario line of the `solve`
  double microseconds = 0;
  std::int32_t contact_iterations = 0;
  double max_penetration = 0;
  std::int32_t level = -1;  // coarsest constraint level of the user constraints (-1: none)
  bool degraded = false;    // moved to a coarser level by the time budget
  // Thresholded GFs with an error model (gf/runtime/solution_error.h): the predicted relative error
  // of `force`, and whether it is above 3x the GFs' RMS error (the `solve` reply's `inaccurate`).
  double predicted_error = 0;
  bool inaccurate = false;
};

struct FramesFile {
  TriMesh surface;         // undeformed finest surface
  std::string model;       // the model file's name
  std::string model_kind;  // e.g. "dense", "wavelet lifted-linear eps 0.05", "reference bem"
  double youngs_modulus = 1;
  std::vector<Frame> frames;
  bool timings = true;       // write microseconds (not reproducible byte for byte)
  bool error_model = false;  // write predicted_error and inaccurate (the model has an error model)
  bool float32 = false;      // store per-frame fields as float32
};

// Writes the file atomically; with a path other than "-", also PATH-without-.h5 + ".xdmf" (the
// sidecar; its data references use the .h5 file's base name, so keep the two together).
void write_frames_file(const std::string& path, const FramesFile& f, h5::Provenance provenance);
FramesFile read_frames_file(const std::string& path);
std::string xdmf_sidecar_path(const std::string& h5_path);
std::string format_xdmf(const FramesFile& f, const std::string& h5_base_name);

}  // namespace gf::formats
