#pragma once
// Internal: a stable LSD radix sort of unsigned keys that carries a 32-bit payload along, for
// short key lists over large key ranges (a counting sort would pay for the whole range).
#include <algorithm>
#include <cstdint>
#include <iterator>
#include <vector>

namespace hemo::detail {

/// Sorts `keys` ascending, stable, permuting `payload` the same way. `key_bits`: every key is
/// below 2^key_bits (at most the key's width); the bits are split into as few digits of at most
/// 12 bits as cover them (e.g. 35 bits: three passes of 12), and a pass whose digit is the same
/// for every key is skipped. The scratch vectors are the caller's, so that repeated calls do not
/// allocate.
template <class K>
void radix_sort(std::vector<K>& keys, std::vector<std::uint32_t>& payload, std::vector<K>& key_scratch,
                std::vector<std::uint32_t>& payload_scratch, unsigned key_bits = 8 * sizeof(K)) {
  const std::size_t n = keys.size();
  if (n == 0) return;
  key_bits = std::clamp(key_bits, 1u, static_cast<unsigned>(8 * sizeof(K)));
  const unsigned passes = (key_bits + 11) / 12, width = (key_bits + passes - 1) / passes;
  const K digit_mask = static_cast<K>((K{1} << width) - 1);
  key_scratch.resize(n);
  payload_scratch.resize(n);
  std::uint32_t hist[4096];
  for (unsigned shift = 0; shift < key_bits; shift += width) {
    std::fill(hist, hist + (std::size_t{1} << width), 0u);
    for (std::size_t i = 0; i < n; ++i) ++hist[(keys[i] >> shift) & digit_mask];
    if (hist[(keys[0] >> shift) & digit_mask] == n) continue;  // one digit value for all keys
    std::uint32_t sum = 0;
    for (std::size_t d = 0; d < (std::size_t{1} << width); ++d) {
      const std::uint32_t c = hist[d];
      hist[d] = sum;
      sum += c;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t dst = hist[(keys[i] >> shift) & digit_mask]++;
      key_scratch[dst] = keys[i];
      payload_scratch[dst] = payload[i];
    }
    keys.swap(key_scratch);
    payload.swap(payload_scratch);
  }
}

/// Bits needed to write values up to max_value (at least 1).
inline unsigned bits_for(std::uint64_t max_value) {
  unsigned b = 1;
  while (b < 64 && (max_value >> b) != 0) ++b;
  return b;
}

}  // namespace hemo::detail
