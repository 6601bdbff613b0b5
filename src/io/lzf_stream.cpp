// liblzf's stream of a buffer, computed on several threads and joined exactly.
//
// Why the join is exact: lzf_compress reads the input once, left to right. At each position it
// emits a literal byte or a back reference, deciding from its hash table (per slot, the last
// position inserted there, in the slot of the 3 bytes at that position), the next bytes and
// the length of the pending literal run. A reference reaches back at most kWindow bytes. Take
// two calls over overlapping inputs whose commands (decoded from their outputs) are the same,
// position for position, from a command boundary c0 of both to a later boundary q of both, q - c0 >
// kWindow + 8. At q:
// - every table slot holds, in both, either the same position inserted since c0 (the same
//   commands insert the same positions, each in the slot of its next 3 bytes) or a position
//   older than q - kWindow, which neither can use again;
// - the pending literal run is the same (the same commands).
// So from q on the two calls make the same decisions on the same bytes, until one comes near
// the end of its input (a reference is cut there, at most MAX_REF = 264 bytes before it;
// kEndMargin keeps clear of that). The first chunk's call is the single call's exact prefix; by
// induction every chunk, from its join point on, is the single call.
//
// liblzf, as Debian builds it (VERY_FAST, 2^16 slots), does not initialise its table: a slot never
// written holds stack garbage. That cannot change the stream: a reference is taken only where the 3
// bytes at the slot's position equal those at the current one, and the first such position would
// have been written to that very slot (every literal, and the start and last two bytes of every
// reference, are inserted; the other bytes of a reference repeat earlier ones). So a call from a
// chunk's warm-up start behaves as a call over exactly that input.
#include "lzf_stream.hpp"

#include <lzf.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "slampost/core/error.hpp"

namespace slampost::io::detail {

namespace {

constexpr std::size_t kWindow = 8192;        // LZF's MAX_OFF: the farthest a reference reaches
constexpr std::size_t kEndMargin = 1024;     // > MAX_REF + 4: commands unaffected by the input end
constexpr std::size_t kWarmup = 32 * 1024;   // a chunk's call starts this far before the chunk
constexpr std::size_t kOverlap = 96 * 1024;  // and runs this far past its end
constexpr std::size_t kMinChunk = 1024 * 1024;

/// One call's stream, with the input range it covers.
struct Run {
  std::size_t in_begin = 0, in_end = 0;  // absolute input positions
  huge_vector<char> out;
  std::size_t size = 0;
};

/// Walks one stream's commands, tracking the input position each begins at.
struct Cursor {
  const unsigned char* s;
  std::size_t n;
  std::size_t o = 0;        // output offset of the current command
  std::size_t in;           // absolute input position of the current command
  std::uint32_t code = 0;   // the current command's bytes, apart from literal data
  std::size_t in_len = 0;   // input bytes the current command covers
  std::size_t out_len = 0;  // its output bytes

