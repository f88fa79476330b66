// gf-precompute's streamed compression over the processes of an MPI job (the GF_MPI=ON build;
// docs/cluster.md): precompute_compressed() (or its hierarchy) with a ProcessShare (gf/precompute/precompute.h) whose
// parts travel as MPI messages (encode_part). Every rank reads the same mesh, assembles and factors
// the system itself (dense LU or H-LU: the factor must fit on each node), solves and compresses its
// contiguous share of the block columns; rank 0 receives the others' parts in rank order, absorbs
// them and returns the model, which equals the one-process run's bit for bit.
#pragma once
#include "gf/cluster/mpi_session.h"
#include "gf/precompute/precompute.h"

namespace gf::cluster {

// On rank 0: the whole result, as precompute_compressed() gives it (its timings are rank 0's own). On
// other ranks: an empty model (only rank 0 writes). options.threads = 0 (assembly, LAPACK and solve
// threads) becomes the cores per rank of the node (hardware threads / ranks on the node, at least 1),
// so that ranks do not oversubscribe the cores they share. Throws as
// precompute_compressed(); a rank that throws should end the job (MpiSession::abort), since rank 0
// would wait for its part.
CompressedPrecomputeResult precompute_compressed_shared(const MpiSession& mpi, formats::MeshFile mesh,
                                                        PrecomputeOptions options,
                                                        StreamedCompressionOptions compression);
// The same for precompute_compressed_hierarchy() (gf-precompute --hierarchy, with --finest-output and
// --sample-errors): every level's columns shared, rank 0 returning the whole result.
CompressedHierarchyResult precompute_compressed_hierarchy_shared(const MpiSession& mpi, formats::MeshFile mesh,
                                                                 PrecomputeOptions options,
                                                                 StreamedCompressionOptions compression);

}  // namespace gf::cluster
