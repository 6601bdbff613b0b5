// Reads a cloud, runs the statistical outlier filter and prints the kept count: the smallest
// program a user of the installed library writes (tests/consumer_test.sh builds and runs it);
// the sweep's shared pass of the same filter must agree.
#include <cstdio>
#include <exception>

#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/sweep/sweep.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer CLOUD\n");
    return 2;
  }
  try {
    const auto data = slampost::io::read_cloud(argv[1]);
    slampost::filters::StatisticalParams p;  // k = 50, std 1.0
    p.parallel.threads = 2;
    const auto r = slampost::filters::statistical_outlier_removal(data.cloud, p);
    // The sweep area (slampost::sweep, with MPI when built with it): its shared pass agrees.
    slampost::pipeline::StatisticalSweepParams sp;
    sp.parallel.threads = 2;
    if (slampost::pipeline::statistical_sweep(data.cloud, sp).kept(1.0) != r.kept) {
      std::fprintf(stderr, "consumer: the sweep's statistical pass differs from the filter\n");
      return 1;
    }
    std::printf("%zu\n", r.kept.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
  return 0;
}
