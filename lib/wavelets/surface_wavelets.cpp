#include "gf/wavelets/surface_wavelets.h"

#include <cstring>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

const char* to_string(WaveletScheme s) {
  switch (s) {
    case WaveletScheme::linear:
      return "linear";
    case WaveletScheme::lifted_linear:
      return "lifted-linear";
    case WaveletScheme::butterfly:
      return "butterfly";
    case WaveletScheme::lifted_butterfly:
      return "lifted-butterfly";
  }
  return "?";
}

WaveletScheme wavelet_scheme_from_string(const std::string& s) {
  for (WaveletScheme w :
       {WaveletScheme::linear, WaveletScheme::lifted_linear, WaveletScheme::butterfly, WaveletScheme::lifted_butterfly})
    if (s == to_string(w)) return w;
  throw UsageError(fmt::format("unknown wavelet scheme '{}' (linear, lifted-linear, butterfly, lifted-butterfly)", s));
}

const char* to_string(LiftingIntegrals i) { return i == LiftingIntegrals::refinable ? "refinable" : "geometric"; }

LiftingIntegrals lifting_integrals_from_string(const std::string& s) {
  if (s == "refinable") return LiftingIntegrals::refinable;
  if (s == "geometric") return LiftingIntegrals::geometric;
  throw UsageError(fmt::format("unknown lifting integrals '{}' (refinable, geometric)", s));
}

