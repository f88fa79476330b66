// The `/threshold_error` group of gf-sparse-greens (formats/gf-sparse-greens.md): the near field
// kept and the measured thresholding error of every column (gf/wavelets/near_field.h), which the
// runtime's error model reads.
#pragma once
#include <cstdint>
#include <string>

#include "formats/hdf5_file.h"
#include "gf/wavelets/near_field.h"

namespace gf::formats {

inline constexpr const char* threshold_error_group = "/threshold_error";

void write_threshold_error_group(h5::Writer& w, const ThresholdErrorModel& m);
// Reads the group when the file has it (else returns a model that is not present()); `columns` is
// the file's block column count. Throws gf::Error naming the file for a wrong shape or a negative
// or non-finite error.
ThresholdErrorModel read_threshold_error_group(const h5::Reader& r, std::int64_t columns);

}  // namespace gf::formats
