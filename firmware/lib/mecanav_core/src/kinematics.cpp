// Mecanum inverse kinematics and its least-squares (pseudo-inverse) forward map.
#include "kinematics.h"

#include <math.h>

namespace mecanav {

void inverse_kinematics(const Twist2D& t, float a, float b, float v[4]) {
  const float r = (a + b) * t.wz_rad_s;
  v[0] = t.vx_mps - t.vy_mps - r;
  v[1] = t.vx_mps + t.vy_mps + r;
  v[2] = t.vx_mps + t.vy_mps - r;
  v[3] = t.vx_mps - t.vy_mps + r;
}

void desaturate(float v[4], float max_wheel_mps) {
  float peak = 0.0f;
  for (int i = 0; i < 4; ++i) {
    if (!isfinite(v[i])) {
      for (int j = 0; j < 4; ++j) v[j] = 0.0f;
      return;
    }
    peak = fabsf(v[i]) > peak ? fabsf(v[i]) : peak;
  }
  if (peak <= max_wheel_mps) return;
  const float scale = max_wheel_mps / peak;
  for (int i = 0; i < 4; ++i) v[i] *= scale;
}

Twist2D forward_kinematics(const float v[4], float a, float b) {
  Twist2D t;
  t.vx_mps = 0.25f * (v[0] + v[1] + v[2] + v[3]);
  t.vy_mps = 0.25f * (-v[0] + v[1] + v[2] - v[3]);
  t.wz_rad_s = (-v[0] + v[1] - v[2] + v[3]) / (4.0f * (a + b));
  return t;
}

}  // namespace mecanav
