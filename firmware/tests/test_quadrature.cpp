// Quadrature decoding in the three counting modes, driven by simulated encoder
// waveforms and called only on the edges each mode's interrupts would see.
#include <stdlib.h>

#include "harness.h"
#include "quadrature.h"

using namespace mecanav;

namespace {
// Gray sequence with channel B leading channel A: (a, b) at 4x position p mod 4.
const bool kSeq[4][2] = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};

// An encoder shaft at a position in 4x counts, and the decoder its ISRs feed.
struct Encoder {
  explicit Encoder(EdgeCounting mode) : d(mode) { d.begin(false, false); }
  QuadratureDecoder d;
  long p = 0;
  // One 4x step forward (+1) or back (-1); the decoder is called as the Due's
  // interrupts would call it in its mode.
  void move(int dir) {
    const int old = static_cast<int>(((p % 4) + 4) % 4);
    p += dir;
    const int now = static_cast<int>(((p % 4) + 4) % 4);
    const bool a0 = kSeq[old][0], a = kSeq[now][0], b = kSeq[now][1];
    switch (d.mode()) {
      case EdgeCounting::k4x: d.update(a, b); break;            // A or B changed
      case EdgeCounting::k2x: if (a != a0) d.update(a, b); break;  // A changed
      case EdgeCounting::k1x: if (a && !a0) d.update(a, b); break;  // A rose
    }
  }
  void travel(long steps) {
    for (long i = 0; i < labs(steps); ++i) move(steps > 0 ? 1 : -1);
  }
};

const EdgeCounting kModes[3] = {EdgeCounting::k4x, EdgeCounting::k2x, EdgeCounting::k1x};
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

TEST(skipped_state_counts_two_like_pjrc) {
  QuadratureDecoder d;
  d.begin(false, false);
  d.update(true, true);  // both channels changed between interrupts
  CHECK_EQ(d.count(), 2);
}

TEST(one_wheel_turn_is_48960_counts_in_every_mode) {
  // 360 CPR x 34:1 gearbox x 4 edges (docs/devices.md); 2x and 1x scale their edges.
  for (EdgeCounting mode : kModes) {
    Encoder e(mode);
    e.travel(48960);
    CHECK_EQ(e.d.count(), 48960);
    e.travel(-48960);
    CHECK_EQ(e.d.count(), 0);
  }
}

TEST(counts_stay_within_the_modes_resolution_through_reversals) {
  // Forward and back by uneven amounts of at least one cycle (4 counts; shorter
  // reversals are the dither cases below), |count - position| in 4x counts at
  // every step: 0 for 4x; 1 for 2x (between A edges); 4 for 1x (forward counts
  // at A's rise between phases 1 and 2, backward at its rise between 0 and 3:
  // after a reversal up to a whole cycle of hysteresis).
  const long legs[] = {1001, -37, 250, -999, 4, -5, 77, -500};
  const long bound[] = {0, 1, 4};
  for (int m = 0; m < 3; ++m) {
    Encoder e(kModes[m]);
    long worst = 0;
    for (long leg : legs)
      for (long i = 0; i < labs(leg); ++i) {
        e.move(leg > 0 ? 1 : -1);
        const long err = labs(static_cast<long>(e.d.count()) - e.p);
        worst = err > worst ? err : worst;
      }
    CHECK_EQ(worst, bound[m]);
  }
}

TEST(two_x_survives_a_wheel_dithering_on_an_a_edge) {
  Encoder e(EdgeCounting::k2x);
  e.travel(1);  // at 01: the next forward step raises A
  for (int i = 0; i < 100; ++i) {
    e.move(1);
    e.move(-1);
  }
  CHECK(labs(static_cast<long>(e.d.count()) - e.p) <= 2);
}

TEST(one_x_miscounts_a_wheel_dithering_on_an_a_rising_edge) {
  // The documented price of 1x: the falling edge that would undo a count does
  // not interrupt, so each re-crossing of the same rising edge adds 4.
  Encoder e(EdgeCounting::k1x);
  e.travel(1);
  for (int i = 0; i < 100; ++i) {
    e.move(1);
    e.move(-1);
  }
  CHECK_EQ(e.d.count(), 400);
  CHECK_EQ(e.p, 1);
}