  Cursor(const Run& r)
      : s(reinterpret_cast<const unsigned char*>(r.out.data())), n(r.size), in(r.in_begin) {
    load();
  }
  bool done() const { return o >= n; }
  void load() {
    if (done()) return;
    const unsigned c = s[o];
    if (c < 32) {
      in_len = c + 1;
      out_len = 1 + in_len;
      code = c | 1u << 24;
    } else {
      unsigned len = c >> 5;
      std::size_t b = 2;
      code = c;
      if (len == 7 && o + 1 < n) {
        len += s[o + 1];
        code |= static_cast<std::uint32_t>(s[o + 1]) << 8;
        b = 3;
      }
      if (o + b - 1 < n) code |= static_cast<std::uint32_t>(s[o + b - 1]) << 16;
      code |= static_cast<std::uint32_t>(b) << 24;
      in_len = len + 2;
      out_len = b;
    }
  }
  void next() {
    o += out_len;
    in += in_len;
    load();
  }
};

/// Where the stream of `b` (a later call) can take over from that of `a`: the first command
/// boundary q of both where both have emitted the same commands since an earlier common
/// boundary more than kWindow + 8 bytes back, with `a`'s commands before q clear of its input
/// end. Sets q and the output offsets of q's command in each; false if there is none.
bool find_join(const Run& a, const Run& b, std::size_t& q, std::size_t& off_a, std::size_t& off_b) {
  Cursor A(a), B(b);
  const std::size_t a_limit = a.in_end - kEndMargin;
  while (!A.done() && A.in < b.in_begin) A.next();
  bool agreeing = false;
  std::size_t since = 0;
  while (!A.done() && !B.done() && A.in < a_limit) {
    if (A.in < B.in) {
      A.next();
      agreeing = false;
    } else if (B.in < A.in) {
      B.next();
      agreeing = false;
    } else {
      if (!agreeing) {
        agreeing = true;
        since = A.in;
      } else if (A.in - since > kWindow + 8) {
        q = A.in;
        off_a = A.o;
        off_b = B.o;
        return true;
      }
      if (A.code != B.code) agreeing = false;
      A.next();
      B.next();
    }
  }
  return false;
}

void compress_into(const char* in, std::size_t n, Run& r) {
  r.out.resize(n + n / 16 + 64);
  r.size =
      lzf_compress(in, static_cast<unsigned>(n), r.out.data(), static_cast<unsigned>(r.out.size()));
  if (r.size == 0) throw Error("LZF compression failed");
}

}  // namespace

LzfStream lzf_compress_stream(const char* in, std::size_t n, const Parallel& parallel,
                              std::size_t chunk_bytes) {
  LzfStream s;
  if (n == 0) return s;
  const std::size_t threads = static_cast<std::size_t>(std::max(1, parallel.effective_threads()));
  std::size_t chunk = chunk_bytes;
  if (chunk == 0) chunk = threads > 1 ? std::max(kMinChunk, n / (4 * threads) + 1) : n;
  // A chunk must hold its successor's warm-up and join region, with the join well inside it.
  chunk = std::max(chunk, 2 * (kWarmup + kOverlap));
  const std::size_t nc = std::max<std::size_t>(1, n / chunk);  // the last takes the rest
  if (nc > 1) {
    std::vector<Run> runs(nc);
    for (std::size_t k = 0; k < nc; ++k) {
      const std::size_t start = k * chunk, end = k + 1 == nc ? n : (k + 1) * chunk;
      runs[k].in_begin = k == 0 ? 0 : start - kWarmup;
      runs[k].in_end = k + 1 == nc ? n : std::min(n, end + kOverlap);
    }
    parallel.for_range(nc, 1, [&](std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k)
        compress_into(in + runs[k].in_begin, runs[k].in_end - runs[k].in_begin, runs[k]);
    });
    std::vector<std::size_t> q(nc), off_prev(nc), off_this(nc);
    std::vector<char> ok(nc, 1);
    parallel.for_range(nc - 1, 1, [&](std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k)
        ok[k + 1] = find_join(runs[k], runs[k + 1], q[k + 1], off_prev[k + 1], off_this[k + 1]);
    });
    bool joined = true;
    for (std::size_t k = 1; k < nc; ++k) joined = joined && ok[k] && (k == 1 || q[k] > q[k - 1]);
    if (joined) {
      for (std::size_t k = 0; k < nc; ++k) {
        const std::size_t from = k == 0 ? 0 : off_this[k];
        const std::size_t to = k + 1 == nc ? runs[k].size : off_prev[k + 1];
        s.pieces.emplace_back(runs[k].out.data() + from, to - from);
        s.size += to - from;
        s.buffers.push_back(std::move(runs[k].out));
      }
      s.chunks = nc;
      return s;
    }
  }
  Run r;
  r.in_end = n;
  compress_into(in, n, r);
  s.pieces.emplace_back(r.out.data(), r.size);
  s.size = r.size;
  s.buffers.push_back(std::move(r.out));
  return s;
}

}  // namespace slampost::io::detail
