// The C API (gf/gf.h) over gf::Simulator: handles, status codes and messages; nothing of the
// simulation itself lives here.
#include "gf/gf.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <string>

#include <sys/stat.h>

#include "gf/core/error.h"
#include "gf/core/version.h"
#include "gf/runtime/contact_solver.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

struct gf_model {
  std::shared_ptr<const gf::GreensOperator> op;
  Eigen::MatrixXd normals;  // n x 3, as the contact solver computes them
};

struct gf_simulator {
  std::shared_ptr<const gf::GreensOperator> op;
  std::unique_ptr<gf::Simulator> sim;
  gf::Obstacle sphere;
  char message[512] = {0};  // the last failing call's, "" after a success
};

namespace {

thread_local char g_last_error[512] = {0};

void copy_message(char* to, std::size_t size, const char* what) {
  std::size_t len = std::strlen(what);
  if (len >= size) len = size - 1;
  std::memcpy(to, what, len);
  to[len] = 0;
}

gf_status fail_thread(gf_status status, const char* what) {
  copy_message(g_last_error, sizeof g_last_error, what);
  return status;
}

gf_status fail(gf_simulator* sim, gf_status status, const char* what) {
  if (!sim) return fail_thread(status, what);
  copy_message(sim->message, sizeof sim->message, what);
  return status;
}

// Maps what a C++ call threw to a status; the message is kept by `sink`.
template <class Sink>
gf_status from_exception(Sink&& sink) {
  try {
    throw;
  } catch (const gf::CapacityError& e) {
    return sink(GF_ERROR_CAPACITY, e.what());
  } catch (const std::bad_alloc&) {
    return sink(GF_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (const gf::Error& e) {
    const char* what = e.what();
    const bool singular = std::strstr(what, "singular") || std::strstr(what, "ill-conditioned");
    return sink(singular ? GF_ERROR_SINGULAR : GF_ERROR_INTERNAL, what);
  } catch (const std::exception& e) {
    return sink(GF_ERROR_INTERNAL, e.what());
  } catch (...) {
    return sink(GF_ERROR_INTERNAL, "unknown error");
  }
}

bool finite3(const double* x) { return std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]); }

}  // namespace

