#include "gf/fem/fem_greens_functions.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include <fmt/core.h>
#include <Eigen/SparseCholesky>

#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/fem/fem_assembly.h"
#include "gf/fem/fem_dirichlet.h"

namespace gf {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void check_support(const std::vector<std::uint8_t>& fixed, int n, const std::string& name) {
  if (fixed.size() != static_cast<std::size_t>(n))
    throw Error(fmt::format("{}: support has {} fixed/free flags for {} vertices", name, fixed.size(), n));
  if (std::none_of(fixed.begin(), fixed.end(), [](std::uint8_t f) { return f != 0; }))
    throw Error(
        fmt::format("{}: no vertex is fixed; the reference problem needs at least one fixed vertex, otherwise "
                    "rigid motions are free and the stiffness matrix is singular",
                    name));
}

// The FEM reference problem on one mesh: matrices, constraints, factorisation.
class FemProblem {
 public:
  FemProblem(const TetMesh& mesh, const std::vector<std::uint8_t>& fixed, const std::vector<Matrix6d>& D,
             const std::vector<int>& material, double scale, const std::string& name)
      : mesh_(mesh), fixed_(fixed) {
    const int n = mesh.num_surface_vertices;
    K_ = assemble_stiffness(mesh, D, material, scale);
    S_ = surface_load_matrix(mesh);
    Tt_ = surface_vertex_transfer(mesh).transpose();  // n x N: column a = the hats node a carries
    body_ = body_load_vector(mesh);
    TriMesh s;
    s.V = mesh.nodes.topRows(n);
    s.F = mesh.surface_faces;
    const Eigen::SparseMatrix<double> M = boundary_mass_matrix(s);
    fixed_pos_.assign(static_cast<std::size_t>(n), -1);
    for (int i = 0; i < n; ++i)
      if (fixed[static_cast<std::size_t>(i)]) {
        fixed_pos_[static_cast<std::size_t>(i)] = static_cast<int>(fixed_list_.size());
        fixed_list_.push_back(i);
      }
    std::vector<Eigen::Triplet<double>> t;
    for (int j = 0; j < M.outerSize(); ++j)
      for (Eigen::SparseMatrix<double>::InnerIterator it(M, j); it; ++it) {
        const int pi = fixed_pos_[static_cast<std::size_t>(it.row())], pj = fixed_pos_[static_cast<std::size_t>(j)];
        if (pi >= 0 && pj >= 0) t.emplace_back(pi, pj, it.value());
      }
    Eigen::SparseMatrix<double> Mff(static_cast<Eigen::Index>(fixed_list_.size()),
                                    static_cast<Eigen::Index>(fixed_list_.size()));
    Mff.setFromTriplets(t.begin(), t.end());
    mff_.compute(Mff);
    if (mff_.info() != Eigen::Success)
      throw Error(fmt::format("{}: the boundary mass matrix of the support is singular", name));
    constrained_node_ = fem_constrained_nodes(mesh, fixed);
  }

  // Eliminates the constrained dofs and factors K_UU (CHOLMOD).
  void factor(const std::string& name) {
    std::vector<std::uint8_t> dof_flag(static_cast<std::size_t>(3 * mesh_.num_nodes()));
    for (int a = 0; a < mesh_.num_nodes(); ++a)
      for (int c = 0; c < 3; ++c)
        dof_flag[static_cast<std::size_t>(3 * a + c)] = constrained_node_[static_cast<std::size_t>(a)];
    const std::string what = name + ": the reduced stiffness matrix";
    solver_ = std::make_unique<DirichletSolver>(K_, dof_flag, what.c_str());
  }

  const DirichletSolver& solver() const { return *solver_; }
  const Eigen::SparseMatrix<double>& stiffness() const { return K_; }