SurfaceWaveletTransform::SurfaceWaveletTransform(const MultiresMesh& mesh, std::vector<std::int32_t> domain,
                                                 WaveletScheme scheme, LiftingIntegrals integrals)
    : scheme_(scheme), integrals_(integrals), levels_(mesh.levels), domain_(std::move(domain)) {
  const std::int64_t n = mesh.num_vertices();
  const int L = levels_;
  if (static_cast<int>(mesh.level_count.size()) != L + 1 || mesh.level_count.back() != n)
    throw Error(fmt::format("multiresolution mesh: {} level counts for {} levels", mesh.level_count.size(), L));
  local_of_.assign(static_cast<std::size_t>(n), -1);
  level_.resize(domain_.size());
  count_.assign(static_cast<std::size_t>(L) + 1, 0);
  for (std::size_t j = 0; j < domain_.size(); ++j) {
    const std::int32_t v = domain_[j];
    if (v < 0 || v >= n) throw Error(fmt::format("domain vertex {} is not in the mesh ({} vertices)", v, n));
    if (j > 0 && v <= domain_[j - 1])
      throw Error(
          fmt::format("domain vertices must be strictly ascending (coarse to fine): {} after {}", v, domain_[j - 1]));
    local_of_[static_cast<std::size_t>(v)] = static_cast<std::int32_t>(j);
    int l = 0;
    while (v >= mesh.level_count[static_cast<std::size_t>(l)]) ++l;
    level_[j] = static_cast<std::int8_t>(l);
    ++count_[static_cast<std::size_t>(l)];
  }
  for (int l = 1; l <= L; ++l) count_[l] += count_[l - 1];

  // Prediction stencils (§6 step 1), in local indices.
  const std::int64_t n0 = count_[0], nd = size();
  pred_ptr_.assign(1, 0);
  butterfly_.assign(static_cast<std::size_t>(nd - n0), 0);
  const auto in_d = [&](std::int32_t v) { return v >= 0 && local_of_[static_cast<std::size_t>(v)] >= 0; };
  const auto loc = [&](std::int32_t v) { return local_of_[static_cast<std::size_t>(v)]; };
  for (std::int64_t j = n0; j < nd; ++j) {
    const OddStencil& s = mesh.stencil(domain_[static_cast<std::size_t>(j)]);
    const bool bfly = uses_butterfly(scheme_) && s.has_butterfly() && in_d(s.a) && in_d(s.b) && in_d(s.c) &&
                      in_d(s.d) && in_d(s.e) && in_d(s.f) && in_d(s.g) && in_d(s.h);
    if (bfly) {
      butterfly_[static_cast<std::size_t>(j - n0)] = 1;
      ++butterfly_count_;
      const std::int32_t v8[8] = {s.a, s.b, s.c, s.d, s.e, s.f, s.g, s.h};
      const double w8[8] = {0.5, 0.5, 0.125, 0.125, -0.0625, -0.0625, -0.0625, -0.0625};
      for (int k = 0; k < 8; ++k) {
        pred_idx_.push_back(loc(v8[k]));
        pred_w_.push_back(w8[k]);
      }
    } else {
      const int k = int(in_d(s.a)) + int(in_d(s.b));
      for (std::int32_t p : {s.a, s.b})
        if (in_d(p)) {
          pred_idx_.push_back(loc(p));
          pred_w_.push_back(1.0 / k);
        }
    }
    pred_ptr_.push_back(static_cast<std::int64_t>(pred_idx_.size()));
  }

  // Update stencils (§6 step 2): σ_am = I(l+1, m) / (k I(l, a)) for the k parents a of m in D.
  upd_ptr_.assign(1, 0);
  std::vector<std::vector<double>> I(static_cast<std::size_t>(L) + 1);  // I[l][local], l-level integrals
  if (is_lifted(scheme_)) {
    if (integrals_ == LiftingIntegrals::geometric) {
      for (int l = 0; l <= L; ++l) {
        const Eigen::VectorXd a = mesh.nodal_areas(l);
        I[l].resize(static_cast<std::size_t>(count_[l]));
        for (std::int64_t j = 0; j < count_[l]; ++j) I[l][j] = a[domain_[j]];
      }
    } else {
      // Integrals of the transform's own scaling functions: refine down from the finest hat
      // functions through the prediction weights (φ_{l,p} = φ_{l+1,p} + Σ_m c_mp φ_{l+1,m}).
      const Eigen::VectorXd a = mesh.nodal_areas(L);
      I[L].resize(static_cast<std::size_t>(nd));
      for (std::int64_t j = 0; j < nd; ++j) I[L][j] = a[domain_[j]];
      for (int l = L - 1; l >= 0; --l) {
        I[l].assign(I[l + 1].begin(), I[l + 1].begin() + count_[l]);
        for (std::int64_t m = count_[l]; m < count_[l + 1]; ++m)
          for (std::int64_t k = pred_ptr_[m - n0]; k < pred_ptr_[m - n0 + 1]; ++k)
            I[l][pred_idx_[k]] += pred_w_[k] * I[l + 1][m];
      }
    }
  }
  std::vector<Eigen::VectorXd> areas(static_cast<std::size_t>(L) + 1);  // whole-mesh I(l, .), on demand
  const auto geometric_area = [&](int l, std::int32_t v) {
    if (areas[l].size() == 0) areas[l] = mesh.nodal_areas(l);
    return areas[l][v];
  };
  for (std::int64_t j = n0; j < nd; ++j) {
    if (is_lifted(scheme_)) {
      const OddStencil& s = mesh.stencil(domain_[static_cast<std::size_t>(j)]);
      const int l = level_[j] - 1;  // m in M(l)
      const int k = int(in_d(s.a)) + int(in_d(s.b));
      for (std::int32_t p : {s.a, s.b})
        if (in_d(p)) {
          double Ia = I[l][loc(p)], Im = I[l + 1][j];
          if (!(Ia > 0) || !(Im > 0)) {
            // A Butterfly-weighted scaling function with no positive integral (possible only on
            // odd-shaped domains): fall back to the geometric areas for this entry.
            Ia = geometric_area(l, p);
            Im = geometric_area(l + 1, domain_[static_cast<std::size_t>(j)]);
            ++integral_fallbacks_;
          }
          upd_idx_.push_back(loc(p));
          upd_w_.push_back(Im / (k * Ia));
        }
    }
    upd_ptr_.push_back(static_cast<std::int64_t>(upd_idx_.size()));
  }
  // The same updates by parent, level by level (inverse_padded's gather form): parents in the
  // order of their first child, each with its children in ascending order, the order in which the
  // per-child loop applies them.
  gather_level_ptr_.assign(1, 0);
  gather_ptr_.assign(1, 0);
  std::vector<std::int64_t> slot(static_cast<std::size_t>(nd), -1);
  for (int l = 0; l < L; ++l) {
    const std::int64_t first = static_cast<std::int64_t>(gather_parent_.size());
    std::vector<std::vector<std::pair<std::int32_t, double>>> children;
    for (std::int64_t j = count_[l]; j < count_[l + 1]; ++j)
      for (std::int64_t k = upd_ptr_[j - n0]; k < upd_ptr_[j - n0 + 1]; ++k) {
        const std::int32_t a = upd_idx_[static_cast<std::size_t>(k)];
        if (slot[static_cast<std::size_t>(a)] < first) {
          slot[static_cast<std::size_t>(a)] = static_cast<std::int64_t>(gather_parent_.size());
          gather_parent_.push_back(a);
          children.emplace_back();
        }
        children[static_cast<std::size_t>(slot[static_cast<std::size_t>(a)] - first)].emplace_back(
            static_cast<std::int32_t>(j), upd_w_[static_cast<std::size_t>(k)]);
      }
    for (const auto& c : children) {
      for (const auto& [m, w] : c) {
        gather_child_.push_back(m);
        gather_w_.push_back(w);
      }
      gather_ptr_.push_back(static_cast<std::int64_t>(gather_child_.size()));
    }
    gather_level_ptr_.push_back(static_cast<std::int64_t>(gather_parent_.size()));
  }
  // d = x - Σ w x_p: one multiply-add per source; x_a += σ d: one per parent.
  flops_ = 2.0 * static_cast<double>(pred_idx_.size() + upd_idx_.size());
}

