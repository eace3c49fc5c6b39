#pragma once
// FNV-1a, 64-bit: offset basis 0xcbf29ce484222325, prime 0x100000001b3, one byte at a time
// (http://www.isthe.com/chongo/tech/comp/fnv/). Chosen because it is tiny, specified and
// stable across platforms and library versions; it is not cryptographic (the point cache
// compares scene_json on every hit; a result's digest only detects damage, not forgery).
// `h` continues an earlier hash, so a digest can be taken over pieces in order.
#include <cstdint>
#include <string>
#include <string_view>

namespace study {

inline constexpr std::uint64_t kFnv1aBasis = 0xcbf29ce484222325ULL;

inline std::uint64_t fnv1a_64(std::string_view bytes, std::uint64_t h = kFnv1aBasis) {
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  return h;
}

// h as 16 lower-case hex digits, most significant first (cache keys, record digests).
inline std::string hex16(std::uint64_t h) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out(16, '0');
  for (int i = 0; i < 16; ++i) out[static_cast<std::size_t>(i)] = kHex[(h >> (4 * (15 - i))) & 0xf];
  return out;
}

}  // namespace study