  // Responses (3n x k) to specified values vbar (3n x k, vertex order; tractions at free,
  // displacements at fixed vertices) plus extra nodal loads (3N x k, or empty).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& vbar, const Eigen::MatrixXd& extra_load) const {
    const int n = mesh_.num_surface_vertices, N = mesh_.num_nodes();
    const Eigen::Index k = vbar.size() ? vbar.cols() : extra_load.cols();
    Eigen::MatrixXd f = extra_load.size() ? extra_load : Eigen::MatrixXd::Zero(3 * N, k);
    const auto& D = solver_->constrained_dofs();
    Eigen::MatrixXd ubar;
    if (vbar.size()) {
      for (int j = 0; j < n; ++j) {
        if (fixed_[static_cast<std::size_t>(j)]) continue;
        for (int ax = 0; ax < 3; ++ax) {
          const auto row = vbar.row(3 * j + ax);
          if (row.isZero(0)) continue;
          for (Eigen::SparseMatrix<double>::InnerIterator it(S_, j); it; ++it)
            f.row(3 * it.row() + ax) += it.value() * row;
        }
      }
      ubar.setZero(static_cast<Eigen::Index>(D.size()), k);
      for (std::size_t r = 0; r < D.size(); ++r) {
        const Eigen::Index a = D[r] / 3, ax = D[r] % 3;
        for (Eigen::SparseMatrix<double>::InnerIterator it(Tt_, a); it; ++it)
          ubar.row(static_cast<Eigen::Index>(r)) += it.value() * vbar.row(3 * it.row() + ax);
      }
    }
    Eigen::MatrixXd u, reactions;
    solver_->solve(f, ubar, u, reactions);
    Eigen::MatrixXd out(3 * n, k);
    for (int i = 0; i < n; ++i)
      if (!fixed_[static_cast<std::size_t>(i)]) out.middleRows(3 * i, 3) = u.middleRows(3 * i, 3);
    // Support tractions: Tᵀ r on the fixed vertices, then M_ff p_f = Tᵀ r per axis.
    const Eigen::Index nf = static_cast<Eigen::Index>(fixed_list_.size());
    for (int ax = 0; ax < 3; ++ax) {
      Eigen::MatrixXd rt = Eigen::MatrixXd::Zero(nf, k);
      for (std::size_t r = 0; r < D.size(); ++r) {
        if (D[r] % 3 != ax) continue;
        for (Eigen::SparseMatrix<double>::InnerIterator it(Tt_, D[r] / 3); it; ++it) {
          const int p = fixed_pos_[static_cast<std::size_t>(it.row())];
          if (p >= 0) rt.row(p) += it.value() * reactions.row(static_cast<Eigen::Index>(r));
        }
      }
      const Eigen::MatrixXd p = mff_.solve(rt);
      for (Eigen::Index q = 0; q < nf; ++q) out.row(3 * fixed_list_[static_cast<std::size_t>(q)] + ax) = p.row(q);
    }
    return out;
  }

  Eigen::MatrixXd body_force_load() const {
    Eigen::MatrixXd f = Eigen::MatrixXd::Zero(3 * mesh_.num_nodes(), 3);
    for (int a = 0; a < mesh_.num_nodes(); ++a)
      for (int c = 0; c < 3; ++c) f(3 * a + c, c) = body_[a];
    return f;
  }

 private:
  const TetMesh& mesh_;
  std::vector<std::uint8_t> fixed_;
  Eigen::SparseMatrix<double> K_, S_, Tt_;
  Eigen::VectorXd body_;
  std::vector<int> fixed_pos_, fixed_list_;
  std::vector<std::uint8_t> constrained_node_;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> mff_;
  std::unique_ptr<DirichletSolver> solver_;
};

}  // namespace

std::string fem_method_name(int order) { return order == 2 ? "fem-quadratic-tet" : "fem-linear-tet"; }

std::vector<std::uint8_t> fem_constrained_nodes(const TetMesh& mesh, const std::vector<std::uint8_t>& fixed) {
  std::vector<std::uint8_t> c(static_cast<std::size_t>(mesh.num_nodes()), 0);
  for (int i = 0; i < mesh.num_surface_vertices; ++i)
    c[static_cast<std::size_t>(i)] = fixed[static_cast<std::size_t>(i)];
  if (mesh.order == 2)
    for (int f = 0; f < mesh.surface_faces.rows(); ++f)
      for (int e = 0; e < 3; ++e)
        if (fixed[static_cast<std::size_t>(mesh.surface_faces(f, e))] &&
            fixed[static_cast<std::size_t>(mesh.surface_faces(f, (e + 1) % 3))])
          c[static_cast<std::size_t>(mesh.surface_face_mid[static_cast<std::size_t>(f)][static_cast<std::size_t>(e)])] =
              1;
  return c;
}

