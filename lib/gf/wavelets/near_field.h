// What a thresholded GF must keep so that contact on it stays solvable, and what it records so that
// the runtime can tell when an answer is not (docs/algorithms.md §7, "The near field and the error
// model").
//
// Thresholding (eq. 31-33) drops the small fine-level coefficients of each column. Near the column's
// own vertex those coefficients are what tells the responses of neighbouring vertices apart: without
// them, the capacitance matrix C = -D^T Ξ D of adjacent constraints loses exactly the differences
// that make it regular (on Dragon 3 at ε = 0.05, 100 adjacent normal constraints are singular to
// working precision). The near field keeps, in every column j, every free-row wavelet block of the vertices
// within `rings` edge hops (finest mesh) of j's vertex, whatever its size: a few blocks per column,
// stored and summed like any other kept block, so fast summation stays proportional to the kept
// blocks and nothing changes in the runtime's storage.
//
// The error model is measured, not assumed: for every block column j the thresholding error
// e_j = ||ξ_j - ξ^_j||_F over the free rows (ξ^ = W^-1 of the kept blocks; in the GFs' own E-scaled
// units, formats/gf-greens.md), and eq. 70-71 on the free-free block, all computed
// exactly from the untruncated wavelet columns at threshold time. The runtime's error model
// (gf/runtime/solution_error.h) turns them into the predicted error of a solve.
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gf/mesh/multires_mesh.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf {

struct ThresholdErrorModel {
  int near_field_rings = 0;            // rings kept whole around each column's vertex (0: none)
  std::int64_t near_field_blocks = 0;  // blocks kept only because they are in a near field
  Eigen::VectorXd column_error;        // c: e_j = ||ξ_j - ξ^_j||_F over the free rows (GF units)
  double rms_error = 0;                // eq. 70 on the free-free block, against the untruncated columns
  double max_error = 0;                // eq. 71 on the free-free block
  bool present() const { return column_error.size() > 0; }
};

// Free-domain local rows (ascending) of the vertices within `rings` edge hops of `vertex` on the
// finest mesh, `vertex` included when it is free. `rings` >= 0.
std::vector<std::int32_t> near_field_rows(const MultiresMesh& mesh, const SurfaceWaveletTransform& free_domain,
                                          std::int32_t vertex, int rings);

// Adds to S.free, in every block column j, the blocks of near_field_rows(column_vertices[j], rings)
// that the threshold dropped (rings = 0: none, the vertex alone is not a near field), taken from `wavelet_xi` (3n x 3c,
// domain order, the untruncated wavelet columns the threshold saw) and rounded to float32 like every kept block;
// updates S.free_stats. Returns the number of blocks added. Throws gf::Error on a shape mismatch and gf::UsageError for
// rings < 0.
std::int64_t keep_near_field(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_xi,
                             const MultiresMesh& mesh, const std::vector<std::int32_t>& column_vertices, int rings,
                             SparseGreens& S);

// The errors of the kept blocks S.free against the untruncated `wavelet_xi` (3n x 3c, domain order):
// e_j per block column, and eq. 70-71 over the columns with free_column[j]. One column in memory at
// a time. The result's near_field_* are left 0.
// The same a batch of columns at a time: `wavelet_xi` and S hold the batch's block columns; each
// column's e_j goes to column_error (one per block column of S), and eq. 70-71's sums to `sums`
// (columns added in ascending order give threshold_error_model()'s bits).
void add_threshold_errors(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_xi,
                          const SparseGreens& S, const std::vector<bool>& free_column, ColumnErrorSums& sums,
                          Eigen::Ref<Eigen::VectorXd> column_error);

ThresholdErrorModel threshold_error_model(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_xi,
                                          const SparseGreens& S, const std::vector<bool>& free_column);

}  // namespace gf
