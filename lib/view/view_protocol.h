// The binary messages of gf-view's WebSocket (formats/view.md): the model message, sent once when
// a connection opens, and a frame after every solve. Little-endian throughout (the page reads them
// with DataView(…, true) and typed arrays); the layouts are the spec's, field for field.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

namespace gf::view {

inline constexpr int protocol_version = 1;
inline constexpr std::size_t frame_header_bytes = 72;
inline constexpr std::size_t model_header_bytes = 64;
inline constexpr std::uint16_t frame_unchanged = 1;  // flags bit 0: no displacements follow, the last ones hold

double bounding_box_diagonal(const GreensOperator& model);

// "GFVM": the finest mesh's rest positions (float32, n x 3), area-weighted unit vertex normals
// (float32, n x 3), triangles (uint32, m x 3, counter-clockwise from outside), fixed flags (uint8, n).
std::string encode_model_message(const GreensOperator& model, int index);

// "GFVF" frames of one connection: numbers them, quantises the displacements to int16 with a
// per-frame scale (|error| <= scale / 2 = max|u| / 65534), and sends no displacements when the
// quantised field equals the last one sent.
class FrameEncoder {
 public:
  // `extra_us`: what the command took beyond the solve (parsing, formatting the reply), µs; the
  // field's evaluation and quantisation are timed here and added (the header's field time).
  // Returns the message (valid until the next call).
  const std::string& encode(Simulator& sim, const SolveReport& report, double extra_us);
  void sent(double us) { send_us_ = us; }  // the last frame's write time, reported in the next frame

 private:
  std::string message_;
  std::vector<std::int16_t> last_, now_;
  std::uint32_t frame_ = 0;
  double send_us_ = 0;
};

}  // namespace gf::view
