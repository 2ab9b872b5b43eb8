// Wheel-speed PID with feed-forward, integral clamp and conditional-integration anti-windup.
#pragma once
#include <stdint.h>

#include "protocol.h"

namespace mecanav {

class WheelPid {
 public:
  // u = kff*target + kp*e + ki*I - kd*d(measured)/dt, clamped to +-pwm_max.
  // I integrates e (m) only while it does not push a saturated output further,
  // and |ki*I| <= i_limit_pwm. Derivative acts on the measurement (no kick).
  int16_t update(const PidConfig& c, float target_mps, float measured_mps, float dt_s);
  void reset();
  float integral_m() const { return integral_m_; }

 private:
  float integral_m_ = 0.0f;
  float last_measured_mps_ = 0.0f;
  bool primed_ = false;
};

}  // namespace mecanav
