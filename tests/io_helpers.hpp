#pragma once
#include <gtest/gtest.h>

#include <functional>
#include <regex>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::test {

/// Expects an InputError whose message matches `pattern` (an ECMAScript regex searched in it).
inline void expect_input_error(const std::function<void()>& f, const std::string& pattern) {
  try {
    f();
    ADD_FAILURE() << "expected an InputError matching /" << pattern << "/";
  } catch (const InputError& e) {
    EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern))) << "message: " << e.what() << "\npattern: " << pattern;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
  }
}

/// A cloud with every kind of attribute, for round trips.
inline PointCloud rich_cloud(std::size_t n, bool normals = true, bool colors = true) {
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const float f = static_cast<float>(i);
    c.positions.emplace_back(f * 0.1f + 0.123456789f, -f * 1e-3f, 1e4f + f);
    if (normals) c.normals.emplace_back(0.6f, 0.0f, -0.8f);
    if (colors) c.colors.push_back({static_cast<std::uint8_t>(i % 256), static_cast<std::uint8_t>(255 - i % 256), 7});
  }
  for (auto [name, type] : {std::pair{"observations", ScalarType::Int32}, std::pair{"is_outlier", ScalarType::UInt8},
                             std::pair{"intensity", ScalarType::Float32}, std::pair{"time", ScalarType::Float64},
                             std::pair{"s16", ScalarType::Int16}})
    c.add_attribute(name, type);
  auto& obs = *c.find_attribute("observations");
  auto& lab = *c.find_attribute("is_outlier");
  auto& inten = *c.find_attribute("intensity");
  auto& t = *c.find_attribute("time");
  auto& s16 = *c.find_attribute("s16");
  for (std::size_t i = 0; i < n; ++i) {
    obs.values[i] = static_cast<double>(i * 3) - 5;
    lab.values[i] = static_cast<double>(i % 2);
    inten.values[i] = static_cast<double>(static_cast<float>(0.1 * static_cast<double>(i)));
    t.values[i] = 1311868164.363181 + static_cast<double>(i) * 1e-6;
    s16.values[i] = -static_cast<double>(i);
  }
  return c;
}

inline void expect_same_cloud(const PointCloud& a, const PointCloud& b, bool types_kept = true) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a.positions[i], b.positions[i]) << "point " << i;
  ASSERT_EQ(a.has_normals(), b.has_normals());
  for (std::size_t i = 0; i < a.normals.size(); ++i) ASSERT_EQ(a.normals[i], b.normals[i]);
  ASSERT_EQ(a.has_colors(), b.has_colors());
  for (std::size_t i = 0; i < a.colors.size(); ++i) ASSERT_EQ(a.colors[i], b.colors[i]);
  ASSERT_EQ(a.attributes.size(), b.attributes.size());
  for (std::size_t k = 0; k < a.attributes.size(); ++k) {
    EXPECT_EQ(a.attributes[k].name, b.attributes[k].name);
    if (types_kept) {
      EXPECT_EQ(a.attributes[k].type, b.attributes[k].type) << a.attributes[k].name;
    }
    EXPECT_EQ(a.attributes[k].values, b.attributes[k].values) << a.attributes[k].name;
  }
}

}  // namespace slampost::test
