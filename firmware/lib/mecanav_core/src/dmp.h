// MPU6050 DMP (i2cdevlib MotionApps 2.0) 42-byte FIFO packet -> SI sample.
#pragma once
#include <stdint.h>

namespace mecanav {

constexpr int kDmpPacketBytes = 42;

struct ImuSample {
  float quat_wxyz[4];  // unit quaternion, sensor frame in its start frame
  float gyro_rad_s[3];
  float accel_mps2[3];
};

struct DmpScale {
  float gyro_lsb_per_dps = 16.4f;  // MotionApps 2.0 sets +-2000 dps
  float accel_lsb_per_g = 8192.0f; // docs/devices.md: +1 g = 8192
};

// Big-endian int32 fields, the value in the high int16: quaternion at 0,4,8,12
// (/16384), gyro at 16,20,24, accel at 28,32,36.
void parse_dmp_packet(const uint8_t p[kDmpPacketBytes], const DmpScale& s, ImuSample* out);

}  // namespace mecanav