FemGreensFunctions compute_fem_greens_functions(const TriMesh& surface, const std::vector<std::uint8_t>& fixed,
                                                const Material& reference, const GreensRequest& request,
                                                const FemGreensOptions& options) {
  validate_material(reference, options.name);
  validate_tet_options(options.tets, options.name);
  check_support(fixed, surface.num_vertices(), options.name);
  const auto t0 = std::chrono::steady_clock::now();
  const TetMesh mesh = tetrahedralise(surface, options.tets, options.name);
  const double mesh_seconds = seconds_since(t0);
  FemGreensFunctions out = compute_fem_greens_functions(mesh, fixed, reference, request, options);
  out.stats.mesh_seconds = mesh_seconds;
  out.gfs.timings.assembly_seconds += mesh_seconds;
  return out;
}

FemGreensFunctions compute_fem_greens_functions(const TetMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                                const Material& reference, const GreensRequest& request,
                                                const FemGreensOptions& options) {
  validate_material(reference, options.name);
  const int n = mesh.num_surface_vertices;
  check_support(fixed, n, options.name);
  if (request.specified.size() > 0 && request.specified.rows() != 3 * n)
    throw Error(
        fmt::format("specified values: {} rows, expected 3 x {} vertices = {}", request.specified.rows(), n, 3 * n));
  if (options.block_columns < 1) throw UsageError("FEM Green's functions: block_columns must be >= 1");
  set_blas_threads(options.blas_threads);

  MaterialLayout layout = options.materials;
  if (options.use_reference_as_base)
    layout.base = isotropic_material(reference.youngs_modulus, reference.poisson_ratio);
  validate_fem_material(layout.base, options.name + " (base material)");
  for (const MaterialRegion& r : layout.regions)
    validate_fem_material(r.material, options.name + " (region " + r.region + ")");

  FemGreensFunctions out;
  FemStatistics& st = out.stats;
  st.order = mesh.order;
  st.tets = mesh.num_tets();
  st.nodes = mesh.num_nodes();
  st.surface_vertices = n;
  st.dofs = 3 * static_cast<std::int64_t>(mesh.num_nodes());
  st.quality = tet_quality(mesh);

  auto t0 = std::chrono::steady_clock::now();
  const std::vector<int> material = element_materials(mesh, layout);
  std::vector<Matrix6d> D;
  for (int m = 0; m < layout.num_materials(); ++m) {
    D.push_back(layout.material(m).elasticity());
    st.material_descriptions.push_back(
        (m == 0 ? std::string("base") : layout.regions[static_cast<std::size_t>(m - 1)].region) + ": " +
        layout.material(m).describe());
  }
  st.tets_per_material.assign(D.size(), 0);
  for (int m : material) ++st.tets_per_material[static_cast<std::size_t>(m)];
  // E-scaled units: moduli divided by the reference E (greens_functions.h).
  FemProblem problem(mesh, fixed, D, material, 1.0 / reference.youngs_modulus, options.name);
  GreensFunctions& g = out.gfs;
  g.timings.assembly_seconds = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  problem.factor(options.name);
  g.timings.factor_seconds = seconds_since(t0);
  const SparseCholesky& chol = problem.solver().cholesky();
  st.constrained_dofs = static_cast<std::int64_t>(problem.solver().constrained_dofs().size());
  st.stiffness_nonzeros = problem.stiffness().nonZeros();
  st.factor_nonzeros = chol.factor_nonzeros();
  st.factor_flops = chol.factor_flops();
  st.factor_peak_bytes = chol.peak_bytes();
  st.ordering = chol.ordering();

  g.material = reference;
  g.rcond_1 = chol.rcond();
  for (int j = 0; j < n; ++j)
    if (request.columns == GreensColumns::all_nodes ||
        (request.columns == GreensColumns::free_nodes && !fixed[static_cast<std::size_t>(j)]))
      g.column_nodes.push_back(j);
  const std::int64_t cols =
      3 * static_cast<std::int64_t>(g.column_nodes.size()) + request.specified.cols() + (request.body_force ? 3 : 0);
  const std::int64_t block = std::min<std::int64_t>(options.block_columns, std::max<std::int64_t>(cols, 1));
  st.predicted_bytes =
      st.factor_peak_bytes + 3 * n * cols * 8 + 5 * st.dofs * block * 8 * 2 + problem.stiffness().nonZeros() * 12 * 2;
  if (options.max_memory_bytes > 0 && st.predicted_bytes > options.max_memory_bytes)
    throw Error(fmt::format(
        "{}: the FEM precomputation needs about {:.2f} GB (factor {:.2f} GB, Green's functions "
        "{:.2f} GB), more than the {:.2f} GB allowed",
        options.name, static_cast<double>(st.predicted_bytes) / 1e9, static_cast<double>(st.factor_peak_bytes) / 1e9,
        static_cast<double>(3 * n * cols * 8) / 1e9, static_cast<double>(options.max_memory_bytes) / 1e9));
  t0 = std::chrono::steady_clock::now();
  const Eigen::Index m3 = 3 * static_cast<Eigen::Index>(n);
  const Eigen::Index nc = 3 * static_cast<Eigen::Index>(g.column_nodes.size());
  g.xi.resize(m3, nc);
  std::unique_ptr<Progress> bar;
  if (!options.progress_label.empty())
    bar = std::make_unique<Progress>(options.progress_label, static_cast<std::size_t>(nc));
  // Column blocks in parallel, one BLAS thread each: the triangular solves of a 3D factor have
  // small supernodes, and narrow blocks that stay in cache beat threaded BLAS on wide ones
  // (measured, 2562 vertices: 32 columns x 2 workers 3x faster than 256 columns x 2 BLAS threads).
  const int workers = std::max(
      1, options.solve_threads > 0 ? options.solve_threads : static_cast<int>(std::thread::hardware_concurrency()));
  set_blas_threads(1);
  std::atomic<Eigen::Index> next{0}, done{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&](int id) {
    try {
      while (true) {
        const Eigen::Index c0 = next.fetch_add(block);
        if (c0 >= nc) break;
        const Eigen::Index k = std::min<Eigen::Index>(block, nc - c0);
        Eigen::MatrixXd vbar = Eigen::MatrixXd::Zero(m3, k);
        for (Eigen::Index c = 0; c < k; ++c)
          vbar(3 * g.column_nodes[static_cast<std::size_t>((c0 + c) / 3)] + (c0 + c) % 3, c) = 1.0;
        g.xi.middleCols(c0, k) = problem.solve(vbar, Eigen::MatrixXd());
        const Eigen::Index finished = done.fetch_add(k) + k;
        if (bar && id == 0) bar->update(static_cast<std::size_t>(finished));
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      next = nc;
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
  work(0);
  for (std::thread& t : pool) t.join();
  set_blas_threads(options.blas_threads);
  if (failure) std::rethrow_exception(failure);
  if (bar) bar->finish();
  if (request.specified.size() > 0) {
    g.responses.resize(m3, request.specified.cols());
    for (Eigen::Index c0 = 0; c0 < request.specified.cols(); c0 += block) {
      const Eigen::Index k = std::min<Eigen::Index>(block, request.specified.cols() - c0);
      g.responses.middleCols(c0, k) = problem.solve(request.specified.middleCols(c0, k), Eigen::MatrixXd());
    }
  }
  if (request.body_force) {
    g.body_force_origin = vertex_centroid(TriMesh{mesh.nodes.topRows(n), mesh.surface_faces});
    g.body_force = problem.solve(Eigen::MatrixXd(), problem.body_force_load());
  }
  g.timings.solve_seconds = seconds_since(t0);
  detail(
      "FEM Green's functions ({}): {} tetrahedra, {} nodes, {} dofs ({} constrained); nnz(L) {} ({} ordering); "
      "{} columns; assembly {:.2f} s, factor {:.2f} s, solve {:.2f} s",
      fem_method_name(mesh.order), st.tets, st.nodes, st.dofs, st.constrained_dofs, st.factor_nonzeros, st.ordering, nc,
      g.timings.assembly_seconds, g.timings.factor_seconds, g.timings.solve_seconds);
  return out;
}

}  // namespace gf