std::int32_t SurfaceWaveletTransform::local_index(std::int64_t vertex) const {
  if (vertex < 0 || vertex >= static_cast<std::int64_t>(local_of_.size())) return -1;
  return local_of_[static_cast<std::size_t>(vertex)];
}

StencilRow SurfaceWaveletTransform::prediction(std::int64_t j) const {
  const std::int64_t r = j - count_[0];
  if (r < 0) return {};
  const std::int64_t b = pred_ptr_[r], e = pred_ptr_[r + 1];
  return {pred_idx_.data() + b, pred_w_.data() + b, static_cast<int>(e - b)};
}

StencilRow SurfaceWaveletTransform::update(std::int64_t j) const {
  const std::int64_t r = j - count_[0];
  if (r < 0) return {};
  const std::int64_t b = upd_ptr_[r], e = upd_ptr_[r + 1];
  return {upd_idx_.data() + b, upd_w_.data() + b, static_cast<int>(e - b)};
}

int SurfaceWaveletTransform::parents_in_domain(std::int64_t j) const {
  const std::int64_t r = j - count_[0];
  if (r < 0) return 0;
  if (butterfly_[r]) return 2;
  return static_cast<int>(pred_ptr_[r + 1] - pred_ptr_[r]);
}

bool SurfaceWaveletTransform::uses_butterfly_at(std::int64_t j) const {
  const std::int64_t r = j - count_[0];
  return r >= 0 && butterfly_[r];
}

namespace {
// The prediction of one odd vertex from its stencil entries [begin, end) (docs/algorithms.md §6 step 1):
// Σ_k w_k x_idx(k), per component. The inverse adds back exactly the sum the forward subtracted.
struct Prediction {
  double s0 = 0, s1 = 0, s2 = 0;
};
inline Prediction predict(const double* x, const std::int32_t* idx, const double* w, std::int64_t begin,
                          std::int64_t end) {
  Prediction p;
  for (std::int64_t k = begin; k < end; ++k) {
    const double* xp = x + 3 * static_cast<std::int64_t>(idx[k]);
    p.s0 += w[k] * xp[0];
    p.s1 += w[k] * xp[1];
    p.s2 += w[k] * xp[2];
  }
  return p;
}

// The lifting update of one odd vertex's detail xj into the vertices idx(k), k in [begin, end)
// (§6 step 2): x_idx(k) += w_k xj in the forward transform (Add), -= in the inverse.
template <bool Add>
inline void lift(double* x, const double* xj, const std::int32_t* idx, const double* w, std::int64_t begin,
                 std::int64_t end) {
  for (std::int64_t k = begin; k < end; ++k) {
    double* xa = x + 3 * static_cast<std::int64_t>(idx[k]);
    if constexpr (Add) {
      xa[0] += w[k] * xj[0];
      xa[1] += w[k] * xj[1];
      xa[2] += w[k] * xj[2];
    } else {
      xa[0] -= w[k] * xj[0];
      xa[1] -= w[k] * xj[1];
      xa[2] -= w[k] * xj[2];
    }
  }
}
}  // namespace

// Level step l+1 -> l touches odd locals [count_[l], count_[l+1]): predictions read only level-<=l
// values, which the predict loop never writes, so all details are computed before any update.
void SurfaceWaveletTransform::forward_one(double* x) const {
  const std::int64_t n0 = count_[0];
  const bool lifted = is_lifted(scheme_);
  for (int l = levels_ - 1; l >= 0; --l) {
    const std::int64_t b = count_[l], e = count_[l + 1];
    for (std::int64_t j = b; j < e; ++j) {
      const Prediction p = predict(x, pred_idx_.data(), pred_w_.data(), pred_ptr_[j - n0], pred_ptr_[j - n0 + 1]);
      double* xj = x + 3 * j;
      xj[0] -= p.s0;
      xj[1] -= p.s1;
      xj[2] -= p.s2;
    }
    if (!lifted) continue;
    for (std::int64_t j = b; j < e; ++j)
      lift<true>(x, x + 3 * j, upd_idx_.data(), upd_w_.data(), upd_ptr_[j - n0], upd_ptr_[j - n0 + 1]);
  }
}

