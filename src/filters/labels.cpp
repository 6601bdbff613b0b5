#include "slampost/filters/labels.hpp"

#include <string>

namespace slampost::filters {

std::size_t count_labelled(const PointCloud& cloud, std::span<const std::uint32_t> indices,
                           std::string_view attribute) {
  const Attribute* a = cloud.find_attribute(attribute);
  if (!a) return 0;
  std::size_t n = 0;
  for (auto i : indices) n += a->values[i] != 0.0;
  return n;
}

std::size_t count_labelled(const PointCloud& cloud, std::string_view attribute) {
  const Attribute* a = cloud.find_attribute(attribute);
  if (!a) return 0;
  std::size_t n = 0;
  for (double v : a->values) n += v != 0.0;
  return n;
}

LabelScores score_removal(const PointCloud& cloud, std::span<const std::uint32_t> removed,
                          std::string_view attribute) {
  LabelScores s;
  if (!cloud.find_attribute(attribute)) return s;
  s.labelled = true;
  s.outliers = count_labelled(cloud, attribute);
  s.removed = removed.size();
  s.removed_outliers = count_labelled(cloud, removed, attribute);
  if (s.removed > 0)
    s.precision = static_cast<double>(s.removed_outliers) / static_cast<double>(s.removed);
  if (s.outliers > 0)
    s.recall = static_cast<double>(s.removed_outliers) / static_cast<double>(s.outliers);
  return s;
}

}  // namespace slampost::filters
