#pragma once
// Message passing for distributed sweeps. With SLAMPOST_WITH_MPI the functions are in
// sweep_mpi.cpp (the only MPI code); without it, a single process (rank 0 of 1).
#include <cstdlib>
#include <string>

namespace slampost::cli::dist {

struct Comm {
  int rank = 0, size = 1;
};

enum Tag { kRows = 1, kDone = 2 };

struct Message {
  int tag = 0, source = 0;
  std::string data;
};

#ifdef SLAMPOST_WITH_MPI
/// MPI_Init when the process was started by mpirun (OMPI_/PMI_ environment), else {0, 1}.
Comm init(int* argc, char*** argv);
void finalize();
/// Non-blocking send to rank 0 (the payload is kept until it completed).
void send(int tag, const std::string& payload);
/// Waits until every send of this process completed.
void wait_sends();
/// Rank 0: a pending message, if any (poll), or the next one (blocking).
bool poll(Message& m);
void receive(Message& m);
/// Rank 0's string to every rank.
void broadcast(std::string& s);
void barrier();
[[noreturn]] void abort(int code);
#else
inline Comm init(int*, char***) {
  return {};
}
inline void finalize() {}
inline void send(int, const std::string&) {}
inline void wait_sends() {}
inline bool poll(Message&) {
  return false;
}
inline void receive(Message&) {}
inline void broadcast(std::string&) {}
inline void barrier() {}
[[noreturn]] inline void abort(int code) {
  std::exit(code);
}
#endif

}  // namespace slampost::cli::dist
