// Parses the DMP FIFO packet the way i2cdevlib's dmpGetQuaternion/Gyro/Accel do.
#include "dmp.h"

namespace mecanav {
namespace {

float high16(const uint8_t* p) {
  return static_cast<float>(static_cast<int16_t>((p[0] << 8) | p[1]));
}

constexpr float kDegToRad = 3.14159265358979f / 180.0f;
constexpr float kGravity = 9.80665f;

}  // namespace

void parse_dmp_packet(const uint8_t p[kDmpPacketBytes], const DmpScale& s, ImuSample* out) {
  for (int i = 0; i < 4; ++i) out->quat_wxyz[i] = high16(p + 4 * i) / 16384.0f;
  for (int i = 0; i < 3; ++i) {
    out->gyro_rad_s[i] = high16(p + 16 + 4 * i) / s.gyro_lsb_per_dps * kDegToRad;
    out->accel_mps2[i] = high16(p + 28 + 4 * i) / s.accel_lsb_per_g * kGravity;
  }
}

}  // namespace mecanav
