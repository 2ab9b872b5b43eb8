// PJRC-style 4x decoding: four counts per quadrature cycle, sign from the phase order.
#include "harness.h"
#include "quadrature.h"

using namespace mecanav;

namespace {
// Gray sequence with channel B leading channel A: (a, b).
const bool kSeq[4][2] = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};
}  // namespace

TEST(each_edge_counts_once_forward_and_backward) {
  QuadratureDecoder d;
  d.begin(false, false);
  for (int cycle = 0; cycle < 10; ++cycle)
    for (int i = 1; i <= 4; ++i) d.update(kSeq[i % 4][0], kSeq[i % 4][1]);
  CHECK_EQ(d.count(), 40);
  for (int cycle = 0; cycle < 10; ++cycle)
    for (int i = 3; i >= 0; --i) d.update(kSeq[i][0], kSeq[i][1]);
  CHECK_EQ(d.count(), 0);
}

TEST(repeated_interrupt_without_change_does_not_count) {
  QuadratureDecoder d;
  d.begin(false, false);
  d.update(false, true);
  d.update(false, true);
  CHECK_EQ(d.count(), 1);
}

TEST(one_wheel_turn_is_48960_counts) {
  // 360 CPR x 34:1 gearbox x 4 edges (devices.md).
  QuadratureDecoder d;
  d.begin(false, false);
  for (int cycle = 0; cycle < 360 * 34; ++cycle)
    for (int i = 1; i <= 4; ++i) d.update(kSeq[i % 4][0], kSeq[i % 4][1]);
  CHECK_EQ(d.count(), 48960);
}

TEST(skipped_state_counts_two_like_pjrc) {
  QuadratureDecoder d;
  d.begin(false, false);
  d.update(true, true);  // both channels changed between interrupts
  CHECK_EQ(d.count(), 2);
}
