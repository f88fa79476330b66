#include "view_protocol.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>

#include "gf/core/error.h"

namespace gf::view {

static_assert(std::endian::native == std::endian::little, "gf-view's messages are little-endian: so is the host");

namespace {

template <class T>
void put(std::string& out, std::size_t offset, T value) {
  std::memcpy(out.data() + offset, &value, sizeof(T));
}

template <class T>
void append(std::string& out, const T* data, std::size_t count) {
  out.append(reinterpret_cast<const char*>(data), count * sizeof(T));
}

}  // namespace

double bounding_box_diagonal(const GreensOperator& model) {
  const MatrixX3d& V = model.mesh().V;
  return (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
}

std::string encode_model_message(const GreensOperator& model, int index) {
  const MultiresMesh& mesh = model.mesh();
  const MatrixX3d& V = mesh.V;
  const MatrixX3i& F = mesh.faces.back();
  const std::int64_t n = V.rows(), m = F.rows();
  // Area-weighted normals of the rest surface (the contact solver's are the same definition); the
  // page shades with its own normals of the deformed surface and picks with these.
  MatrixX3d N = MatrixX3d::Zero(n, 3);
  for (std::int64_t f = 0; f < m; ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Eigen::Vector3d w = (b - a).cross(c - a);  // twice the area, outward
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += w.transpose();
  }
  for (std::int64_t v = 0; v < n; ++v) {
    const double l = N.row(v).norm();
    if (l > 0) N.row(v) /= l;
  }
  std::string out(model_header_bytes, '\0');
  std::memcpy(out.data(), "GFVM", 4);
  put<std::uint16_t>(out, 4, protocol_version);
  put<std::uint16_t>(out, 6, static_cast<std::uint16_t>(index));
  put<std::uint32_t>(out, 8, static_cast<std::uint32_t>(n));
  put<std::uint32_t>(out, 12, static_cast<std::uint32_t>(m));
  const Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  for (int k = 0; k < 3; ++k) {
    put<double>(out, 16 + 8 * static_cast<std::size_t>(k), lo[k]);
    put<double>(out, 40 + 8 * static_cast<std::size_t>(k), hi[k]);
  }
  std::vector<float> pos(static_cast<std::size_t>(3 * n)), nor(static_cast<std::size_t>(3 * n));
  for (std::int64_t v = 0; v < n; ++v)
    for (int k = 0; k < 3; ++k) {
      pos[static_cast<std::size_t>(3 * v + k)] = static_cast<float>(V(v, k));
      nor[static_cast<std::size_t>(3 * v + k)] = static_cast<float>(N(v, k));
    }
  std::vector<std::uint32_t> tri(static_cast<std::size_t>(3 * m));
  for (std::int64_t f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) tri[static_cast<std::size_t>(3 * f + k)] = static_cast<std::uint32_t>(F(f, k));
  std::vector<std::uint8_t> fixed(static_cast<std::size_t>(n));
  for (std::int64_t v = 0; v < n; ++v)
    fixed[static_cast<std::size_t>(v)] = model.is_fixed(static_cast<std::int32_t>(v));
  append(out, pos.data(), pos.size());
  append(out, nor.data(), nor.size());
  append(out, tri.data(), tri.size());
  append(out, fixed.data(), fixed.size());
  return out;
}

const std::string& FrameEncoder::encode(Simulator& sim, const SolveReport& r, double extra_us) {
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::MatrixXd& u = sim.displacements();
  const std::int64_t n = u.rows();
  const double umax = u.size() ? u.cwiseAbs().maxCoeff() : 0.0;
  // The scale as the page reads it (float32), so that q * scale is what was quantised.
  const double scale = static_cast<double>(static_cast<float>(umax / 32767.0));
  now_.resize(static_cast<std::size_t>(3 * n));
  for (std::int64_t v = 0; v < n; ++v)
    for (int k = 0; k < 3; ++k)
      now_[static_cast<std::size_t>(3 * v + k)] =
          scale > 0 ? static_cast<std::int16_t>(std::clamp(std::lround(u(v, k) / scale), -32767L, 32767L))
                    : std::int16_t{0};
  const bool unchanged = frame_ > 0 && now_ == last_;
  const double field_us =
      extra_us + std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  message_.assign(frame_header_bytes, '\0');
  std::memcpy(message_.data(), "GFVF", 4);
  put<std::uint16_t>(message_, 4, protocol_version);
  put<std::uint16_t>(message_, 6, unchanged ? frame_unchanged : std::uint16_t{0});
  put<std::uint32_t>(message_, 8, ++frame_);
  put<std::uint32_t>(message_, 12, unchanged ? 0u : static_cast<std::uint32_t>(n));
  for (int k = 0; k < 3; ++k) put<double>(message_, 16 + 8 * static_cast<std::size_t>(k), r.force[k]);
  put<std::uint32_t>(message_, 40, static_cast<std::uint32_t>(r.contact_vertices));
  put<std::uint32_t>(message_, 44, static_cast<std::uint32_t>(r.constraints));
  put<std::int32_t>(message_, 48, r.level);
  put<float>(message_, 52, static_cast<float>(r.microseconds));
  put<float>(message_, 56, static_cast<float>(std::max(0.0, field_us)));
  put<float>(message_, 60, static_cast<float>(send_us_));
  put<float>(message_, 64, static_cast<float>(scale));
  put<std::uint32_t>(message_, 68,
                     (r.degraded ? 1u : 0u) | (r.over_budget ? 2u : 0u) | (r.contact_converged ? 0u : 4u));
  if (!unchanged) {
    append(message_, now_.data(), now_.size());
    last_.swap(now_);
  }
  return message_;
}

}  // namespace gf::view
