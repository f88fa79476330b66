#include "formats/threshold_error_group.h"

#include <cmath>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf::formats {

void write_threshold_error_group(h5::Writer& w, const ThresholdErrorModel& m) {
  const std::string g = threshold_error_group;
  w.create_group(g);
  w.write(g + "/column_error",
          std::vector<double>(m.column_error.data(), m.column_error.data() + m.column_error.size()));
  w.attr(g, "near_field_rings", static_cast<std::int64_t>(m.near_field_rings));
  w.attr(g, "near_field_blocks", m.near_field_blocks);
  w.attr(g, "rms_error", m.rms_error);
  w.attr(g, "max_error", m.max_error);
}

ThresholdErrorModel read_threshold_error_group(const h5::Reader& r, std::int64_t columns) {
  ThresholdErrorModel m;
  const std::string g = threshold_error_group;
  if (!r.exists(g)) return m;
  const std::vector<double> e = r.read_shape<double>(g + "/column_error", {static_cast<std::uint64_t>(columns)});
  m.column_error = Eigen::Map<const Eigen::VectorXd>(e.data(), static_cast<Eigen::Index>(e.size()));
  for (double x : e)
    if (!(x >= 0) || !std::isfinite(x))
      throw Error(fmt::format("{}: {}/column_error holds {}, not a finite error >= 0", r.name(), g, x));
  m.near_field_rings = static_cast<int>(r.attr_int(g, "near_field_rings"));
  m.near_field_blocks = r.attr_int(g, "near_field_blocks");
  m.rms_error = r.attr_double(g, "rms_error");
  m.max_error = r.attr_double(g, "max_error");
  if (m.near_field_rings < 0 || m.near_field_blocks < 0 || !(m.rms_error >= 0) || !(m.max_error >= 0))
    throw Error(fmt::format("{}: {} has a negative or undefined figure", r.name(), g));
  return m;
}

}  // namespace gf::formats
