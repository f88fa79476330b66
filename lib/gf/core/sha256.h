// SHA-256 digests (hex) of byte strings and files, for the provenance attributes of every file
// the tools write: a later stage can tell which input produced a file.
#pragma once
#include <string>
#include <string_view>

namespace gf {
std::string sha256_hex(std::string_view bytes);
std::string sha256_file_hex(const std::string& path);  // throws gf::Error naming the file
}  // namespace gf
