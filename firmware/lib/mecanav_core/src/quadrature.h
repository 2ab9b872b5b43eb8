// Quadrature decoding at 4x, 2x or 1x (which edges interrupt), counts always in 4x units.
#pragma once
#include <stdint.h>

namespace mecanav {

// Which encoder edges the Due counts (README "Encoder counting load"): every
// edge of A and B (4x, the PJRC Encoder library's scheme), both edges of A (2x)
// or rising edges of A (1x). Counts stay in 4x units (48 960 per wheel turn):
// a 2x edge counts +-2, a 1x edge +-4, so the host's counts_per_rev is the same
// in every mode and only the resolution changes.
enum class EdgeCounting : uint8_t { k4x = 4, k2x = 2, k1x = 1 };

// Positive when channel B leads channel A (the sequence (a, b) = 00, 01, 11, 10).
class QuadratureDecoder {
 public:
  explicit QuadratureDecoder(EdgeCounting mode = EdgeCounting::k4x) : mode_(mode) {}
  void begin(bool a, bool b) { state_ = static_cast<uint8_t>((b << 1) | a); }
  // Call from the pin interrupt with both pin levels read in it:
  //   4x: CHANGE on A and on B; 2x: CHANGE on A; 1x: RISING on A.
  // 4x follows PJRC Encoder's state table: one edge +-1, no change 0, a skipped
  // state (both pins changed between two interrupts) +-2 in channel A's edge
  // direction. 2x: an A edge is forward when a == b after it, and a call without
  // an A change counts nothing, so a wheel dithering on an edge counts +2, -2, ...
  // 1x: each call is an A rising edge, forward when b is high. A wheel dithering
  // across one rising edge of A counts +4 on every re-crossing and never -4 (the
  // falling edge that would undo it does not interrupt): 1x trades that for a
  // quarter of 4x's interrupts.
  void update(bool a, bool b);
  int32_t count() const { return count_; }
  EdgeCounting mode() const { return mode_; }

 private:
  volatile int32_t count_ = 0;
  EdgeCounting mode_;
  uint8_t state_ = 0;
};

}  // namespace mecanav
