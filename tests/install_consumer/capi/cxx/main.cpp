// A C++ program that links only gf::capi: opens a model, presses a sphere of radius 0.5 centred at
// (CX, CY, CZ) into it and prints the force on the tool and the contact count, then reads the
// displacements.
#include <gf/gf.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: capi_cxx_consumer MODEL CX CY CZ  (a sphere of radius 0.5 centred there)\n");
    return 2;
  }
  gf_model* model = nullptr;
  if (gf_model_open(argv[1], &model) != GF_OK) {
    std::fprintf(stderr, "capi_cxx_consumer: %s\n", gf_last_error());
    return 1;
  }
  gf_simulator* sim = nullptr;
  if (gf_simulator_create(model, nullptr, &sim) != GF_OK) {
    std::fprintf(stderr, "capi_cxx_consumer: %s\n", gf_last_error());
    return 1;
  }
  const double tip[3] = {std::atof(argv[2]), std::atof(argv[3]), std::atof(argv[4])};
  gf_probe_result r;
  if (gf_simulator_probe(sim, tip, 0.5, &r) != GF_OK) {
    std::fprintf(stderr, "capi_cxx_consumer: %s\n", gf_simulator_last_error(sim));
    return 1;
  }
  std::vector<double> u(3 * gf_model_num_vertices(model));
  if (gf_simulator_displacements(sim, u.data(), gf_model_num_vertices(model)) != GF_OK) return 1;
  std::printf("force %.17g %.17g %.17g contacts %d\n", r.force[0], r.force[1], r.force[2], r.contact_vertices);
  gf_simulator_destroy(sim);
  gf_model_release(model);
  return r.contact_vertices > 0 ? 0 : 1;
}
