// MPI for gf's tools in the GF_MPI=ON build (CMakePresets.json: mpi; docs/cluster.md): gf-precompute
// under `mpirun -np R` shares a run's GF block columns among the R processes of MPI_COMM_WORLD.
//
// One MpiSession per process, made first in main() and destroyed last: it initialises MPI (one
// thread calls MPI, MPI_THREAD_FUNNELED) and finalises it. A process that fails while others wait
// for it calls abort(), so that the whole job ends (mpirun reports the exit code) instead of hanging.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

namespace gf::cluster {

class MpiSession {
 public:
  // Throws gf::Error when MPI cannot be initialised or was initialised already.
  MpiSession(int& argc, char**& argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  int rank() const { return rank_; }
  int ranks() const { return ranks_; }
  bool is_root() const { return rank_ == 0; }
  // The processes that run on this one's node (MPI_COMM_TYPE_SHARED): the cores they share.
  int ranks_on_node() const { return ranks_on_node_; }

  // Point-to-point messages of any size (sent in pieces of at most 1 GiB: MPI counts are int).
  // Throws gf::Error when MPI reports a failure.
  void send_bytes(const std::vector<std::byte>& bytes, int to, int tag) const;
  std::vector<std::byte> receive_bytes(int from, int tag) const;

  // Ends every process of the job with `code` (MPI_Abort); does not return.
  [[noreturn]] void abort(int code) const;

 private:
  int rank_ = 0, ranks_ = 1, ranks_on_node_ = 1;
};

}  // namespace gf::cluster
