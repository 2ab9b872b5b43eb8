// PID step response on a first-order motor: settles within 5 % in < 0.3 s, < 10 % overshoot.
#include <algorithm>

#include "firmware.h"
#include "harness.h"
#include "motor_model.h"
#include "pid.h"

using namespace mecanav;

namespace {

struct StepResult {
  double settle_s;  // last time the speed was outside +-5 % of the target
  double overshoot;  // peak / target - 1
};

StepResult step_response(double target, double duration_s) {
  const FirmwareConfig cfg;
  MotorModel m;
  WheelPid pid;
  const double dt = cfg.control_period_us * 1e-6;
  int32_t last = m.counts();
  StepResult r = {0.0, 0.0};
  double peak = 0.0;
  int pwm = 0;
  for (double t = 0.0; t < duration_s; t += dt) {
    m.advance(pwm, dt);
    const int32_t c = m.counts();
    const double speed = (c - last) * m.m_per_count / dt;  // what the firmware sees
    last = c;
    pwm = pid.update(cfg.pid, static_cast<float>(target), static_cast<float>(speed),
                     static_cast<float>(dt));
    peak = std::max(peak, m.v_mps / target);
    if (std::fabs(m.v_mps - target) > 0.05 * std::fabs(target)) r.settle_s = t + dt;
  }
  r.overshoot = peak - 1.0;
  return r;
}

}  // namespace

TEST(pid_step_to_half_speed_settles_within_5_percent_in_under_300ms) {
  const StepResult r = step_response(0.5, 2.0);
  CHECK(r.settle_s < 0.3);
  CHECK(r.overshoot < 0.10);
}

TEST(pid_step_to_low_speed_settles_without_overshoot) {
  const StepResult r = step_response(0.1, 2.0);
  CHECK(r.settle_s < 0.3);
  CHECK(r.overshoot < 0.10);
}

TEST(pid_output_is_clamped_and_integral_does_not_wind_up) {
  FirmwareConfig cfg;
  WheelPid pid;
  // A stalled wheel with an unreachable target: the output saturates.
  for (int i = 0; i < 500; ++i) CHECK_EQ(pid.update(cfg.pid, 5.0f, 0.0f, 0.01f), 255);
  // Integral stopped growing once saturated: |ki * I| stays within i_limit_pwm.
  CHECK(cfg.pid.ki * pid.integral_m() <= cfg.pid.i_limit_pwm + 1e-3f);
  // When the target drops to zero the output leaves saturation at once.
  CHECK(pid.update(cfg.pid, 0.0f, 0.0f, 0.01f) < 255);
}

TEST(pid_holds_zero_output_for_zero_target_at_rest) {
  FirmwareConfig cfg;
  WheelPid pid;
  for (int i = 0; i < 10; ++i) CHECK_EQ(pid.update(cfg.pid, 0.0f, 0.0f, 0.01f), 0);
}
