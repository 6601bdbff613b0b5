#pragma once
/// @file distributed.hpp
/// Running a sweep plan in one or several processes: the resumable row log, which process
/// computes which work unit, the rows gathered on rank 0 and the final table. The processes talk
/// through a Transport: in-process (one process), or MPI when slampost is built with MPI and
/// started by `mpirun -np N slampost sweep ...`. Every process computes the same rows for a unit
/// (the plan decides everything), so the table is the same for any number of processes.
#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

/// How the processes of a distributed sweep talk: rank 0 gathers.
class Transport {
 public:
  enum Tag { kRows = 1, kDone = 2 };
  struct Message {
    int tag = 0, source = 0;
    std::string data;
  };
  virtual ~Transport() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Rank 0's string to every rank (collective).
  virtual void broadcast(std::string& s) = 0;
  /// To rank 0, without blocking (the payload is kept until delivered).
  virtual void send(int tag, const std::string& payload) = 0;
  /// Rank 0: a pending message, if any.
  virtual bool poll(Message& m) = 0;
  /// Rank 0: the next message (blocking).
  virtual void receive(Message& m) = 0;
  /// Waits for this process's sends and ends the transport (idempotent).
  virtual void finalize() = 0;
  /// Ends every process: one failed, the others would wait for it forever.
  [[noreturn]] virtual void abort(int code) = 0;
};

/// One process: rank 0 of 1.
std::unique_ptr<Transport> local_transport();
/// MPI when this process was started by mpirun (OMPI_/PMI_ environment) and slampost was built
/// with MPI (SLAMPOST_WITH_MPI); the local transport otherwise.
std::unique_ptr<Transport> default_transport();

struct DistributedParams {
  std::filesystem::path log;  ///< the resumable row log (rows.jsonl); its folder is created
  bool resume = false;        ///< continue the log (else it must not exist)
  Parallel parallel;          ///< threads of each process
  /// Rank 0: once the combinations already in the log are known, before any work.
  std::function<void(std::size_t resumed)> on_start;
  /// Rank 0: after each batch of rows is in the log (progress; tests end the process here).
  std::function<void(std::size_t rows)> on_rows;
  /// Rank 0: a remark for the user (e.g. the partial last line of an interrupted run).
  std::function<void(const std::string&)> on_note;
  /// Any rank of several: the error that is about to abort every process (to print it).
  std::function<void(int rank, const std::string&)> on_fatal;
};

struct DistributedResult {
  bool root = true;         ///< false on the other ranks: nothing below is filled there
  std::size_t resumed = 0;  ///< combinations found in the log
  std::vector<Row> table;   ///< every combination, in combination order
  SweepCounts counts;       ///< summed over the processes
};

/// Runs `plan` over the processes of `transport`. A bad log (another configuration's, or one
/// that exists without `resume`) is a ParameterError on every rank. An error in one process of
/// several aborts them all (Transport::abort).
DistributedResult run_distributed(const SweepPlan& plan, Transport& transport,
                                  const DistributedParams& params);

/// SweepCounts as JSON text and back (messages between processes).
std::string counts_to_json(const SweepCounts& counts);
SweepCounts counts_from_json(const std::string& text);

}  // namespace slampost::pipeline
