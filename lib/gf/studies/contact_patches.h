// The contact-patch conditioning study (issue 16): how a model's capacitance matrix C = -D^T Ξ D
// (paper eq. 19, docs/algorithms.md §5) and its solution hold up when many ADJACENT finest-level
// vertices are constrained at once, as in large contact, measured against a reference model of the
// same mesh (the dense GFs). Thresholded wavelet GFs (docs/algorithms.md §7) drop the fine-scale
// differences between neighbouring columns that keep C regular; this shows by how much.
//
// Patches. From a seed vertex (by default the free vertex farthest along a direction: the poke
// point), a breadth-first search over the finest mesh's edges through free vertices with a GF
// column orders the vertices (neighbours by index: deterministic); the patch of size s is the first
// s of that order, so the patches are nested and each is edge-connected. Each patch is constrained
// twice: full 3-D constraints (m = 3s) and normal-only constraints along the undeformed vertex
// normals (m = s, as frictionless contact does). The prescribed displacement is a uniform push of
// the patch along its mean outward normal n̄, inwards by `push` x the bounding-box diagonal:
// ū_i = -δ n̄ (full) or n_i·ū_i = -δ n_i·n̄ (normal-only). For each model:
//   C       formed from the operator's blocks (GreensOperator::column_blocks, as the runtime forms
//           it; paper eq. 19), cond_1(C) = ||C||_1 ||C^-1||_1 from a LAPACK LU of C itself (so it
//           is known beyond the runtime's refusal; inf when exactly singular), and its extreme
//           singular values (cond_2 = σ_max / σ_min);
//   refusal whether CapacitanceMatrix (default options: the runtime's verdict) refuses the set,
//           and its message;
//   solve   g = C^-1 (D^T v0 - ū) with v0 = 0 (no loads): the runtime's solve when it accepts the
//           set, else the LU of C (an unguarded solve, what a solve below a weaker refusal would
//           answer); then the traction at each constrained vertex t_i = D_i g_i (E-scaled), the
//           total force Σ a_i t_i E (a_i the nodal area) and the displacement field u = Ξ D g at
//           every free vertex (the accumulator: fast summation on wavelet models).
// Errors of the model against the reference (both solved the same way):
//   relative Frobenius: ||x - x_ref||_F / ||x_ref||_F over the constrained vertices' tractions, or
//                       over every free vertex's displacement;
//   relative max:       max_i |x_i - x_ref,i| / max_i |x_ref,i| (vector 2-norms per vertex);
//   force:              |F - F_ref| / |F_ref|;
//   capacitance:        ||C - C_ref||_1 / ||C_ref||_1.
//
// Sphere (sphere_contacts > 0): a rigid sphere of radius `sphere_radius` x the diagonal pressed
// along the seed's inward normal (centre p + n (R - d) at depth d, as scripts/paper/poke.py) by
// Simulator's frictionless active set (contact_solver.h, default options: at most 60 rounds), without
// a time budget. The depths are chosen on the reference: starting at `sphere_first_depth` x the
// diagonal, each frame scales the depth by 1.1 x the ratio of contact vertices still needed (between
// 1.1x and 1.6x: steps small enough for the warm-started active set) until at least
// `sphere_contacts` vertices touch, for at most `sphere_max_frames` frames and no deeper than the
// radius; the model replays the same depths (after a refused frame from no contact, so that each
// frame's verdict is its own). Per frame: the contacts and active-set rounds of each,
// whether the model's solve was refused, degraded or left unconverged, and the relative errors
// (as above) of its displacements at the free vertices and of its total force against the reference.
//
// Units: lengths as the mesh's; cond and errors are ratios.
#pragma once
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/runtime/greens_operator.h"

