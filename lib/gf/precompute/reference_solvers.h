// The direct solver of a model's own discretisation, rebuilt from what its GF file records: the
// BEM on its finest mesh and material, or the FEM on the same tetrahedral mesh (TetGen is
// deterministic for the same surface and switches). For Simulator's reference mode (the ground
// truth of gf-simulate --reference and the benchmarks' baseline). This lives apart from the
// runtime because it links the BEM and FEM backends (TetGen, CHOLMOD).
#pragma once
#include <memory>

#include "gf/core/boundary_conditions.h"
#include "gf/runtime/greens_operator.h"

namespace gf {

// Throws gf::Error for a model computed by another method.
std::shared_ptr<const ReferenceSolver> make_reference_solver(const GreensOperator& model);

}  // namespace gf
