// The Green's functions of a model as the runtime sees them (docs/algorithms.md §3, §5, §8): linear
// combinations of GF columns, evaluated at chosen rows or at every row, from either storage:
//
//   DenseGreensOperator    Ξ as stored in a gf-greens file (float64 or float32 on disk), so
//                          a sum over k columns costs 18 k n flops at every row, 18 k at one row.
//   WaveletGreensOperator  Ξ~ = W Ξ, block-sparse per domain (a gf-sparse-greens file, or a
//                          gf-wavelet-greens file kept whole in float64): sums run in the wavelet
//                          domain over the kept blocks only (paper §5, docs/algorithms.md §8 steps 3
//                          and 6), rows come back by selective reconstruction (§9, step 4) and the
//                          whole field by one inverse transform (step 7).
//
// Hierarchical GFs (docs/algorithms.md §10; a gf-hier-greens file, or a gf-precompute --level file)
// add constraint levels: a column is (level, vertex), ξ[l,k] the response to the traction field
// φ[l,k] of level-l free vertex k; rows are always the finest vertices. Level -1 means the finest
// level stored (top_level()).
//
// Units are E-scaled (greens_functions.h): weights of free columns are tractions / E, the body
// force weight is b / E; results are displacements at free rows and tractions / E at fixed rows.
// Vertices are mesh indices (coarse to fine); rows and columns of the storage are hidden.
#pragma once
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_threshold.h"

namespace gf::h5 {
class Reader;
}
namespace gf::formats {
struct GreensFile;
struct SparseGreensFile;
struct WaveletGreensFile;
struct HierGreensFile;
}  // namespace gf::formats

namespace gf {

// Σ_j ξ_j w_j + B b, built up term by term and kept between calls: adding a term costs one
// column's storage (dense: 3n rows, wavelet: its kept blocks), so a caller that keeps one
// accumulator and adds only what changed gets temporal coherence (paper eq. 11-12) for free.
class GreensAccumulator {
 public:
  virtual ~GreensAccumulator() = default;
  virtual void clear() = 0;
  // Throws gf::Error when `vertex` has no GF column.
  virtual void add(std::int32_t vertex, const Eigen::Vector3d& weight, int level = -1) = 0;
  virtual void add_body_force(const Eigen::Vector3d& b) = 0;  // throws when the model has no B
  // Values at `vertices` (|vertices| x 3), the same at every row as all() but cheaper for few rows.
  virtual void rows(const std::vector<std::int32_t>& vertices, Eigen::Ref<Eigen::MatrixXd> out) = 0;
  virtual Eigen::Vector3d row(std::int32_t vertex) = 0;
  // Every vertex (n x 3, by vertex index).
  virtual void all(Eigen::Ref<Eigen::MatrixXd> out) = 0;
  // Level of detail (paper §9.1): the field at the level-l vertices K(l) = 0..n_l-1 (n_l x 3).
  // Dense storage: the exact values there; wavelet storage: the inverse transform run only up to
  // level l (for lifted schemes these are level-l scaling coefficients, smoothed values).
  virtual void up_to_level(int level, Eigen::Ref<Eigen::MatrixXd> out) = 0;
};

class GreensOperator {
 public:
  virtual ~GreensOperator() = default;

  const MultiresMesh& mesh() const { return mesh_; }
  const Support& support() const { return support_; }
  const Eigen::VectorXd& nodal_area() const { return nodal_area_; }  // finest level, by vertex
  double youngs_modulus() const { return youngs_modulus_; }
  double poisson_ratio() const { return poisson_ratio_; }
  std::int64_t num_vertices() const { return mesh_.num_vertices(); }
  std::string levels_text() const;              // the constraint levels stored, e.g. "0, 1, 2, 3"
  int top_level() const { return top_level_; }  // the finest constraint level stored (L for nodal GFs)
  bool has_level(int level) const {
    level = resolve_level(level);
    return level >= 0 && level < static_cast<int>(column_of_vertex_.size()) && !column_of_vertex_[level].empty();
  }
  int resolve_level(int level) const { return level < 0 ? top_level_ : level; }
  bool has_column(std::int32_t vertex, int level = -1) const {
    level = resolve_level(level);
    return has_level(level) && vertex >= 0 && vertex < num_vertices() && column_of_vertex_[level][vertex] >= 0;
  }
  // ∫φ[l,v] (length^2): the nodal area at the finest level.
  double phi_integral(std::int32_t vertex, int level = -1) const;
  // φ[l,v] at the finest vertices as (vertex, weight) pairs; {(v, 1)} at the finest level.
  void basis_function(std::int32_t vertex, int level, std::vector<std::pair<std::int32_t, double>>& out) const;
  bool is_fixed(std::int32_t vertex) const { return support_.fixed[static_cast<std::size_t>(vertex)] != 0; }
  bool has_body_force() const { return has_body_force_; }
  const std::string& method() const { return method_; }  // how the GFs were computed, e.g. "bem-linear-collocation"
  const std::string& discretisation() const { return discretisation_; }  // the GF file's JSON record of it
  virtual std::string kind() const = 0;                                  // "dense" | "wavelet <scheme> eps <ε>"

