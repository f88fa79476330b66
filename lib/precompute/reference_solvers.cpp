#include "gf/precompute/reference_solvers.h"

#include <string>

#include <fmt/core.h>

#include "gf/bem/bem_reference_solver.h"
#include "gf/core/error.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/fem_reference_solver.h"
#include "gf/fem/tet_mesh.h"
#include "gf/precompute/discretisation.h"

namespace gf {

std::shared_ptr<const ReferenceSolver> make_reference_solver(const GreensOperator& model) {
  if (model.method().rfind("bem", 0) == 0)
    return std::make_shared<BemReferenceSolver>(model.mesh().finest_mesh(),
                                                Material{model.youngs_modulus(), model.poisson_ratio()});
  if (model.method().rfind("fem", 0) == 0) {
    // The same tetrahedral mesh again (TetGen is deterministic for the same surface and switches),
    // homogeneous isotropic material only: the regions are recorded as text, not re-read.
    const FemDiscretisation d = read_fem_discretisation(model.discretisation(), "the FEM model");
    if (!is_homogeneous_isotropic(d, model.youngs_modulus(), model.poisson_ratio()))
      throw Error(
          "--reference on FEM models supports a homogeneous isotropic material only (this model records another)");
    TetMeshOptions tets = d.tets;
    tets.order = model.method() == "fem-quadratic-tet" ? 2 : 1;
    MaterialLayout layout;
    layout.base = isotropic_material(model.youngs_modulus(), model.poisson_ratio());
    return std::make_shared<FemReferenceSolver>(model.mesh().finest_mesh(), tets, layout, "model");
  }
  throw Error(fmt::format("no direct solver for models computed by '{}'", model.method()));
}

}  // namespace gf