extern "C" {

const char* gf_status_string(gf_status status) {
  switch (status) {
    case GF_OK:
      return "ok";
    case GF_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case GF_ERROR_IO:
      return "cannot read the file";
    case GF_ERROR_FORMAT:
      return "not a gf model";
    case GF_ERROR_CAPACITY:
      return "capacity exceeded";
    case GF_ERROR_SINGULAR:
      return "singular constraint set";
    case GF_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case GF_ERROR_INTERNAL:
      return "internal error";
  }
  return "unknown status";
}

const char* gf_version(void) { return GF_VERSION_STRING; }

const char* gf_last_error(void) { return g_last_error; }

gf_status gf_model_open(const char* path, gf_model** out) {
  if (!out) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_model_open: out is NULL");
  *out = nullptr;
  if (!path) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_model_open: path is NULL");
  // I/O problems are told apart from format problems before the HDF5 reader sees the file.
  struct stat st;
  if (::stat(path, &st) != 0 || !S_ISREG(st.st_mode)) {
    const std::string m = std::string(path) + ": no such file (or not a regular file)";
    return fail_thread(GF_ERROR_IO, m.c_str());
  }
  if (std::FILE* f = std::fopen(path, "rb")) {
    std::fclose(f);
  } else {
    const std::string m = std::string(path) + ": cannot be opened for reading";
    return fail_thread(GF_ERROR_IO, m.c_str());
  }
  try {
    auto model = std::make_unique<gf_model>();
    model->op = gf::load_greens_operator(std::string(path));  // the loader gf-simulate uses: every storage
    const gf::ContactSolver geometry(model->op);
    model->normals = geometry.vertex_normals();
    *out = model.release();
    g_last_error[0] = 0;
    return GF_OK;
  } catch (...) {
    return from_exception([&](gf_status s, const char* what) {
      // A file that opens but does not read as a model is a format problem, whatever threw.
      const std::string m =
          std::strncmp(what, path, std::strlen(path)) == 0 ? std::string(what) : std::string(path) + ": " + what;
      return fail_thread(s == GF_ERROR_OUT_OF_MEMORY ? s : GF_ERROR_FORMAT, m.c_str());
    });
  }
}

void gf_model_release(gf_model* model) { delete model; }

size_t gf_model_num_vertices(const gf_model* model) {
  return model ? static_cast<size_t>(model->op->num_vertices()) : 0;
}

gf_status gf_model_rest_positions(const gf_model* model, double* out, size_t n_vertices) {
  if (!model || !out) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_model_rest_positions: a NULL pointer");
  const std::int64_t n = model->op->num_vertices();
  if (n_vertices != static_cast<size_t>(n))
    return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_model_rest_positions: n_vertices is not the model's");
  const auto& V = model->op->mesh().V;
  for (std::int64_t v = 0; v < n; ++v)
    for (int a = 0; a < 3; ++a) out[3 * v + a] = V(v, a);
  return GF_OK;
}

gf_status gf_model_vertex_normals(const gf_model* model, double* out, size_t n_vertices) {
  if (!model || !out) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_model_vertex_normals: a NULL pointer");
  const std::int64_t n = model->op->num_vertices();
  if (n_vertices != static_cast<size_t>(n))
    return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_model_vertex_normals: n_vertices is not the model's");
  for (std::int64_t v = 0; v < n; ++v)
    for (int a = 0; a < 3; ++a) out[3 * v + a] = model->normals(v, a);
  return GF_OK;
}

void gf_simulator_options_init(gf_simulator_options* options) {
  if (!options) return;
  options->struct_size = sizeof(gf_simulator_options);
  options->max_constraints = 256;
  options->max_contact_vertices = 256;
  options->max_contact_iterations = 60;
  options->contact_tolerance = 1e-9;
}

gf_status gf_simulator_create(const gf_model* model, const gf_simulator_options* options, gf_simulator** out) {
  if (!out) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_simulator_create: out is NULL");
  *out = nullptr;
  if (!model) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_simulator_create: model is NULL");
  gf_simulator_options o;
  gf_simulator_options_init(&o);
  if (options) {
    if (options->struct_size < sizeof(gf_simulator_options))
      return fail_thread(GF_ERROR_INVALID_ARGUMENT,
                         "gf_simulator_create: options.struct_size is too small (call gf_simulator_options_init)");
    o = *options;
  }
  if (o.max_constraints < 1 || o.max_contact_vertices < 1 || o.max_contact_vertices > o.max_constraints)
    return fail_thread(GF_ERROR_INVALID_ARGUMENT,
                       "gf_simulator_create: need 1 <= max_contact_vertices <= max_constraints");
  if (o.max_contact_iterations < 1 || !(o.contact_tolerance >= 0) || !std::isfinite(o.contact_tolerance))
    return fail_thread(GF_ERROR_INVALID_ARGUMENT,
                       "gf_simulator_create: max_contact_iterations must be >= 1 and contact_tolerance finite, >= 0");
  try {
    auto s = std::make_unique<gf_simulator>();
    s->op = model->op;
    gf::SimulatorOptions so;
    so.max_constraints = o.max_constraints;
    so.max_contact_vertices = o.max_contact_vertices;
    so.max_contact_iterations = o.max_contact_iterations;
    so.contact_tolerance = o.contact_tolerance;
    so.local_contact = true;
    so.capacitance.cache_bytes = 0;  // the cache copies factorisations: it allocates
    so.flops_per_us = 1000;          // no calibration run (degradation is off without a budget)
    s->sim = std::make_unique<gf::Simulator>(s->op, so);
    s->sphere.kind = gf::Obstacle::Kind::sphere;
    *out = s.release();
    g_last_error[0] = 0;
    return GF_OK;
  } catch (...) {
    return from_exception([](gf_status st, const char* what) { return fail_thread(st, what); });
  }
}

void gf_simulator_destroy(gf_simulator* sim) { delete sim; }

const char* gf_simulator_last_error(const gf_simulator* sim) { return sim ? sim->message : g_last_error; }

gf_status gf_simulator_probe(gf_simulator* sim, const double tip[3], double radius, gf_probe_result* result) {
  if (!sim) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_simulator_probe: sim is NULL");
  if (!tip || !result) return fail(sim, GF_ERROR_INVALID_ARGUMENT, "gf_simulator_probe: tip or result is NULL");
  if (!finite3(tip) || !(radius > 0) || !std::isfinite(radius))
    return fail(sim, GF_ERROR_INVALID_ARGUMENT,
                "gf_simulator_probe: the tip must be finite and the radius a finite number > 0");
  try {
    sim->sphere.center = Eigen::Vector3d(tip[0], tip[1], tip[2]);
    sim->sphere.radius = radius;
    sim->sim->set_obstacle(sim->sphere);
    const gf::SolveReport& r = sim->sim->solve();
    for (int a = 0; a < 3; ++a) result->force[a] = -r.force[a];  // on the tool
    // The proxy: the contact vertex whose rest position is nearest the tip.
    const std::vector<gf::Constraint>& contact = sim->sim->contact_constraints();
    const auto& V = sim->op->mesh().V;
    std::int32_t proxy = -1;
    double best = INFINITY;
    for (const gf::Constraint& c : contact) {
      const double d = (V.row(c.vertex).transpose() - sim->sphere.center).squaredNorm();
      if (d < best) {
        best = d;
        proxy = c.vertex;
      }
    }
    result->proxy_vertex = proxy;
    result->level = contact.empty() ? -1 : sim->op->top_level();
    result->contact_vertices = static_cast<int32_t>(r.contact_vertices);
    result->iterations = r.contact_iterations;
    result->converged = r.contact_converged ? 1 : 0;
    result->max_penetration = r.max_penetration;
    result->microseconds = r.microseconds;
    sim->message[0] = 0;
    return GF_OK;
  } catch (...) {
    return from_exception([sim](gf_status st, const char* what) { return fail(sim, st, what); });
  }
}

gf_status gf_simulator_release_probe(gf_simulator* sim) {
  if (!sim) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_simulator_release_probe: sim is NULL");
  try {
    sim->sim->set_obstacle(gf::Obstacle{});
    sim->sim->solve();
    sim->message[0] = 0;
    return GF_OK;
  } catch (...) {
    return from_exception([sim](gf_status st, const char* what) { return fail(sim, st, what); });
  }
}

gf_status gf_simulator_displacements(gf_simulator* sim, double* out, size_t n_vertices) {
  if (!sim) return fail_thread(GF_ERROR_INVALID_ARGUMENT, "gf_simulator_displacements: sim is NULL");
  if (!out) return fail(sim, GF_ERROR_INVALID_ARGUMENT, "gf_simulator_displacements: out is NULL");
  const std::int64_t n = sim->op->num_vertices();
  if (n_vertices != static_cast<size_t>(n))
    return fail(sim, GF_ERROR_INVALID_ARGUMENT, "gf_simulator_displacements: n_vertices is not the model's");
  try {
    const Eigen::MatrixXd& u = sim->sim->displacements();
    for (std::int64_t v = 0; v < n; ++v)
      for (int a = 0; a < 3; ++a) out[3 * v + a] = u(v, a);
    sim->message[0] = 0;
    return GF_OK;
  } catch (...) {
    return from_exception([sim](gf_status st, const char* what) { return fail(sim, st, what); });
  }
}

}  // extern "C"
