#include "block_writer.hpp"

#include <algorithm>
#include <cstring>
#include <type_traits>

#include "parse_util.hpp"

namespace slampost::io::detail {

void write_blocks(Sink& sink, std::size_t n, std::size_t record_bytes, const Parallel& parallel,
                  const BlockEncoder& encode) {
  if (n == 0) return;
  const std::size_t per_block =
      std::clamp<std::size_t>(kBlockBytes / std::max<std::size_t>(record_bytes, 1), 1024, 65536);
  const std::size_t blocks = (n + per_block - 1) / per_block;
  const std::size_t batch =
      std::min(blocks, static_cast<std::size_t>(std::max(1, parallel.effective_threads())) * 2);
  std::vector<std::string> buf(batch);
  for (std::size_t first = 0; first < blocks; first += batch) {
    const std::size_t count = std::min(batch, blocks - first);
    parallel.for_range(count, 1, [&](std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k) {
        const std::size_t begin = (first + k) * per_block;
        buf[k].clear();
        encode(begin, std::min(n, begin + per_block), buf[k]);
      }
    });
    for (std::size_t k = 0; k < count; ++k) sink.write(buf[k]);
  }
}

void append_text_row(std::string& out, const PointCloud& c, std::size_t i,
                     ScalarType (*attribute_type)(ScalarType)) {
  for (int d = 0; d < 3; ++d) {
    if (d) out += ' ';
    append_float(out, c.positions[i][d]);
  }
  if (c.has_normals())
    for (int d = 0; d < 3; ++d) {
      out += ' ';
      append_float(out, c.normals[i][d]);
    }
  if (c.has_colors())
    for (std::size_t d = 0; d < 3; ++d) {
      out += ' ';
      append_number(out, c.colors[i][d], ScalarType::UInt8);
    }
  for (const auto& a : c.attributes) {
    out += ' ';
    append_number(out, a.values[i], attribute_type(a.type));
  }
  out += '\n';
}

std::vector<BinaryField> cloud_fields(const PointCloud& c, bool packed_rgb,
                                      ScalarType (*attribute_type)(ScalarType)) {
  using S = BinaryField::Source;
  std::vector<BinaryField> f;
  // The first row's byte `offset`. An empty cloud's vectors may have no storage (data() is null,
  // and null + offset is undefined): its fields are never read, so they point nowhere.
  auto at = [](const unsigned char* base, std::size_t offset) {
    return base == nullptr ? base : base + offset;
  };
  auto floats = [&](const std::vector<Eigen::Vector3f>& v) {
    const auto* base = reinterpret_cast<const unsigned char*>(v.data());
    for (std::size_t d = 0; d < 3; ++d)
      f.push_back({S::Float32, at(base, d * sizeof(float)), sizeof(Eigen::Vector3f),
                   ScalarType::Float32, 4});
  };
  floats(c.positions);
  if (c.has_normals()) floats(c.normals);
  if (c.has_colors()) {
    const auto* base = reinterpret_cast<const unsigned char*>(c.colors.data());
    if (packed_rgb)
      f.push_back({S::PackedRgb, base, sizeof(Color), ScalarType::Float32, 4});
    else
      for (std::size_t d = 0; d < 3; ++d)
        f.push_back({S::UInt8, at(base, d), sizeof(Color), ScalarType::UInt8, 1});
  }
  for (const auto& a : c.attributes) {
    const ScalarType t = attribute_type(a.type);
    f.push_back({S::Double, reinterpret_cast<const unsigned char*>(a.values.data()), sizeof(double),
                 t, size_of(t)});
  }
  return f;
}

std::size_t record_size(const std::vector<BinaryField>& fields) {
  std::size_t s = 0;
  for (const auto& f : fields) s += f.size;
  return s;
}

namespace {

inline void put4(char* dst, std::uint32_t v, bool swap) {
  if (swap) v = __builtin_bswap32(v);
  std::memcpy(dst, &v, 4);
}

/// Writes records [begin, end) of field f at dst, dst + step, ...
void put_field(const BinaryField& f, std::size_t begin, std::size_t end, bool swap, char* dst,
               std::size_t step) {
  using S = BinaryField::Source;
  const unsigned char* src = f.base + begin * f.stride;
  switch (f.source) {
    case S::Float32:
      for (std::size_t i = begin; i < end; ++i, src += f.stride, dst += step) {
        std::uint32_t v;
        std::memcpy(&v, src, 4);
        put4(dst, v, swap);
      }
      break;
    case S::UInt8:
      for (std::size_t i = begin; i < end; ++i, src += f.stride, dst += step)
        *dst = static_cast<char>(*src);
      break;
    case S::PackedRgb:
      for (std::size_t i = begin; i < end; ++i, src += f.stride, dst += step)
        put4(dst,
             (static_cast<std::uint32_t>(src[0]) << 16) |
                 (static_cast<std::uint32_t>(src[1]) << 8) | src[2],
             swap);
      break;
    case S::Double:
      for (std::size_t i = begin; i < end; ++i, src += f.stride, dst += step) {
        double v;
        std::memcpy(&v, src, 8);
        store_scalar_to(reinterpret_cast<unsigned char*>(dst), v, f.type, swap);
      }
      break;
  }
}

/// Copies `len` bytes per record from src, src + stride, ... to dst, dst + step, ...
void copy_run(const unsigned char* src, std::size_t stride, std::size_t len, std::size_t count,
              char* dst, std::size_t step) {
  auto loop = [&](auto n) {
    for (std::size_t i = 0; i < count; ++i, src += stride, dst += step) std::memcpy(dst, src, n);
  };
  switch (len) {
    case 12:
      loop(std::integral_constant<std::size_t, 12>{});
      break;
    case 3:
      loop(std::integral_constant<std::size_t, 3>{});
      break;
    case 4:
      loop(std::integral_constant<std::size_t, 4>{});
      break;
    default:
      loop(len);
      break;
  }
}

}  // namespace

void encode_records(const std::vector<BinaryField>& fields, std::size_t begin, std::size_t end,
                    bool swap, std::string& out) {
  const std::size_t rec = record_size(fields);
  const std::size_t at = out.size();
  out.resize(at + (end - begin) * rec);
  char* dst = out.data() + at;
  std::size_t off = 0;
  for (std::size_t k = 0; k < fields.size();) {
    const BinaryField& f = fields[k];
    const bool raw =
        f.source == BinaryField::Source::Float32 || f.source == BinaryField::Source::UInt8;
    if (!swap && raw) {
      // Fields stored as they are in memory, next to each other in the source (x y z of one
      // Vector3f, r g b of one Color): one copy per record for the run.
      std::size_t len = f.size, j = k + 1;
      while (j < fields.size() && fields[j].source == f.source && fields[j].stride == f.stride &&
             fields[j].base == fields[j - 1].base + fields[j - 1].size) {
        len += fields[j].size;
        ++j;
      }
      copy_run(f.base + begin * f.stride, f.stride, len, end - begin, dst + off, rec);
      off += len;
      k = j;
      continue;
    }
    put_field(f, begin, end, swap, dst + off, rec);
    off += f.size;
    ++k;
  }
}

void encode_column(const BinaryField& f, std::size_t begin, std::size_t end, bool swap, char* out) {
  put_field(f, begin, end, swap, out, f.size);
}

}  // namespace slampost::io::detail
