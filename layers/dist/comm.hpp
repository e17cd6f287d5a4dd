#pragma once
// The process group of a data-parallel run (docs/scale-out.md): this rank, the number of ranks, and
// the few collectives training needs, over MPI when meshgrad is built with it (MESHGRAD_MPI) and
// launched by mpirun. A process that was not launched by mpirun is a group of one, and every
// collective is then a copy or nothing, so single-process code needs no branch.
//
// No header includes mpi.h: the MPI calls live in comm.cpp only. Every collective must be called
// by every rank in the same order (MPI's rule); the point-to-point calls match by (source, tag).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "autograd/base/error.hpp"

namespace mg::nn::dist {

// An error every rank of the job has reached together (all ranks throw it after agreeing on it):
// rank 0 reports it and every rank exits with code 1, with no abort.
struct AgreedError : Error {
  using Error::Error;
};

// The rank count and rank that a launcher's environment announces (OpenMPI's OMPI_COMM_WORLD_*,
// MPICH/Hydra's PMI_*): size 1, rank 0 when neither is set.
struct Launch {
  int size = 1, rank = 0;
};
Launch launch_from_env();

// The message when a launcher started `size` ranks but this build has no MPI, else "".
std::string launch_without_mpi_error(const Launch& l, bool have_mpi);

// Whether this build can run as one of several ranks.
bool built_with_mpi();

class Comm {
 public:
  // The process's group. Before init() (or when not launched by mpirun) it is rank 0 of 1.
  static Comm& world();
  // Joins the launcher's group: MPI_Init_thread (funneled: only the thread that calls MPI, outside
  // OpenMP regions) when the environment says mpirun started this process with more than one
  // rank. Throws UsageError when it did but this build has no MPI. Idempotent.
  static void init();
  // MPI_Finalize when init() started MPI; a no-op otherwise. Call once, at a clean exit.
  static void finalize();
  // Ends every rank of the job at once with exit code `code` (MPI_Abort), or exits this process
  // when it is alone; for an error on one rank, which would otherwise leave the others waiting.
  [[noreturn]] void abort(int code);

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool distributed() const { return size_ > 1; }

  void barrier();
  // Root's bytes to every rank.
  void broadcast(void* data, int64_t bytes, int root);
  void broadcast(std::string& s, int root);
  // Every rank's `mine` (all the same length), concatenated in rank order, on every rank.
  std::vector<double> allgather(const std::vector<double>& mine);
  // In place: rank r's segment [offsets[r], offsets[r+1]) of `data` to every rank.
  void allgather_segments(float* data, const std::vector<int64_t>& offsets);
  // Root collects every rank's segment of `data` (gather) or hands each rank its segment (scatter);
  // `data` is the whole array on root and this rank's segment alone elsewhere.
  void gather_segments(float* data, const std::vector<int64_t>& offsets, int root);
  void scatter_segments(float* data, const std::vector<int64_t>& offsets, int root);

  // Non-blocking point-to-point transfers, completed by wait_all(); progress() lets MPI move data
  // of the posted ones while the caller computes.
  void post_send(const float* data, int64_t n, int dest, int tag);
  void post_recv(float* data, int64_t n, int source, int tag);
  void progress();
  void wait_all();

  // The bytes this process has sent through collectives and transfers since it started.
  int64_t bytes_sent() const { return bytes_sent_; }

  ~Comm();

 private:
  Comm();
  struct Requests;
  int rank_ = 0, size_ = 1;
  bool started_mpi_ = false;
  int64_t bytes_sent_ = 0;
  std::unique_ptr<Requests> requests_;
};

}  // namespace mg::nn::dist
