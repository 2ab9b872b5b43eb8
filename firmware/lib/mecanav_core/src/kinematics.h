// Mecanum kinematics (seed thesis §2.2/§3.2); wheel order 1 FL, 2 FR, 3 RL, 4 RR.
#pragma once

namespace mecanav {

struct Twist2D { float vx_mps, vy_mps, wz_rad_s; };

// v1 = vx - vy - (a+b) w, v2 = vx + vy + (a+b) w,
// v3 = vx + vy - (a+b) w, v4 = vx - vy + (a+b) w   (wheel surface speeds, m/s).
void inverse_kinematics(const Twist2D& t, float half_wheelbase_m, float half_track_m,
                        float wheel_mps[4]);

// If some |v_i| exceeds max_wheel_mps, scales all four by the same factor so the
// largest is max_wheel_mps (the body keeps its direction of motion and its
// turning centre); a non-finite v_i zeroes all four.
void desaturate(float wheel_mps[4], float max_wheel_mps);

// The 3-row pseudo-inverse: vx = sum/4, vy = (-v1+v2+v3-v4)/4,
// w = (-v1+v2-v3+v4) / (4 (a+b)).
Twist2D forward_kinematics(const float wheel_mps[4], float half_wheelbase_m,
                           float half_track_m);

}  // namespace mecanav
