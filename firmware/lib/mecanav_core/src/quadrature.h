// 4x quadrature decoding with the PJRC Encoder library's state table (every edge counts).
#pragma once
#include <stdint.h>

namespace mecanav {

// Index = (new_b << 3) | (new_a << 2) | (old_b << 1) | old_a, as in PJRC Encoder:
// one valid edge gives +-1, no change 0, and a skipped state (both pins changed
// between two interrupts) +-2, assuming the motion continued in the channel-A
// edge's direction. Positive when channel B leads channel A.
class QuadratureDecoder {
 public:
  void begin(bool a, bool b) { state_ = static_cast<uint8_t>((b << 1) | a); }
  // Call from the pin-change interrupt of either channel with both pin levels.
  void update(bool a, bool b) {
    const uint8_t s = static_cast<uint8_t>((b << 3) | (a << 2) | state_);
    count_ = count_ + kStep[s];
    state_ = static_cast<uint8_t>(s >> 2);
  }
  int32_t count() const { return count_; }

 private:
  static constexpr int8_t kStep[16] = {0, 1, -1, 2, -1, 0, -2, 1, 1, -2, 0, -1, 2, -1, 1, 0};
  volatile int32_t count_ = 0;
  uint8_t state_ = 0;
};

}  // namespace mecanav
