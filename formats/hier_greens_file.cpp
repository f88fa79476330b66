#include "formats/hier_greens_file.h"

#include <cmath>

#include <fmt/core.h>

#include "formats/sparse_block_group.h"
#include "gf/core/error.h"

namespace gf::formats {

const HierLevel& HierGreensFile::at(int l) const {
  if (l < 0 || l >= static_cast<int>(levels.size()))
    throw Error(fmt::format("hierarchical GFs: level {} is outside 0..{} (the levels stored)", l,
                            static_cast<int>(levels.size()) - 1));
  return levels[static_cast<std::size_t>(l)];
}

DomainWavelets domain_wavelets(const HierGreensFile& h) {
  return DomainWavelets(h.greens.mesh.mesh, *h.greens.mesh.support, h.scheme, h.integrals);
}

HierarchicalBasis hierarchical_basis(const HierGreensFile& h) {
  return HierarchicalBasis(h.greens.mesh.mesh, *h.greens.mesh.support, h.filter);
}

namespace {
std::string level_group(int l) { return fmt::format("/hierarchy/level_{}", l); }

const char* storage_name(const HierGreensFile& h) {
  return h.dense ? "dense-float64" : sparse_storage_name(h.quantize_bits);
}
}  // namespace

void write_hier_greens_file(const std::string& path, const HierGreensFile& h, h5::Provenance provenance) {
  provenance.format = hier_greens_format;
  provenance.version = hier_greens_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_greens_groups(w, h.greens, false, false);
  write_wavelet_group(w, h.scheme, h.integrals,
                      h.dense ? "/greens/body_force (W B); the dense levels' xi are NOT transformed"
                              : "/hierarchy/level_*/ (the kept blocks of W Xi[l]), /greens/body_force (W B)");
  const int L = h.greens.mesh.mesh.levels;
  w.create_group("/hierarchy");
  w.attr("/hierarchy", "filter", std::string(to_string(h.filter)));
  w.attr("/hierarchy", "top_level", static_cast<std::int64_t>(h.top_level));
  w.attr("/hierarchy", "num_levels", static_cast<std::int64_t>(h.levels.size()));
  w.attr("/hierarchy", "storage", std::string(storage_name(h)));
  w.attr("/hierarchy", "epsilon", h.epsilon);
  w.attr("/hierarchy", "quantize_bits", static_cast<std::int64_t>(h.quantize_bits));
  if (h.selection != Selection::paper) {  // absent: paper (the files written before it stay the same)
    w.attr("/hierarchy", "selection", std::string(to_string(h.selection)));
    w.attr("/hierarchy", "rms_target", h.rms_target);
  }
  for (const HierLevel& lev : h.levels) {
    const std::string g = level_group(lev.level);
    w.create_group(g);
    w.attr(g, "level", static_cast<std::int64_t>(lev.level));
    w.attr(g, "num_columns", static_cast<std::int64_t>(lev.column_vertices.size()));
    w.write(g + "/column_vertices", lev.column_vertices);
    w.write(g + "/phi_integral", lev.phi_integral.data(),
            h5::Dims{static_cast<std::uint64_t>(lev.phi_integral.size())});
    if (h.dense) {
      w.write(g + "/xi", lev.xi.data(),
              h5::Dims{static_cast<std::uint64_t>(lev.xi.cols()), static_cast<std::uint64_t>(lev.xi.rows())});
    } else {
      write_sparse_block_group(w, g, lev.sparse, h.quantize_bits, lev.quantized, lev.counts, L,
                               StorageAttributes::in_parent);
    }
  }
  w.commit();
}

HierGreensFile read_hier_greens_file(const std::string& path) {
  h5::Reader r(path);
  return read_hier_greens(r);
}

HierGreensFile read_hier_greens(const h5::Reader& r) {
  const std::string& path = r.name();
  const std::string kind = r.format();
  if (kind != hier_greens_format)
    throw Error(fmt::format(
        "{}: is a '{}' file, not a '{}' file: it holds no hierarchy of Green's functions (make one with gf-hier)", path,
        kind, hier_greens_format));
  r.require_format(hier_greens_format, hier_greens_format_version);
  if (!r.exists("/hierarchy"))
    throw Error(fmt::format("{}: no /hierarchy group: the file holds no hierarchy (make one with gf-hier)", path));
  HierGreensFile h;
  h.greens = read_greens_groups(r, false, false);
  if (!r.exists("/wavelet")) throw Error(fmt::format("{}: no /wavelet group", path));
  try {
    h.scheme = wavelet_scheme_from_string(r.attr_string("/wavelet", "scheme"));
    h.integrals = lifting_integrals_from_string(r.attr_string("/wavelet", "lifting_integrals"));
    h.filter = hierarchical_filter_from_string(r.attr_string("/hierarchy", "filter"));
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
  const int L = h.greens.mesh.mesh.levels;
  const std::int64_t top = r.attr_int("/hierarchy", "top_level"), num = r.attr_int("/hierarchy", "num_levels");
  if (top < 0 || top > L || num != top + 1 || top != h.greens.level)
    throw Error(
        fmt::format("{}: /hierarchy top_level {} and num_levels {} do not fit a mesh of {} levels (/greens level {})",
                    path, top, num, L, h.greens.level));
  h.top_level = static_cast<int>(top);
  const std::string storage = r.attr_string("/hierarchy", "storage");
  h.dense = storage == "dense-float64";
  h.epsilon = r.attr_double("/hierarchy", "epsilon");
  if (!(h.epsilon >= 0) || !std::isfinite(h.epsilon))
    throw Error(fmt::format("{}: /hierarchy epsilon is {}", path, h.epsilon));
  h.quantize_bits = static_cast<int>(r.attr_int("/hierarchy", "quantize_bits"));
  if (r.has_attr("/hierarchy", "selection")) {
    const std::string sel = r.attr_string("/hierarchy", "selection");
    if (sel != "paper" && sel != "budget")
      throw Error(fmt::format("{}: /hierarchy selection '{}' (paper or budget)", path, sel));
    h.selection = sel == "paper" ? Selection::paper : Selection::budget;
    h.rms_target = r.attr_double("/hierarchy", "rms_target");
    if (!(h.rms_target >= 0 && h.rms_target < 1))
      throw Error(fmt::format("{}: /hierarchy rms_target {} is not in [0, 1)", path, h.rms_target));
  }
  const bool known_bits = h.quantize_bits == 0 || h.quantize_bits == 8 || h.quantize_bits == 16;
  const char* expected = h.dense ? "dense-float64" : known_bits ? sparse_storage_name(h.quantize_bits) : "";
  if (!known_bits || storage != expected || (h.dense && h.quantize_bits != 0))
    throw Error(fmt::format("{}: /hierarchy storage '{}' with quantize_bits {}", path, storage, h.quantize_bits));

  const HierarchicalBasis H = hierarchical_basis(h);
  const DomainWavelets W = domain_wavelets(h);
  const std::int64_t n = h.greens.mesh.mesh.num_vertices(), nf = h.greens.num_free;
  h.levels.resize(static_cast<std::size_t>(top) + 1);
  for (int l = 0; l <= h.top_level; ++l) {
    HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    lev.level = l;
    const std::string g = level_group(l);
    if (!r.exists(g)) throw Error(fmt::format("{}: no {} group (the hierarchy must hold levels 0..{})", path, g, top));
    lev.column_vertices = r.read<std::int32_t>(g + "/column_vertices");
    if (lev.column_vertices != H.level_vertices(l))
      throw Error(
          fmt::format("{}: {}/column_vertices are not the {} free vertices of level {}", path, g, H.count(l), l));
    const std::int64_t c = static_cast<std::int64_t>(lev.column_vertices.size());
    const auto a = r.read_shape<double>(g + "/phi_integral", {static_cast<std::uint64_t>(c)});
    lev.phi_integral = Eigen::Map<const Eigen::VectorXd>(a.data(), c);
    const Eigen::VectorXd expect = H.integrals(l, h.greens.nodal_area);
    if (!lev.phi_integral.allFinite() ||
        (lev.phi_integral - expect).cwiseAbs().maxCoeff() > 1e-9 * expect.cwiseAbs().maxCoeff())
      throw Error(fmt::format("{}: {}/phi_integral are not the integrals of the {} hierarchical basis", path, g,
                              to_string(h.filter)));
    if (h.dense) {
      const std::vector<double> v =
          r.read_shape<double>(g + "/xi", {static_cast<std::uint64_t>(3 * c), static_cast<std::uint64_t>(3 * n)});
      lev.xi = Eigen::Map<const Eigen::MatrixXd>(v.data(), 3 * n, 3 * c);
      if (!lev.xi.allFinite()) throw Error(fmt::format("{}: {}/xi holds a value that is not finite", path, g));
    } else {
      lev.sparse.scheme = h.scheme;
      lev.sparse.epsilon = r.attr_double(g, "epsilon");
      if (h.selection == Selection::paper && lev.sparse.epsilon != h.epsilon)
        throw Error(fmt::format("{}: {} epsilon {} is not /hierarchy's {}", path, g, lev.sparse.epsilon, h.epsilon));
      if (!(lev.sparse.epsilon >= 0) || !std::isfinite(lev.sparse.epsilon))
        throw Error(fmt::format("{}: {} epsilon is {}", path, g, lev.sparse.epsilon));
      read_sparse_block_group(r, g, SparseBlockShape{n, nf, c, L}, h.quantize_bits, lev.sparse, lev.quantized);
      if (lev.sparse.selection != h.selection || lev.sparse.rms_target != h.rms_target)
        throw Error(fmt::format("{}: {} selection {} (R {}) is not /hierarchy's {} (R {})", path, g,
                                to_string(lev.sparse.selection), lev.sparse.rms_target, to_string(h.selection),
                                h.rms_target));
      lev.counts = count_figures(W, lev.sparse, std::vector<bool>(static_cast<std::size_t>(c), true));
    }
  }
  return h;
}

}  // namespace gf::formats
