// Wheel-speed PID: PWM counts out, m/s in; the seed's gain-67 mixed units are gone.
#include "pid.h"

#include <math.h>

namespace mecanav {

int16_t WheelPid::update(const PidConfig& c, float target, float measured, float dt) {
  const float e = target - measured;
  float d = 0.0f;
  if (primed_ && dt > 0.0f) d = -(measured - last_measured_mps_) / dt;
  last_measured_mps_ = measured;
  primed_ = true;
  const float limit = static_cast<float>(c.pwm_max);
  const float base = c.kff * target + c.kp * e + c.kd * d;
  // Conditional integration: integrate only if the output is not saturated in
  // the direction the error would push it.
  const float trial = base + c.ki * (integral_m_ + e * dt);
  const bool saturated_up = trial > limit && e > 0.0f;
  const bool saturated_down = trial < -limit && e < 0.0f;
  if (!saturated_up && !saturated_down && dt > 0.0f) integral_m_ += e * dt;
  if (c.ki > 0.0f) {
    const float bound = c.i_limit_pwm / c.ki;
    if (integral_m_ > bound) integral_m_ = bound;
    if (integral_m_ < -bound) integral_m_ = -bound;
  } else {
    integral_m_ = 0.0f;
  }
  float u = base + c.ki * integral_m_;
  if (u > limit) u = limit;
  if (u < -limit) u = -limit;
  return static_cast<int16_t>(lroundf(u));
}

void WheelPid::reset() {
  integral_m_ = 0.0f;
  primed_ = false;
}

}  // namespace mecanav
