#include "gf/cluster/shared_precompute.h"

#include <algorithm>
#include <thread>
#include <utility>

#include <fmt/core.h>

#include "gf/precompute/compressed_part.h"

namespace gf::cluster {

namespace {
constexpr int kPartTag = 17;

// The share of this rank, its parts as MPI messages; options.threads resolved to the node's cores per
// rank.
ProcessShare mpi_share(const MpiSession& mpi, PrecomputeOptions& options) {
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / mpi.ranks_on_node());
  if (options.threads <= 0) options.threads = cores;
  ProcessShare share;
  share.rank = mpi.rank();
  share.ranks = mpi.ranks();
  share.send = [&mpi](CompressedPart&& part) { mpi.send_bytes(encode_part(part), 0, kPartTag); };
  share.receive = [&mpi](int from) {
    return decode_part(mpi.receive_bytes(from, kPartTag), fmt::format("rank {} of {}", from, mpi.ranks()));
  };
  return share;
}

}  // namespace

CompressedPrecomputeResult precompute_compressed_shared(const MpiSession& mpi, formats::MeshFile mesh,
                                                        PrecomputeOptions options,
                                                        StreamedCompressionOptions compression) {
  const ProcessShare share = mpi_share(mpi, options);
  compression.share = &share;
  return precompute_compressed(std::move(mesh), std::move(options), compression);
}

CompressedHierarchyResult precompute_compressed_hierarchy_shared(const MpiSession& mpi, formats::MeshFile mesh,
                                                                 PrecomputeOptions options,
                                                                 StreamedCompressionOptions compression) {
  const ProcessShare share = mpi_share(mpi, options);
  compression.share = &share;
  return precompute_compressed_hierarchy(std::move(mesh), std::move(options), compression);
}

}  // namespace gf::cluster
