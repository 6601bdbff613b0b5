#pragma once
// Internal to src/io: liblzf's compressed stream of a buffer, byte for byte what one
// lzf_compress call writes, computed on several threads (PCD binary_compressed).
#include <cstddef>
#include <string_view>
#include <vector>

#include "slampost/core/memory.hpp"
#include "slampost/core/parallel.hpp"

namespace slampost::io::detail {

/// The LZF stream of some input, as pieces to be written in order.
struct LzfStream {
  std::vector<std::string_view> pieces;  ///< into `buffers`; concatenated: the stream
  std::size_t size = 0;                  ///< total bytes of the pieces
  std::size_t chunks = 1;  ///< calls whose streams were joined, one piece each (1: one call)
  std::vector<huge_vector<char>> buffers;
};

/// The stream lzf_compress(in, n) writes, byte for byte, for any thread count. Chunks
/// of about `chunk_bytes` (0: chosen from n and the threads) are compressed in parallel, each
/// from a little before its start, and their streams are joined where the two parses agree over
/// more than LZF's 8 KiB window, ending at a match in both: from there liblzf's state is the
/// same in both calls, so the later call continues exactly as the single call would. When some
/// pair never agrees so, the whole input is compressed in one call (`chunks` is then 1).
/// Empty input gives an empty stream. Throws Error when liblzf fails.
LzfStream lzf_compress_stream(const char* in, std::size_t n, const Parallel& parallel,
                              std::size_t chunk_bytes = 0);

}  // namespace slampost::io::detail
