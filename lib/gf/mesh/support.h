// The reference problem's support (docs/algorithms.md §2): which vertices are fixed (Λu, displacement
// specified) and which are free (Λp, traction specified), chosen by predicates on the finest
// positions, as in paper Fig. 4-5 (a model held upright on a rigid support).
//
// Predicate syntax (several --fix flags are united):
//   x<0.1  y>=2.5  z<=-1     half-space on one coordinate (<, <=, >, >=)
//   box:X0,Y0,Z0,X1,Y1,Z1    axis-aligned box, inclusive
//   sphere:CX,CY,CZ,R        ball, inclusive
//   lowest:FRACTION[,AXIS]   the lowest FRACTION of the height along AXIS (x, y or z; default z)
//   highest:FRACTION[,AXIS]  likewise from the top
//   file:PATH                vertex indices (0-based, in gf's coarse-to-fine order), blank or
//                            comma separated, '#' comments
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "gf/mesh/multires_mesh.h"

namespace gf {

struct Support {
  std::vector<std::uint8_t> fixed;      // 1 = fixed (Λu), 0 = free (Λp); per vertex
  std::vector<std::string> predicates;  // as given

  std::int64_t num_fixed() const;
  std::int64_t num_free() const;
  // Domain vertex lists, coarse to fine (ascending index, docs/algorithms.md §0).
  std::vector<std::int32_t> free_domain() const;
  std::vector<std::int32_t> fixed_domain() const;
  // Number of domain vertices in K(l), for l = 0..L (cumulative), and new at each level.
  std::vector<std::int64_t> level_counts(const MultiresMesh& mesh, bool fixed_domain) const;
};

// Evaluates the predicates on the mesh. Throws UsageError for a malformed predicate, Error when
// the result fixes no vertex or every vertex (`name` is the mesh file, for messages).
Support select_support(const MultiresMesh& mesh, const std::vector<std::string>& predicates, const std::string& name);

}  // namespace gf
