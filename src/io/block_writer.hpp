#pragma once
// Streaming encoders for the cloud writers: records are encoded in fixed-size blocks (in
// parallel, a batch of blocks at a time) and handed to a Sink in order, so a file is written
// without an intermediate copy of the whole of it, and the bytes never depend on the number of
// threads.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/io/file.hpp"

namespace slampost::io::detail {

/// Where encoded bytes go: a string (serialize) or a file being written atomically.
class Sink {
 public:
  virtual ~Sink() = default;
  virtual void write(std::string_view bytes) = 0;
};

class StringSink final : public Sink {
 public:
  explicit StringSink(std::string& out) : out_(out) {}
  void write(std::string_view bytes) override { out_.append(bytes); }

 private:
  std::string& out_;
};

class FileSink final : public Sink {
 public:
  explicit FileSink(AtomicFile& file) : file_(file) {}
  void write(std::string_view bytes) override { file_.write(bytes); }

 private:
  AtomicFile& file_;
};

/// Records per column chunk of PCD's binary_compressed layout.
inline constexpr std::size_t kBlockRecords = 65536;

/// About this many bytes per block: a batch of blocks (two per thread) stays within a few
/// hundred KiB per thread, so the buffers, reused from batch to batch, cost few page faults.
inline constexpr std::size_t kBlockBytes = 256 * 1024;

/// encode(begin, end, out) appends the bytes of records [begin, end) to `out` (empty on entry).
using BlockEncoder = std::function<void(std::size_t, std::size_t, std::string&)>;

/// Encodes records [0, n) in blocks of about kBlockBytes (`record_bytes`: the expected bytes per
/// record), two blocks per thread at a time in parallel, and writes each block to `sink` in order.
void write_blocks(Sink& sink, std::size_t n, std::size_t record_bytes, const Parallel& parallel,
                  const BlockEncoder& encode);

/// Appends point i as a text row: x y z [nx ny nz] [r g b] [attributes as attribute_type(type)],
/// each the shortest text that reads back to the same value, then '\n' (PLY ascii and text).
void append_text_row(std::string& out, const PointCloud& c, std::size_t i,
                     ScalarType (*attribute_type)(ScalarType));

/// One fixed-size field of a binary record, read from a strided source array.
struct BinaryField {
  enum class Source { Float32, UInt8, Double, PackedRgb };
  Source source = Source::Float32;
  const unsigned char* base = nullptr;    ///< the first point's value
  std::size_t stride = 0;                 ///< bytes from one point's value to the next
  ScalarType type = ScalarType::Float32;  ///< stored type (Double sources are converted)
  std::size_t size = 4;                   ///< stored bytes
};

/// The fields of a cloud's record in slampost's order: x y z, then nx ny nz, then colours (three
/// uint8, or one PackedRgb float when `packed_rgb`), then the attributes stored as
/// `attribute_type(type)`.
std::vector<BinaryField> cloud_fields(const PointCloud& c, bool packed_rgb,
                                      ScalarType (*attribute_type)(ScalarType));

/// Bytes of one record.
std::size_t record_size(const std::vector<BinaryField>& fields);

/// Appends records [begin, end), interleaved (record after record), byte-swapped when `swap`.
/// Double sources are converted as store_scalar does (saturating integers).
void encode_records(const std::vector<BinaryField>& fields, std::size_t begin, std::size_t end,
                    bool swap, std::string& out);

/// Appends field f's values for records [begin, end) (PCD's binary_compressed column layout).
void encode_column(const BinaryField& f, std::size_t begin, std::size_t end, bool swap, char* out);

}  // namespace slampost::io::detail
