// COBS encoder/decoder: every block starts with a code byte = distance to the next zero.
#include "cobs.h"

namespace mecanav {

size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out, size_t cap) {
  if (cap < cobs_max_encoded(n)) return 0;
  size_t code_index = 0;
  size_t w = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_index] = code;
      code_index = w++;
      code = 1;
      continue;
    }
    out[w++] = in[i];
    if (++code == 0xFF) {
      out[code_index] = code;
      code_index = w++;
      code = 1;
    }
  }
  out[code_index] = code;
  return w;
}

bool cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap, size_t* out_n) {
  size_t i = 0;
  size_t w = 0;
  while (i < n) {
    const uint8_t code = in[i];
    if (code == 0) return false;
    const size_t end = i + code;
    if (end > n) return false;
    for (size_t k = i + 1; k < end; ++k) {
      if (w >= cap) return false;
      out[w++] = in[k];
    }
    i = end;
    if (code != 0xFF && i < n) {
      if (w >= cap) return false;
      out[w++] = 0;
    }
  }
  *out_n = w;
  return true;
}

}  // namespace mecanav
