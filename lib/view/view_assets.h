// The page and the three.js files it loads, embedded in the library at build time
// (lib/view/embed_assets.cmake writes them into a generated source), so that an installed gf-view
// needs neither the source tree nor the network.
#pragma once
#include <cstddef>
#include <string_view>
#include <vector>

namespace gf::view {

struct EmbeddedFile {
  std::string_view path;  // the HTTP path, e.g. "/index.html"
  std::string_view type;  // its Content-Type
  const unsigned char* data;
  std::size_t size;
};

const std::vector<EmbeddedFile>& embedded_files();

}  // namespace gf::view
