// PCD binary_compressed's LZF stream on several threads: the bytes of one lzf_compress call.
#include <gtest/gtest.h>
#include <lzf.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "../src/io/lzf_stream.hpp"

namespace slampost {
namespace {

std::string one_call(const std::string& in) {
  std::string out(in.size() + in.size() / 16 + 64, '\0');
  out.resize(lzf_compress(in.data(), static_cast<unsigned>(in.size()), out.data(),
                          static_cast<unsigned>(out.size())));
  return out;
}

std::string joined(const io::detail::LzfStream& s) {
  std::string out;
  for (const auto piece : s.pieces) out.append(piece);
  EXPECT_EQ(out.size(), s.size);
  return out;
}

/// Inputs of the kinds a PCD body holds and some that LZF treats very differently.
std::vector<std::pair<std::string, std::string>> inputs() {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 10.0f);
  std::normal_distribution<float> g(0.0f, 0.6f);
  const std::size_t n = 150'000;  // 4.2 MB of column-major x y z, normals, packed colours
  std::string cloud(n * 28, '\0');
  std::vector<float> col(n);
  for (int c = 0; c < 7; ++c) {
    for (std::size_t i = 0; i < n; ++i)
      col[i] = c < 3   ? u(rng)
               : c < 6 ? g(rng)
                       : std::bit_cast<float>(static_cast<std::uint32_t>(rng() & 0xffffff));
    std::memcpy(cloud.data() + c * n * 4, col.data(), n * 4);
  }
  std::string quantised(3'000'000, '\0');  // floats on a 1 cm grid: many short references
  for (std::size_t i = 0; i + 4 <= quantised.size(); i += 4) {
    const float v = static_cast<float>(static_cast<int>(u(rng) * 100)) / 100.0f;
    std::memcpy(quantised.data() + i, &v, 4);
  }
  std::string noise(2'500'000, '\0');  // almost no references
  for (auto& ch : noise) ch = static_cast<char>(rng());
  std::string text;  // long references only: the calls' commands never share a boundary
  while (text.size() < 2'000'000) text += "the quick brown fox jumps over the lazy dog; ";
  return {{"cloud", cloud},
          {"quantised", quantised},
          {"noise", noise},
          {"text", text},
          {"zeros", std::string(1'500'000, '\0')},
          {"tiny", "abcabcabcabd"},
          {"empty", ""}};
}

TEST(LzfStream, IsTheOneCallStreamForAnyChunksAndThreads) {
  for (const auto& [name, in] : inputs()) {
    const std::string want = one_call(in);
    for (const int threads : {1, 2, 3})
      for (const std::size_t chunk :
           {std::size_t{0}, std::size_t{256 * 1024}, std::size_t{1 << 20}}) {
        SCOPED_TRACE(name + ", " + std::to_string(threads) + " threads, chunk " +
                     std::to_string(chunk));
        const auto s =
            io::detail::lzf_compress_stream(in.data(), in.size(), Parallel{threads}, chunk);
        EXPECT_TRUE(joined(s) == want) << "differs from one lzf_compress call";
        // The join is what makes it parallel: it must happen on data like a cloud's (where the
        // calls never share a command boundary, as on long runs of references, there is none).
        const bool big = in.size() >= 2 * 1024 * 1024;
        if ((name == "cloud" || name == "quantised" || name == "noise") && big &&
            (chunk != 0 || threads > 1)) {
          EXPECT_GE(s.chunks, 2u) << "compressed in one call";
        }
        if (name == "tiny" || name == "empty") {
          EXPECT_EQ(s.chunks, 1u);
        }
        if (!in.empty()) {
          EXPECT_EQ(s.pieces.size(), s.chunks);
        }
      }
    // and the stream decompresses to the input (LZF's own decoder)
    std::string back(in.size() + 1, '\0');
    if (!in.empty()) {
      EXPECT_EQ(lzf_decompress(want.data(), static_cast<unsigned>(want.size()), back.data(),
                               static_cast<unsigned>(back.size())),
                in.size());
    }
    EXPECT_TRUE(back.substr(0, in.size()) == in) << name;
  }
}

/// Fills the stack below the caller's frame with 32-bit values that, read as liblzf's hash
/// table (offsets from the input's start), point into the first 8 KiB of any input.
[[gnu::noinline]] __attribute__((no_sanitize_address)) void soil_stack() {
  constexpr std::size_t kBytes = 640 * 1024;
  auto* p = static_cast<std::uint32_t*>(__builtin_alloca(kBytes));
  for (std::size_t i = 0; i < kBytes / 4; ++i) p[i] = 1000;
  asm volatile("" : : "r"(p) : "memory");
}

TEST(LzfStream, StackGarbageInLiblzfsTableCannotChangeTheStream) {
  // The chunks are compressed on worker threads, whose stacks hold whatever they held: the
  // join relies on liblzf's uninitialised table not mattering (lzf_stream.cpp says why).
  // Noise with copies of its first bytes: the soiled table points at them from every slot.
  std::mt19937 rng(9);
  std::string in(20'000, '\0');
  for (auto& ch : in) ch = static_cast<char>(rng());
  for (std::size_t at = 2000; at < 8000; at += 700) {
    std::memcpy(in.data() + at, in.data() + 1000 + at % 97, 40);
    in[at - 1] = static_cast<char>(in[at - 1] ^ 0x55);
  }
  const std::string clean = one_call(in);
  std::string soiled(in.size() * 2, '\0');
  soil_stack();
  soiled.resize(lzf_compress(in.data(), static_cast<unsigned>(in.size()), soiled.data(),
                             static_cast<unsigned>(soiled.size())));
  EXPECT_TRUE(soiled == clean);
}

}  // namespace
}  // namespace slampost