namespace gf {

struct ContactPatchOptions {
  std::vector<std::int64_t> sizes{10, 100, 500};         // patch sizes s (>= 1), in any order
  std::int32_t seed_vertex = -1;                         // -1: the free vertex farthest along `direction`
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // non-zero
  double push = 1e-3;                                    // the patch's push, x the bounding-box diagonal (> 0)
  std::int64_t sphere_contacts = 0;                      // 0: no sphere run
  double sphere_radius = 0.25;                           // x the diagonal (> 0)
  double sphere_first_depth = 0.002;                     // x the diagonal (> 0)
  int sphere_max_frames = 30;                            // >= 1
  std::string model_name = "model", reference_name = "reference";  // for messages
};

struct PatchOnModel {
  double cond_1 = std::numeric_limits<double>::infinity();  // from C; inf: exactly singular
  double sigma_min = 0, sigma_max = 0;                      // singular values of C
  bool refused = false;                                     // by CapacitanceMatrix (default options)
  std::string refusal;                                      // its message
  bool solved = false;                                      // a finite solution exists (runtime or LU)
  Eigen::Vector3d force = Eigen::Vector3d::Zero();          // physical (pressure x length²)
  // The runtime's error model where it accepted the set (gf/runtime/solution_error.h): the predicted
  // relative force error, and whether it is above 3x the GFs' RMS error (0 / false on exact GFs).
  double predicted_error = 0;
  bool inaccurate = false;
};

struct PatchCase {
  std::int64_t vertices = 0, scalars = 0;  // s, m
  bool normal_only = false;
  PatchOnModel model, reference;
  // Errors of the model's solution against the reference's (NaN when either was not solved).
  double capacitance_error_1 = std::numeric_limits<double>::quiet_NaN();
  double traction_error_fro = std::numeric_limits<double>::quiet_NaN();
  double traction_error_max = std::numeric_limits<double>::quiet_NaN();
  double displacement_error_fro = std::numeric_limits<double>::quiet_NaN();
  double displacement_error_max = std::numeric_limits<double>::quiet_NaN();
  double force_error = std::numeric_limits<double>::quiet_NaN();
};

struct SphereFrame {
  double depth = 0;  // x the diagonal
  std::int64_t contacts = 0, reference_contacts = 0;
  int rounds = 0, reference_rounds = 0;  // active-set rounds
  bool converged = false, reference_converged = false;
  bool refused = false;  // the model's solve threw (the message in `refusal`)
  std::string refusal;
  bool degraded = false;       // solved below the finest level, or moved coarser as ill-conditioned
  double predicted_error = 0;  // the solve's SolveReport::predicted_error and inaccurate
  bool inaccurate = false;
  double displacement_error_fro = std::numeric_limits<double>::quiet_NaN();
  double displacement_error_max = std::numeric_limits<double>::quiet_NaN();
  double force_error = std::numeric_limits<double>::quiet_NaN();
};

struct SphereContactRun {
  double radius = 0;  // x the diagonal
  std::int64_t target_contacts = 0;
  bool reached = false;     // the reference's last frame has at least target_contacts
  bool all_finest = false;  // every frame of the model solved at the finest level: no refusal, no degradation
  std::vector<SphereFrame> frames;
};

struct ContactPatchStudy {
  std::string model_name, reference_name;  // the options' names
  std::int32_t seed_vertex = -1;
  double diagonal = 0;              // bounding-box diagonal (length units)
  std::vector<std::int32_t> order;  // the breadth-first order, as long as the largest patch
  std::vector<PatchCase> cases;     // by size (ascending), full then normal-only
  bool has_sphere = false;
  SphereContactRun sphere;
};

// The free vertex with a GF column farthest along `direction` (the lowest index among equals).
// Throws gf::Error when there is none.
std::int32_t farthest_free_along(const GreensOperator& model, const Eigen::Vector3d& direction);

// The first `count` vertices of the breadth-first order from `seed` over the finest mesh's edges,
// through free vertices with a GF column (neighbours visited by ascending index). Throws gf::Error
// (naming `name`) when `seed` is not such a vertex or fewer than `count` are connected to it.
std::vector<std::int32_t> adjacent_patch(const GreensOperator& model, std::int32_t seed, std::int64_t count,
                                         const std::string& name = "model");

// cond_1 = ||C||_1 ||C^-1||_1 of a square matrix by a LAPACK LU (inf when exactly singular).
double condition_1(const Eigen::MatrixXd& C);

// "+x", "-x", "+y", "-y", "+z" or "-z" as a unit vector; throws gf::UsageError otherwise.
Eigen::Vector3d axis_direction(const std::string& spec);

// The study of `model` against `reference`. Throws gf::UsageError for options out of range and
// gf::Error naming both models when their meshes or supports differ, or naming the model when a
// size is larger than the free vertices connected to the seed (or the seed is not free).
ContactPatchStudy study_contact_patches(std::shared_ptr<const GreensOperator> model,
                                        std::shared_ptr<const GreensOperator> reference,
                                        const ContactPatchOptions& options);

// One CSV row per patch case (header first; the sphere run is in the JSON only) and one JSON
// object (one line; keys in formats/gf-sparse-greens.md, "gf-stats --contact-patches"). Non-finite
// numbers are empty (CSV) or null (JSON).
std::string contact_patches_csv(const ContactPatchStudy& s);
std::string contact_patches_json(const ContactPatchStudy& s);

}  // namespace gf
