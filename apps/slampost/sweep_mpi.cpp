// The MPI part of distributed sweeps: rows travel to rank 0 as text (one JSON row per line).
#include <mpi.h>

#include <cstdlib>
#include <list>

#include "sweep_dist.hpp"

namespace slampost::cli::dist {

namespace {
bool g_active = false;
struct Pending {
  std::string data;
  MPI_Request request;
};
std::list<Pending> g_pending;

void reap() {
  for (auto it = g_pending.begin(); it != g_pending.end();) {
    int done = 0;
    MPI_Test(&it->request, &done, MPI_STATUS_IGNORE);
    it = done ? g_pending.erase(it) : std::next(it);
  }
}
}  // namespace

Comm init(int* argc, char*** argv) {
  Comm c;
  const bool launched =
      std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
  if (!launched) return c;
  MPI_Init(argc, argv);
  g_active = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &c.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &c.size);
  return c;
}

void finalize() {
  if (!g_active) return;
  wait_sends();
  MPI_Finalize();
  g_active = false;
}

void send(int tag, const std::string& payload) {
  if (!g_active) return;
  g_pending.push_back({payload, MPI_REQUEST_NULL});
  Pending& p = g_pending.back();
  MPI_Isend(p.data.data(), static_cast<int>(p.data.size()), MPI_CHAR, 0, tag, MPI_COMM_WORLD,
            &p.request);
  reap();
}

void wait_sends() {
  for (auto& p : g_pending) MPI_Wait(&p.request, MPI_STATUS_IGNORE);
  g_pending.clear();
}

namespace {
void take(const MPI_Status& st, Message& m) {
  int n = 0;
  MPI_Get_count(&st, MPI_CHAR, &n);
  m.data.assign(static_cast<std::size_t>(n), '\0');
  MPI_Recv(m.data.data(), n, MPI_CHAR, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  m.tag = st.MPI_TAG;
  m.source = st.MPI_SOURCE;
}
}  // namespace

bool poll(Message& m) {
  if (!g_active) return false;
  int flag = 0;
  MPI_Status st;
  MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
  if (!flag) return false;
  take(st, m);
  return true;
}

void receive(Message& m) {
  MPI_Status st;
  MPI_Probe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &st);
  take(st, m);
}

void broadcast(std::string& s) {
  if (!g_active) return;
  unsigned long long n = s.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
  s.resize(static_cast<std::size_t>(n));
  MPI_Bcast(s.data(), static_cast<int>(n), MPI_CHAR, 0, MPI_COMM_WORLD);
}

void barrier() {
  if (g_active) MPI_Barrier(MPI_COMM_WORLD);
}

void abort(int code) {
  if (g_active) MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

}  // namespace slampost::cli::dist
