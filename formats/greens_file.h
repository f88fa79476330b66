// The gf-greens file (formats/gf-greens.md): Green's functions of the reference problem with the
// mesh and support they belong to, the material, and how they were computed.
//
// In memory, as on disk, GF rows are in DOMAIN ORDER: the free vertices (ascending, i.e. coarse
// to fine), then the fixed vertices (ascending); row block r is vertex row_vertices[r]. So the
// free-free block Ξ_ΛpΛp (the one the paper compresses) is the top 3 n_free rows of each column.
// Values are in E-scaled units (tractions and body forces divided by E; see greens_functions.h).
#pragma once
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/hdf5_file.h"
#include "formats/mesh_file.h"
#include "gf/core/greens_functions.h"
#include "gf/core/material.h"
#include "gf/wavelets/hierarchical_greens.h"

namespace gf::formats {

inline constexpr const char* greens_format = "gf-greens";
inline constexpr std::int64_t greens_format_version = 1;

// The discretisation-error estimate of the GFs (formats/gf-greens.md "Error estimate",
// docs/algorithms.md §4 "Error estimate"): relative RMS figures (dimensionless) of the responses to
// smooth loads, Richardson-extrapolated from the same loads solved on levels L - 1 (and L - 2).
struct GreensErrorEstimate {
  int level = 0;           // L, the level whose error is estimated
  int coarsest_level = 0;  // L - 1 or L - 2: the coarsest level solved
  double free_free = 0;    // estimated error of the free vertices' displacements
  double support = 0;      // estimated error of the support's tractions (weak, against level L - 1's hats)
  double change_free_free = 0, change_support = 0;  // the same figures of u_L - u_(L-1) (not extrapolated)
  double order_free_free = 1, order_support = 1;    // the convergence orders p used
  bool order_observed = false;                      // p observed from three levels (else assumed 1)
};

struct GreensFile {
  MeshFile mesh;  // /mesh, /support (support required)
  Material material;
  std::string method = "bem-linear-collocation";
  std::string columns = "free";  // free | all | none | hierarchical (level < L)
  // Constraint level of the columns (formats/gf-greens.md "Hierarchical columns"): -1 or L = the
  // finest (nodal) columns; 0 <= level < L: column q is the hierarchical GF ξ[level, k] of the
  // level-l free vertex k = column_vertices[q] (gf-precompute --level). Read as L when absent.
  int level = -1;
  HierarchicalFilter filter = HierarchicalFilter::linear;  // of the hierarchical basis (level < L only)
  std::string discretisation;                              // JSON: quadrature and solver parameters
  std::vector<std::int32_t> row_vertices;                  // n: domain order
  std::int64_t num_free = 0;                               // rows [0, num_free) are the free domain
  std::vector<std::int32_t> column_vertices;               // c: vertex of each block column
  Eigen::MatrixXd xi;                                      // 3n x 3c, rows in domain order
  Eigen::MatrixXd body_force;                              // 3n x 3 (B), rows in domain order, or empty
  Eigen::Vector3d body_force_origin = Eigen::Vector3d::Zero();
  Eigen::MatrixXd responses;   // 3n x k responses to given right-hand sides, or empty
  Eigen::VectorXd nodal_area;  // n, by vertex index (finest level)
  double rcond_1 = 0;
  std::optional<GreensErrorEstimate> error_estimate;  // /greens/error_estimate, when computed
  // The conditioning check (formats/gf-greens.md): the change of the free-free GFs when the
  // support's rim is freed (NaN: not computed, the attributes are absent) and the rim's size.
  double rim_change = std::numeric_limits<double>::quiet_NaN();
  std::int64_t rim_vertices = 0;
  GreensTimings timings;  // not stored (files stay byte-identical): see --timings-json
  bool float32 = false;   // stored precision of xi / body_force / responses
};

// Free vertices ascending, then fixed vertices ascending.
std::vector<std::int32_t> domain_row_order(const Support& support);
// Reorders the 3-row blocks of `m` from vertex order to the given row order (in place).
void permute_rows_to(const std::vector<std::int32_t>& row_vertices, Eigen::MatrixXd& m);

// Assembles the file's content from a computation (rows reordered to domain order).
GreensFile make_greens_file(MeshFile mesh, GreensFunctions gfs, const std::string& columns, bool float32,
                            const std::string& discretisation);

// The /mesh, /support, /material and /greens groups (formats/gf-greens.md), shared by the kinds
// built on gf-greens. `with_xi` false: no /greens/xi dataset (the sparse kind stores its columns
// elsewhere). Reading checks shapes; `xi_required` false accepts a file without /greens/xi.
void write_greens_groups(h5::Writer& w, const GreensFile& g, bool with_xi, bool with_responses = true);
GreensFile read_greens_groups(const h5::Reader& r, bool read_xi, bool xi_required);

void write_greens_file(const std::string& path, const GreensFile& g, h5::Provenance provenance);
// `read_columns` false: everything but xi (sizes are still checked).
GreensFile read_greens_file(const std::string& path, bool read_columns = true);

}  // namespace gf::formats
