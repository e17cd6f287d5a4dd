#include "layers/dist/comm.hpp"

#include <algorithm>
#include <climits>
#include <cstdlib>
#include <cstring>

#include "autograd/base/error.hpp"

#ifdef MESHGRAD_HAVE_MPI
#include <mpi.h>
#endif

namespace mg::nn::dist {

namespace {

int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  return (end && *end == 0 && x >= 0 && x <= INT_MAX) ? int(x) : fallback;
}

[[maybe_unused]] int count_of(int64_t n, const char* what) {
  if (n < 0 || n > INT_MAX) throw Error(msg("dist: ", what, " of ", n, " elements exceeds MPI's int count"));
  return int(n);
}

#ifdef MESHGRAD_HAVE_MPI
void check(int rc, const char* call) {
  if (rc == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, text, &len);
  throw Error(msg("dist: ", call, " failed: ", std::string(text, size_t(len))));
}

// Counts and displacements of the segments [offsets[r], offsets[r+1]) for the v-collectives.
void segments(const std::vector<int64_t>& offsets, int size, std::vector<int>& counts, std::vector<int>& displs) {
  if (int(offsets.size()) != size + 1)
    throw Error(msg("dist: ", offsets.size(), " segment offsets for ", size, " ranks"));
  counts.resize(size_t(size));
  displs.resize(size_t(size));
  for (int r = 0; r < size; ++r) {
    counts[size_t(r)] = count_of(offsets[size_t(r) + 1] - offsets[size_t(r)], "a segment");
    displs[size_t(r)] = count_of(offsets[size_t(r)], "a segment offset");
  }
}
#endif

}  // namespace

Launch launch_from_env() {
  Launch l;
  l.size = env_int("OMPI_COMM_WORLD_SIZE", env_int("PMI_SIZE", 1));
  l.rank = env_int("OMPI_COMM_WORLD_RANK", env_int("PMI_RANK", 0));
  return l;
}

std::string launch_without_mpi_error(const Launch& l, bool have_mpi) {
  if (have_mpi || l.size <= 1) return "";
  return msg("this meshgrad was built without MPI (MESHGRAD_MPI off or libopenmpi-dev missing at configure time), "
             "so it cannot train as rank ",
             l.rank, " of the ", l.size,
             " that mpirun started; rebuild with libopenmpi-dev installed, or run one process without mpirun");
}

bool built_with_mpi() {
#ifdef MESHGRAD_HAVE_MPI
  return true;
#else
  return false;
#endif
}

#ifdef MESHGRAD_HAVE_MPI
struct Comm::Requests {
  std::vector<MPI_Request> pending;
};
#else
struct Comm::Requests {};
#endif

Comm::Comm() : requests_(std::make_unique<Requests>()) {}
Comm::~Comm() = default;

Comm& Comm::world() {
  static Comm c;
  return c;
}

void Comm::init() {
  Comm& c = world();
  if (c.started_mpi_) return;
  const Launch l = launch_from_env();
  const std::string err = launch_without_mpi_error(l, built_with_mpi());
  if (!err.empty()) throw UsageError(err);
  if (l.size <= 1) return;
#ifdef MESHGRAD_HAVE_MPI
  int provided = 0;
  check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  c.started_mpi_ = true;
  // Errors come back as codes and become exceptions naming the call (then the rank aborts the job).
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  check(MPI_Comm_rank(MPI_COMM_WORLD, &c.rank_), "MPI_Comm_rank");
  check(MPI_Comm_size(MPI_COMM_WORLD, &c.size_), "MPI_Comm_size");
#endif
}

void Comm::finalize() {
  Comm& c = world();
  if (!c.started_mpi_) return;
#ifdef MESHGRAD_HAVE_MPI
  MPI_Finalize();
#endif
  c.started_mpi_ = false;
  c.rank_ = 0;
  c.size_ = 1;
}

