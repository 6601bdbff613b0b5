// The PCL programs of scripts/whole-process-benchmark: what a PCL user writes to do the job of
// `slampost filter statistical|radius` and `slampost upsample` from the command line. Each one
// reads a PLY file with PCL's reader, runs PCL's filter or MovingLeastSquares, and writes the
// result as binary PLY with PCL's writer; the script times the whole process, as a user waits
// for it.
//
//   reference_pcl statistical IN OUT K STD
//   reference_pcl radius IN OUT RADIUS MIN_NEIGHBORS
//   reference_pcl mls IN OUT METHOD R THREADS [A S | DENSITY | VOXEL ITERATIONS]
//     METHOD: none | sample-local-plane | random-uniform-density | voxel-grid-dilation
//     (polynomial order 2, PCL's default projection; THREADS: MovingLeastSquares' OpenMP threads)
//
// Prints the output point count on stdout.
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/mls.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

int usage() {
  std::fprintf(
      stderr,
      "usage: reference_pcl statistical IN OUT K STD\n"
      "       reference_pcl radius IN OUT RADIUS MIN_NEIGHBORS\n"
      "       reference_pcl mls IN OUT METHOD R THREADS [A S | DENSITY | VOXEL ITERATIONS]\n");
  return 2;
}

double num(const char* s) {
  return std::strtod(s, nullptr);
}

int run_mls(const Cloud::Ptr& in, Cloud& out, int argc, char** argv) {
  if (argc < 7) return usage();
  using MLS = pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointXYZ>;
  MLS m;
  m.setInputCloud(in);
  m.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  m.setSearchRadius(num(argv[5]));
  m.setPolynomialOrder(2);
  m.setComputeNormals(false);
  m.setNumberOfThreads(static_cast<unsigned>(std::atoi(argv[6])));
  const std::string method = argv[4];
  if (method == "none") {
    m.setUpsamplingMethod(MLS::NONE);
  } else if (method == "sample-local-plane" && argc >= 9) {
    m.setUpsamplingMethod(MLS::SAMPLE_LOCAL_PLANE);
    m.setUpsamplingRadius(num(argv[7]));
    m.setUpsamplingStepSize(num(argv[8]));
  } else if (method == "random-uniform-density" && argc >= 8) {
    m.setUpsamplingMethod(MLS::RANDOM_UNIFORM_DENSITY);
    m.setPointDensity(std::atoi(argv[7]));
  } else if (method == "voxel-grid-dilation" && argc >= 9) {
    m.setUpsamplingMethod(MLS::VOXEL_GRID_DILATION);
    m.setDilationVoxelSize(static_cast<float>(num(argv[7])));
    m.setDilationIterations(std::atoi(argv[8]));
  } else {
    return usage();
  }
  m.process(out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) return usage();
  const std::string job = argv[1];
  auto in = std::make_shared<Cloud>();
  if (pcl::io::loadPLYFile(argv[2], *in) != 0) {
    std::fprintf(stderr, "reference_pcl: cannot read %s\n", argv[2]);
    return 1;
  }
  Cloud out;
  if (job == "statistical" && argc >= 6) {
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> f;
    f.setInputCloud(in);
    f.setMeanK(std::atoi(argv[4]));
    f.setStddevMulThresh(num(argv[5]));
    f.filter(out);
  } else if (job == "radius" && argc >= 6) {
    pcl::RadiusOutlierRemoval<pcl::PointXYZ> f;
    f.setInputCloud(in);
    f.setRadiusSearch(num(argv[4]));
    f.setMinNeighborsInRadius(std::atoi(argv[5]));
    f.filter(out);
  } else if (job == "mls") {
    const int rc = run_mls(in, out, argc, argv);
    if (rc != 0) return rc;
  } else {
    return usage();
  }
  if (pcl::io::savePLYFileBinary(argv[3], out) != 0) {
    std::fprintf(stderr, "reference_pcl: cannot write %s\n", argv[3]);
    return 1;
  }
  std::printf("%zu\n", out.size());
  return 0;
}
