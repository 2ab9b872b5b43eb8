// Mecanum kinematics: seed §2.2 worked cases and inverse-then-forward identity.
#include <random>

#include "harness.h"
#include "kinematics.h"

using namespace mecanav;

TEST(pure_forward_motion_turns_all_wheels_equally) {
  float v[4];
  inverse_kinematics({0.5f, 0.0f, 0.0f}, 0.1f, 0.1f, v);
  for (float w : v) CHECK_NEAR(w, 0.5, 1e-7);
}

TEST(sideways_motion_follows_the_seed_sign_pattern) {
  // Seed §2.2: v = [vx - vy, vx + vy, vx + vy, vx - vy] for w = 0.
  float v[4];
  inverse_kinematics({0.0f, 0.3f, 0.0f}, 0.1f, 0.1f, v);
  CHECK_NEAR(v[0], -0.3, 1e-7);
  CHECK_NEAR(v[1], 0.3, 1e-7);
  CHECK_NEAR(v[2], 0.3, 1e-7);
  CHECK_NEAR(v[3], -0.3, 1e-7);
}

TEST(rotation_spins_left_and_right_wheels_opposite) {
  float v[4];
  inverse_kinematics({0.0f, 0.0f, 1.0f}, 0.1f, 0.1f, v);  // (a+b) w = 0.2 m/s
  CHECK_NEAR(v[0], -0.2, 1e-7);
  CHECK_NEAR(v[1], 0.2, 1e-7);
  CHECK_NEAR(v[2], -0.2, 1e-7);
  CHECK_NEAR(v[3], 0.2, 1e-7);
}

TEST(inverse_then_forward_is_identity_on_random_twists) {
  std::mt19937 rng(0);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f), g(0.05f, 0.4f);
  for (int i = 0; i < 1000; ++i) {
    const Twist2D t = {u(rng), u(rng), u(rng)};
    const float a = g(rng), b = g(rng);
    float v[4];
    inverse_kinematics(t, a, b, v);
    const Twist2D r = forward_kinematics(v, a, b);
    CHECK_NEAR(r.vx_mps, t.vx_mps, 1e-5);
    CHECK_NEAR(r.vy_mps, t.vy_mps, 1e-5);
    CHECK_NEAR(r.wz_rad_s, t.wz_rad_s, 1e-4);
  }
}

TEST(desaturate_scales_all_wheels_together_keeping_direction) {
  float v[4];
  inverse_kinematics({1.0f, 1.0f, 0.0f}, 0.1f, 0.1f, v);  // wheels 0, 2, 2, 0
  desaturate(v, 1.25f);
  CHECK_NEAR(v[0], 0.0, 1e-7);
  CHECK_NEAR(v[1], 1.25, 1e-6);
  CHECK_NEAR(v[2], 1.25, 1e-6);
  CHECK_NEAR(v[3], 0.0, 1e-7);
  const Twist2D t = forward_kinematics(v, 0.1f, 0.1f);
  CHECK_NEAR(t.vx_mps, t.vy_mps, 1e-7);  // still diagonal
}

TEST(desaturate_leaves_speeds_under_the_ceiling_alone) {
  float v[4] = {0.5f, -0.7f, 0.2f, 1.25f};
  desaturate(v, 1.25f);
  CHECK_NEAR(v[1], -0.7, 1e-7);
  CHECK_NEAR(v[3], 1.25, 1e-7);
}