  virtual std::unique_ptr<GreensAccumulator> accumulator() const = 0;
  // Block (row vertex r, column vertex c) of Ξ (scaled), for capacitance entries: out(a, b) =
  // block(rows[a], column) for every a, |rows| blocks stacked (3|rows| x 3).
  virtual void column_blocks(std::int32_t column, const std::vector<std::int32_t>& rows,
                             Eigen::Ref<Eigen::MatrixXd> out, int level = -1) const = 0;
  Eigen::Matrix3d block(std::int32_t row, std::int32_t column, int level = -1) const;
  // The same gather with a caller's scratch, for callers on several threads sharing one operator
  // (column_blocks itself serialises the wavelet storage's shared scratch with a lock): make one
  // scratch per caller with column_scratch() (null where none is needed), then this allocates,
  // locks and shares nothing.
  struct ColumnScratch {
    virtual ~ColumnScratch() = default;
  };
  virtual std::unique_ptr<ColumnScratch> column_scratch() const { return nullptr; }
  virtual void column_blocks_with(ColumnScratch* scratch, std::int32_t column, const std::vector<std::int32_t>& rows,
                                  Eigen::Ref<Eigen::MatrixXd> out, int level = -1) const {
    (void)scratch;
    column_blocks(column, rows, out, level);
  }

  // The stored GFs' measured thresholding error (gf/wavelets/near_field.h), for the runtime's error
  // model (gf/runtime/solution_error.h): e_j = ||ξ_j - ξ^_j||_F over the free rows of the column of
  // `vertex` (GF units), and eq. 70 on the free-free block. Exact storage (dense, an untruncated
  // wavelet file) and files written before the record have none: has_error_model() false, zeros.
  bool has_error_model() const { return has_error_model_; }
  double column_error(std::int32_t vertex, int level = -1) const;
  double threshold_rms_error() const { return threshold_rms_error_; }
  std::int64_t num_free() const { return num_free_; }

  // Bytes of GF storage held (for reports).
  virtual std::int64_t storage_bytes() const = 0;
  // Mean number of 3x3 blocks stored per GF column (n for dense; n̄ of eq. 48 for wavelets).
  virtual double blocks_per_column() const = 0;

 protected:
  std::int32_t column_index(std::int32_t vertex, int level) const;  // throws gf::Error when there is none
  // Registers the columns of one level (their vertices; integrals and basis for coarse levels).
  void add_level(int level, const std::vector<std::int32_t>& column_vertices, Eigen::VectorXd phi_integral = {});
  void build_bases(HierarchicalFilter filter);

