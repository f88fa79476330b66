#include "gf/cluster/mpi_session.h"

#include <algorithm>
#include <cstdint>

#include <fmt/core.h>
#include <mpi.h>

#include "gf/core/error.h"

namespace gf::cluster {

namespace {
constexpr std::int64_t kPiece = std::int64_t{1} << 30;  // bytes per MPI call

void check(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(rc, text, &length);
  throw Error(fmt::format("MPI: {} failed: {}", what, std::string(text, static_cast<std::size_t>(length))));
}
}  // namespace

MpiSession::MpiSession(int& argc, char**& argv) {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (initialised) throw Error("MPI: initialised twice (one MpiSession per process)");
  int provided = 0;
  check(MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  // Errors come back as codes (check() turns them into gf::Error), not as an abort inside MPI.
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
  check(MPI_Comm_size(MPI_COMM_WORLD, &ranks_), "MPI_Comm_size");
  MPI_Comm node;
  check(MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &node), "MPI_Comm_split_type");
  check(MPI_Comm_size(node, &ranks_on_node_), "MPI_Comm_size");
  MPI_Comm_free(&node);
}

MpiSession::~MpiSession() { MPI_Finalize(); }

void MpiSession::send_bytes(const std::vector<std::byte>& bytes, int to, int tag) const {
  const auto size = static_cast<std::int64_t>(bytes.size());
  check(MPI_Send(&size, 1, MPI_INT64_T, to, tag, MPI_COMM_WORLD), "MPI_Send");
  for (std::int64_t at = 0; at < size; at += kPiece) {
    const int n = static_cast<int>(std::min(kPiece, size - at));
    check(MPI_Send(bytes.data() + at, n, MPI_BYTE, to, tag, MPI_COMM_WORLD), "MPI_Send");
  }
}

std::vector<std::byte> MpiSession::receive_bytes(int from, int tag) const {
  std::int64_t size = 0;
  check(MPI_Recv(&size, 1, MPI_INT64_T, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "MPI_Recv");
  if (size < 0) throw Error(fmt::format("MPI: rank {} announced a message of {} bytes", from, size));
  std::vector<std::byte> bytes(static_cast<std::size_t>(size));
  for (std::int64_t at = 0; at < size; at += kPiece) {
    const int n = static_cast<int>(std::min(kPiece, size - at));
    check(MPI_Recv(bytes.data() + at, n, MPI_BYTE, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "MPI_Recv");
  }
  return bytes;
}

void MpiSession::abort(int code) const {
  MPI_Abort(MPI_COMM_WORLD, code);
  std::abort();  // MPI_Abort does not return; this keeps [[noreturn]] true if it did
}

}  // namespace gf::cluster
