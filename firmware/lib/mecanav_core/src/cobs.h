// COBS byte stuffing (Cheshire & Baker 1999), canonical form as in PacketSerial.
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace mecanav {

// Worst-case encoded size of n bytes (no delimiter).
constexpr size_t cobs_max_encoded(size_t n) { return n + n / 254 + 1; }

// Encodes n bytes into out (capacity cap). Returns the encoded length, or 0 if
// cap is too small. The 0x00 delimiter is not written.
size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out, size_t cap);

// Decodes one frame (without delimiter) into out. Returns false on a zero code
// byte, a block running past the frame, or out of capacity.
bool cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap, size_t* out_n);

}  // namespace mecanav
