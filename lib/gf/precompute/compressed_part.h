// One process's part of a shared streamed compression (gf/precompute/precompute.h ProcessShare) as
// bytes, so that any transport (MPI messages in gf::cluster) can carry it: the kept blocks, their
// counts, the error terms, the solves' figures and the drawn columns, every number in its own bits.
//
// Layout (little-endian, as the machines that run gf are): a magic "gf-part1", then each field in
// declaration order; a vector is its element count (int64) followed by its elements; a matrix its
// rows and columns (int64) followed by its column-major values. The layout is private to one run
// (every rank runs the same build), not a file format.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "gf/precompute/precompute.h"

namespace gf {

std::vector<std::byte> encode_part(const CompressedPart& part);
// Throws gf::Error naming `from` (the sender, for the message) for bytes that are not a whole part
// of this layout: a wrong magic, a truncated or overlong message, or a count beyond the message.
CompressedPart decode_part(const std::vector<std::byte>& bytes, const std::string& from);

}  // namespace gf
