// A program outside the project that links only gf::runtime: it loads a model (any GF file),
// presses a rigid sphere into its top and prints the contact force, as `probe sphere` + `solve`
// would in gf-simulate --stream (formats/stream.md), with the same 17 significant digits.
#include <gf/runtime/greens_operator.h>
#include <gf/runtime/simulator.h>
#include <cstdio>
#include <exception>

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: runtime_consumer MODEL CX CY CZ  (a sphere of radius 0.5 centred there)\n");
    return 2;
  }
  try {
    gf::Simulator sim(gf::load_greens_operator(argv[1]));
    gf::Obstacle sphere;
    sphere.kind = gf::Obstacle::Kind::sphere;
    sphere.radius = 0.5;
    sphere.center = Eigen::Vector3d(std::stod(argv[2]), std::stod(argv[3]), std::stod(argv[4]));
    sim.set_obstacle(sphere);
    const gf::SolveReport r = sim.solve();
    std::printf("force %.17g %.17g %.17g contacts %lld\n", r.force.x(), r.force.y(), r.force.z(),
                static_cast<long long>(r.contact_vertices));
    return r.contact_vertices > 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "runtime_consumer: %s\n", e.what());
    return 1;
  }
}
