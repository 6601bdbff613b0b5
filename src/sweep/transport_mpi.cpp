// The MPI transport of distributed sweeps (distributed.hpp): rows travel to rank 0 as text, one
// JSON row per line. The only MPI code; compiled with SLAMPOST_WITH_MPI.
#include <mpi.h>

#include <cstdlib>
#include <list>

#include "slampost/sweep/distributed.hpp"

namespace slampost::pipeline {

namespace {

class MpiTransport final : public Transport {
 public:
  MpiTransport() {
    MPI_Init(nullptr, nullptr);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiTransport() override { finalize(); }
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void broadcast(std::string& s) override {
    unsigned long long n = s.size();
    MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
    s.resize(static_cast<std::size_t>(n));
    MPI_Bcast(s.data(), static_cast<int>(n), MPI_CHAR, 0, MPI_COMM_WORLD);
  }

  void send(int tag, const std::string& payload) override {
    pending_.push_back({payload, MPI_REQUEST_NULL});
    Pending& p = pending_.back();
    MPI_Isend(p.data.data(), static_cast<int>(p.data.size()), MPI_CHAR, 0, tag, MPI_COMM_WORLD,
              &p.request);
    reap();
  }

  bool poll(Message& m) override {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
    if (!flag) return false;
    take(st, m);
    return true;
  }

  void receive(Message& m) override {
    MPI_Status st;
    MPI_Probe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &st);
    take(st, m);
  }

  void finalize() override {
    if (!active_) return;
    for (auto& p : pending_) MPI_Wait(&p.request, MPI_STATUS_IGNORE);
    pending_.clear();
    MPI_Finalize();
    active_ = false;
  }

  [[noreturn]] void abort(int code) override {
    if (active_) MPI_Abort(MPI_COMM_WORLD, code);
    std::exit(code);
  }

 private:
  struct Pending {
    std::string data;
    MPI_Request request;
  };
  void reap() {
    for (auto it = pending_.begin(); it != pending_.end();) {
      int done = 0;
      MPI_Test(&it->request, &done, MPI_STATUS_IGNORE);
      it = done ? pending_.erase(it) : std::next(it);
    }
  }
  static void take(const MPI_Status& st, Message& m) {
    int n = 0;
    MPI_Get_count(&st, MPI_CHAR, &n);
    m.data.assign(static_cast<std::size_t>(n), '\0');
    MPI_Recv(m.data.data(), n, MPI_CHAR, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
    m.tag = st.MPI_TAG;
    m.source = st.MPI_SOURCE;
  }
  int rank_ = 0, size_ = 1;
  bool active_ = true;
  std::list<Pending> pending_;
};

}  // namespace

std::unique_ptr<Transport> default_transport() {
  const bool launched =
      std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
  if (!launched) return local_transport();
  return std::make_unique<MpiTransport>();
}

}  // namespace slampost::pipeline
