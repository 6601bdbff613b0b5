#pragma once
// Internal: YAML helpers shared by the pipeline and sweep configuration parsers. Every error
// is a ParameterError naming source:line:column (yaml-cpp marks) and the allowed values.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::pipeline::detail {

struct Ctx {
  std::string source;
  double max_combinations = 1e5;  ///< the sweep's limit (SweepConfig::max_combinations)
  [[noreturn]] void fail(const YAML::Node& n, const std::string& what) const {
    const YAML::Mark m = n.Mark();
    throw ParameterError(source + ":" + std::to_string(m.line + 1) + ":" +
                         std::to_string(m.column + 1) + ": " + what);
  }
  std::string where(const YAML::Node& n) const {
    return source + ":" + std::to_string(n.Mark().line + 1);
  }
};

/// The most values (scalars, sequences, mappings, counted through aliases) a configuration
/// document may hold: far above any real pipeline or sweep file.
inline constexpr std::size_t kMaxYamlNodes = 1'000'000;

/// Refuses a mapping anywhere in the document that has the same key twice (yaml-cpp keeps both
/// and a lookup would silently see only the first): the error names the second one's place and
/// the first one's line.
inline void refuse_duplicate_keys(const Ctx& c, const YAML::Node& root) {
  std::vector<YAML::Node> todo{root};  // a stack, not recursion: depth cannot overflow it
  std::size_t visited = 0;
  while (!todo.empty()) {
    const YAML::Node n = todo.back();
    todo.pop_back();
    // Aliases can make a small file name a huge tree ("billion laughs"): bounded.
    if (++visited > kMaxYamlNodes)
      c.fail(n, "the document expands to more than " + std::to_string(kMaxYamlNodes) +
                    " values (nested aliases?)");
    if (n.IsSequence()) {
      for (const auto& e : n) todo.push_back(e);
    } else if (n.IsMap()) {
      std::unordered_map<std::string, int> seen;
      for (const auto& kv : n) {
        if (kv.first.IsScalar()) {
          const std::string& k = kv.first.Scalar();
          const auto [it, fresh] = seen.emplace(k, kv.first.Mark().line + 1);
          if (!fresh)
            c.fail(kv.first, "duplicate key '" + k + "' (first given at line " +
                                 std::to_string(it->second) + ")");
        }
        todo.push_back(kv.second);
      }
    }
  }
}

/// The YAML document; a syntax error names source:line:column, and so does a duplicate key.
inline YAML::Node load(const Ctx& c, std::string_view yaml) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw ParameterError(c.source + ":" + std::to_string(e.mark.line + 1) + ":" +
                         std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
  }
  refuse_duplicate_keys(c, root);
  return root;
}

inline std::string scalar(const Ctx& c, const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) c.fail(n, key + ": expected a single value");
  return n.Scalar();
}

inline double number(const Ctx& c, const YAML::Node& n, const std::string& key, double lo,
                     double hi) {
  const std::string s = scalar(c, n, key);
  double v = 0;
  try {
    std::size_t used = 0;
    v = std::stod(s, &used);
    if (used != s.size()) throw std::invalid_argument(s);
  } catch (const std::exception&) {
    c.fail(n, key + ": expected a number, got '" + s + "'");
  }
  if (!(v >= lo && v <= hi)) {
    std::ostringstream range;
    range << "[" << lo << ", " << hi << "]";
    c.fail(n, key + ": " + s + " is outside " + range.str());
  }
  return v;
}

inline int integer(const Ctx& c, const YAML::Node& n, const std::string& key, int lo, int hi) {
  const double v = number(c, n, key, lo, hi);
  if (v != std::floor(v)) c.fail(n, key + ": expected an integer, got '" + n.Scalar() + "'");
  return static_cast<int>(v);
}

inline bool boolean(const Ctx& c, const YAML::Node& n, const std::string& key) {
  const std::string s = scalar(c, n, key);
  if (s == "true" || s == "yes" || s == "on") return true;
  if (s == "false" || s == "no" || s == "off") return false;
  c.fail(n, key + ": expected true or false, got '" + s + "'");
}

inline search::Length length(const Ctx& c, const YAML::Node& n, const std::string& key) {
  const std::string s = scalar(c, n, key);
  try {
    return search::parse_length(s, key.c_str());
  } catch (const ParameterError& e) {
    c.fail(n, e.what());
  }
}

inline std::string choice(const Ctx& c, const YAML::Node& n, const std::string& key,
                          const std::vector<std::string>& allowed) {
  const std::string s = scalar(c, n, key);
  for (const auto& a : allowed)
    if (s == a) return s;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  c.fail(n, key + ": '" + s + "' is not one of: " + list);
}

/// Checks that a mapping has only `allowed` keys.
inline void keys(const Ctx& c, const YAML::Node& m, const std::string& what,
                 const std::vector<std::string>& allowed) {
  if (!m.IsMap()) c.fail(m, what + ": expected a mapping of key: value");
  for (const auto& kv : m) {
    const std::string k = kv.first.Scalar();
    bool ok = false;
    for (const auto& a : allowed) ok |= k == a;
    if (!ok) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      c.fail(kv.first, what + ": unknown key '" + k + "' (allowed: " + list + ")");
    }
  }
}

}  // namespace slampost::pipeline::detail