void SurfaceWaveletTransform::inverse_to_level(double* x, int level) const {
  if (level < 0 || level > levels_)
    throw Error(fmt::format("wavelet transform: level {} is outside 0..{}", level, levels_));
  inverse_one(x, level);
}

void SurfaceWaveletTransform::inverse_one(double* x, int max_level) const {
  const std::int64_t n0 = count_[0];
  const bool lifted = is_lifted(scheme_);
  for (int l = 0; l < std::min(levels_, max_level); ++l) {
    const std::int64_t b = count_[l], e = count_[l + 1];
    if (lifted)
      for (std::int64_t j = b; j < e; ++j)
        lift<false>(x, x + 3 * j, upd_idx_.data(), upd_w_.data(), upd_ptr_[j - n0], upd_ptr_[j - n0 + 1]);
    for (std::int64_t j = b; j < e; ++j) {
      const Prediction p = predict(x, pred_idx_.data(), pred_w_.data(), pred_ptr_[j - n0], pred_ptr_[j - n0 + 1]);
      double* xj = x + 3 * j;
      xj[0] += p.s0;
      xj[1] += p.s1;
      xj[2] += p.s2;
    }
  }
}

namespace {
// 4 doubles of the padded layout, through references only: a vector type passed or returned by
// value changes the ABI when AVX is off (the sanitizer trees build without -march=native).
typedef double v4d __attribute__((vector_size(32)));
inline void load4(const double* p, v4d& v) { std::memcpy(&v, p, sizeof v); }
inline void store4(double* p, const v4d& v) { std::memcpy(p, &v, sizeof v); }
}  // namespace

void SurfaceWaveletTransform::inverse_padded(double* x4) const {
  const std::int64_t n0 = count_[0];
  const bool lifted = is_lifted(scheme_);
  for (int l = 0; l < levels_; ++l) {
    const std::int64_t b = count_[l], e = count_[l + 1];
    // The update by parent: one load and one store per parent, where by child every update was a
    // read-modify-write of a parent that the previous child had just written.
    if (lifted)
      for (std::int64_t p = gather_level_ptr_[l]; p < gather_level_ptr_[l + 1]; ++p) {
        double* xa = x4 + 4 * static_cast<std::int64_t>(gather_parent_[static_cast<std::size_t>(p)]);
        v4d a, m;
        load4(xa, a);
        for (std::int64_t k = gather_ptr_[p]; k < gather_ptr_[p + 1]; ++k) {
          load4(x4 + 4 * static_cast<std::int64_t>(gather_child_[static_cast<std::size_t>(k)]), m);
          a -= gather_w_[static_cast<std::size_t>(k)] * m;
        }
        store4(xa, a);
      }
    for (std::int64_t j = b; j < e; ++j) {
      v4d acc = {0, 0, 0, 0}, s;
      for (std::int64_t k = pred_ptr_[j - n0]; k < pred_ptr_[j - n0 + 1]; ++k) {
        load4(x4 + 4 * static_cast<std::int64_t>(pred_idx_[static_cast<std::size_t>(k)]), s);
        acc += pred_w_[static_cast<std::size_t>(k)] * s;
      }
      load4(x4 + 4 * j, s);
      store4(x4 + 4 * j, s + acc);
    }
  }
}

void SurfaceWaveletTransform::forward(double* x, std::int64_t columns, std::int64_t stride) const {
  if (stride == 0) stride = rows();
  for (std::int64_t c = 0; c < columns; ++c) forward_one(x + c * stride);
}

void SurfaceWaveletTransform::inverse(double* x, std::int64_t columns, std::int64_t stride) const {
  if (stride == 0) stride = rows();
  for (std::int64_t c = 0; c < columns; ++c) inverse_one(x + c * stride);
}

void SurfaceWaveletTransform::forward(Eigen::Ref<Eigen::MatrixXd> X) const {
  if (X.rows() != rows())
    throw Error(fmt::format("wavelet transform: {} rows for a domain of {} vertices (3 per vertex)", X.rows(), size()));
  forward(X.data(), X.cols(), X.outerStride());
}

void SurfaceWaveletTransform::inverse(Eigen::Ref<Eigen::MatrixXd> X) const {
  if (X.rows() != rows())
    throw Error(fmt::format("wavelet transform: {} rows for a domain of {} vertices (3 per vertex)", X.rows(), size()));
  inverse(X.data(), X.cols(), X.outerStride());
}

}  // namespace gf