void Comm::abort(int code) {
#ifdef MESHGRAD_HAVE_MPI
  if (started_mpi_) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

void Comm::barrier() {
#ifdef MESHGRAD_HAVE_MPI
  if (distributed()) check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier");
#endif
}

void Comm::broadcast(void* data, int64_t bytes, int root) {
#ifdef MESHGRAD_HAVE_MPI
  if (!distributed()) return;
  constexpr int64_t kPiece = int64_t(1) << 30;  // MPI counts are int: large buffers go in pieces
  auto* p = static_cast<char*>(data);
  for (int64_t at = 0; at < bytes; at += kPiece) {
    const int n = int(std::min(kPiece, bytes - at));
    check(MPI_Bcast(p + at, n, MPI_BYTE, root, MPI_COMM_WORLD), "MPI_Bcast");
    if (rank_ == root) bytes_sent_ += int64_t(n) * (size_ - 1);
  }
#else
  (void)data, (void)bytes, (void)root;
#endif
}

void Comm::broadcast(std::string& s, int root) {
  if (!distributed()) return;
  int64_t n = int64_t(s.size());
  broadcast(&n, sizeof n, root);
  s.resize(size_t(n));
  broadcast(s.data(), n, root);
}

std::vector<double> Comm::allgather(const std::vector<double>& mine) {
  if (!distributed()) return mine;
  std::vector<double> all(mine.size() * size_t(size_));
#ifdef MESHGRAD_HAVE_MPI
  const int n = count_of(int64_t(mine.size()), "an allgather");
  check(MPI_Allgather(mine.data(), n, MPI_DOUBLE, all.data(), n, MPI_DOUBLE, MPI_COMM_WORLD), "MPI_Allgather");
  bytes_sent_ += int64_t(mine.size() * sizeof(double)) * (size_ - 1);
#endif
  return all;
}

void Comm::allgather_segments(float* data, const std::vector<int64_t>& offsets) {
#ifdef MESHGRAD_HAVE_MPI
  if (!distributed()) return;
  std::vector<int> counts, displs;
  segments(offsets, size_, counts, displs);
  check(
      MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, data, counts.data(), displs.data(), MPI_FLOAT, MPI_COMM_WORLD),
      "MPI_Allgatherv");
  bytes_sent_ += int64_t(counts[size_t(rank_)]) * int64_t(sizeof(float)) * (size_ - 1);
#else
  (void)data, (void)offsets;
#endif
}

void Comm::gather_segments(float* data, const std::vector<int64_t>& offsets, int root) {
#ifdef MESHGRAD_HAVE_MPI
  if (!distributed()) return;
  std::vector<int> counts, displs;
  segments(offsets, size_, counts, displs);
  const int mine = counts[size_t(rank_)];
  if (rank_ == root)
    check(MPI_Gatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, data, counts.data(), displs.data(), MPI_FLOAT, root,
                      MPI_COMM_WORLD),
          "MPI_Gatherv");
  else
    check(MPI_Gatherv(data, mine, MPI_FLOAT, nullptr, nullptr, nullptr, MPI_FLOAT, root, MPI_COMM_WORLD),
          "MPI_Gatherv");
  if (rank_ != root) bytes_sent_ += int64_t(mine) * int64_t(sizeof(float));
#else
  (void)data, (void)offsets, (void)root;
#endif
}

void Comm::scatter_segments(float* data, const std::vector<int64_t>& offsets, int root) {
#ifdef MESHGRAD_HAVE_MPI
  if (!distributed()) return;
  std::vector<int> counts, displs;
  segments(offsets, size_, counts, displs);
  if (rank_ == root)
    check(MPI_Scatterv(data, counts.data(), displs.data(), MPI_FLOAT, MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, root,
                       MPI_COMM_WORLD),
          "MPI_Scatterv");
  else
    check(MPI_Scatterv(nullptr, nullptr, nullptr, MPI_FLOAT, data, counts[size_t(rank_)], MPI_FLOAT, root,
                       MPI_COMM_WORLD),
          "MPI_Scatterv");
  if (rank_ == root) bytes_sent_ += (offsets.back() - int64_t(counts[size_t(root)])) * int64_t(sizeof(float));
#else
  (void)data, (void)offsets, (void)root;
#endif
}

void Comm::post_send(const float* data, int64_t n, int dest, int tag) {
#ifdef MESHGRAD_HAVE_MPI
  MPI_Request r;
  check(MPI_Isend(data, count_of(n, "a send"), MPI_FLOAT, dest, tag, MPI_COMM_WORLD, &r), "MPI_Isend");
  requests_->pending.push_back(r);
  bytes_sent_ += n * int64_t(sizeof(float));
#else
  (void)data, (void)n, (void)dest, (void)tag;
  throw Error("dist: post_send in a build without MPI");
#endif
}

void Comm::post_recv(float* data, int64_t n, int source, int tag) {
#ifdef MESHGRAD_HAVE_MPI
  MPI_Request r;
  check(MPI_Irecv(data, count_of(n, "a receive"), MPI_FLOAT, source, tag, MPI_COMM_WORLD, &r), "MPI_Irecv");
  requests_->pending.push_back(r);
#else
  (void)data, (void)n, (void)source, (void)tag;
  throw Error("dist: post_recv in a build without MPI");
#endif
}

void Comm::progress() {
#ifdef MESHGRAD_HAVE_MPI
  auto& p = requests_->pending;
  if (p.empty()) return;
  int done = 0;
  check(MPI_Testall(int(p.size()), p.data(), &done, MPI_STATUSES_IGNORE), "MPI_Testall");
  if (done) p.clear();
#endif
}

void Comm::wait_all() {
#ifdef MESHGRAD_HAVE_MPI
  auto& p = requests_->pending;
  if (p.empty()) return;
  const int rc = MPI_Waitall(int(p.size()), p.data(), MPI_STATUSES_IGNORE);
  p.clear();
  check(rc, "MPI_Waitall");
#endif
}

}  // namespace mg::nn::dist
