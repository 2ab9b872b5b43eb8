// First-order DC gearmotor + encoder model used by the PID and firmware tests.
#pragma once
#include <cmath>
#include <cstdint>

// dv/dt = (gain * pwm - v) / tau; the encoder counts the travelled distance.
// Seed motor: 320 rpm no-load on 75 mm wheels -> 1.257 m/s at PWM 255.
struct MotorModel {
  double tau_s = 0.08;
  double gain_mps_per_pwm = 320.0 / 60.0 * M_PI * 0.075 / 255.0 * 0.9;  // 10% weak
  double v_mps = 0.0;
  double x_m = 0.0;
  double m_per_count = M_PI * 0.075 / 48960.0;

  void advance(int pwm, double dt_s) {
    const int substeps = 10;
    const double h = dt_s / substeps;
    for (int i = 0; i < substeps; ++i) {
      v_mps += h * (gain_mps_per_pwm * pwm - v_mps) / tau_s;
      x_m += h * v_mps;
    }
  }
  int32_t counts() const { return static_cast<int32_t>(std::floor(x_m / m_per_count)); }
};