  MultiresMesh mesh_;
  Support support_;
  Eigen::VectorXd nodal_area_;
  double youngs_modulus_ = 1, poisson_ratio_ = 0.3;
  bool has_body_force_ = false;
  std::string method_, discretisation_;
  std::vector<std::int32_t> row_of_vertex_;  // vertex -> row block in domain order
  std::vector<std::vector<std::int32_t>>
      column_of_vertex_;                       // [level][vertex] -> block column, -1; empty: level not stored
  std::vector<Eigen::VectorXd> phi_integral_;  // [level][column], coarse levels
  std::vector<Eigen::SparseMatrix<double, Eigen::ColMajor>> basis_;  // [level]: H_{l->L}, free locals x columns
  std::vector<std::int32_t> free_domain_;                            // free-domain local -> vertex
  int top_level_ = 0;
  std::int64_t num_free_ = 0;  // rows [0, num_free_) are the free domain
  bool has_error_model_ = false;
  std::vector<Eigen::VectorXd> column_error_;  // [level][column], empty where not recorded
  double threshold_rms_error_ = 0;
};

// Ξ held densely (float64 in memory) from a gf-greens file.
class DenseGreensOperator final : public GreensOperator {
 public:
  explicit DenseGreensOperator(std::shared_ptr<const formats::GreensFile> greens);
  // Every level of a hierarchy stored dense (gf-hier --dense).
  explicit DenseGreensOperator(const formats::HierGreensFile& hierarchy);
  std::string kind() const override { return "dense"; }
  std::unique_ptr<GreensAccumulator> accumulator() const override;
  void column_blocks(std::int32_t column, const std::vector<std::int32_t>& rows, Eigen::Ref<Eigen::MatrixXd> out,
                     int level = -1) const override;
  std::int64_t storage_bytes() const override;
  double blocks_per_column() const override { return static_cast<double>(num_vertices()); }

 private:
  friend class DenseAccumulator;
  const Eigen::MatrixXd& xi(int level) const { return *xi_[static_cast<std::size_t>(level)]; }
  std::vector<std::shared_ptr<const formats::GreensFile>> files_;  // keep the storage alive
  std::vector<const Eigen::MatrixXd*> xi_;                         // [level] -> Ξ[l] (3n x 3c_l, domain rows)
  const Eigen::MatrixXd* body_force_ = nullptr;                    // B (3n x 3), domain rows
};

// Ξ~ = W Ξ as block-sparse columns per domain (float32 or float64 blocks), W the domain wavelets.
class WaveletGreensOperator final : public GreensOperator {
 public:
  // From thresholded, stored blocks (float32 or dequantized).
  explicit WaveletGreensOperator(const formats::SparseGreensFile& sparse);
  // From an unthresholded wavelet file: every block kept, float64 (the exactness reference of
  // the fast summation, docs/algorithms.md §8 last line).
  explicit WaveletGreensOperator(const formats::WaveletGreensFile& wavelet);
  // Every level of a thresholded hierarchy (gf-hier).
  explicit WaveletGreensOperator(const formats::HierGreensFile& hierarchy);
  ~WaveletGreensOperator() override;

  std::string kind() const override;
  std::unique_ptr<GreensAccumulator> accumulator() const override;
  void column_blocks(std::int32_t column, const std::vector<std::int32_t>& rows, Eigen::Ref<Eigen::MatrixXd> out,
                     int level = -1) const override;
  std::unique_ptr<ColumnScratch> column_scratch() const override;
  void column_blocks_with(ColumnScratch* scratch, std::int32_t column, const std::vector<std::int32_t>& rows,
                          Eigen::Ref<Eigen::MatrixXd> out, int level = -1) const override;
  std::int64_t storage_bytes() const override;
  double blocks_per_column() const override;
  WaveletScheme scheme() const { return scheme_; }
  double epsilon() const { return epsilon_; }

  struct Columns;  // block-sparse storage, all rows in domain order
 private:
  friend class WaveletAccumulator;
  void build_transforms(LiftingIntegrals integrals);

  WaveletScheme scheme_ = WaveletScheme::lifted_linear;
  double epsilon_ = 0;
  std::unique_ptr<SurfaceWaveletTransform> free_w_, fixed_w_;
  std::vector<std::unique_ptr<Columns>> columns_;  // [level], null where not stored
  struct Scratch;
  std::unique_ptr<Scratch> scratch_;  // column_blocks', under scratch_mutex_
  std::unique_ptr<std::mutex> scratch_mutex_;
  Eigen::MatrixXd body_force_;  // B~ (3n x 3, domain order), or empty
};

// Reads a model file of any runtime kind (gf-greens, gf-wavelet-greens, gf-sparse-greens).
// Throws gf::Error naming the file for anything else, or a file without GF columns.
std::shared_ptr<const GreensOperator> load_greens_operator(const std::string& path);
std::shared_ptr<const GreensOperator> load_greens_operator(const h5::Reader& reader);  // an open file ('-' too)

}  // namespace gf
