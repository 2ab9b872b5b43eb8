// Quadrature decoding: the PJRC state table (4x) and the A-edge schemes (2x, 1x).
#include "quadrature.h"

namespace mecanav {
namespace {

// Index = (new_b << 3) | (new_a << 2) | (old_b << 1) | old_a, as in PJRC Encoder.
constexpr int8_t kStep[16] = {0, 1, -1, 2, -1, 0, -2, 1, 1, -2, 0, -1, 2, -1, 1, 0};

}  // namespace

void QuadratureDecoder::update(bool a, bool b) {
  const uint8_t now = static_cast<uint8_t>((b << 1) | a);
  switch (mode_) {
    case EdgeCounting::k4x:
      count_ = count_ + kStep[(now << 2) | state_];
      break;
    case EdgeCounting::k2x:
      if (a != static_cast<bool>(state_ & 1)) count_ = count_ + (a == b ? 2 : -2);
      break;
    case EdgeCounting::k1x:
      if (a) count_ = count_ + (b ? 4 : -4);
      break;
  }
  state_ = now;
}

}  // namespace mecanav
