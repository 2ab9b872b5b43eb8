// DMP FIFO packet parsing against the shared vectors (docs/devices.md layout).
#include "dmp.h"
#include "harness.h"
#include "vectors.h"

using namespace mecanav;

TEST(dmp_packets_parse_to_quaternion_gyro_and_accel) {
  const DmpScale s;
  for (const json::Value& c : vectors()["dmp"].arr) {
    std::vector<unsigned char> p = json::hex(c["packet"].str);
    CHECK_EQ(p.size(), static_cast<size_t>(kDmpPacketBytes));
    ImuSample out;
    parse_dmp_packet(p.data(), s, &out);
    for (int i = 0; i < 4; ++i) CHECK_NEAR(out.quat_wxyz[i], c["quat_wxyz"][i].num, 1e-7);
    for (int i = 0; i < 3; ++i) {
      CHECK_NEAR(out.gyro_rad_s[i], c["gyro_raw"][i].num / 16.4 * M_PI / 180.0, 1e-5);
      CHECK_NEAR(out.accel_mps2[i], c["accel_raw"][i].num / 8192.0 * 9.80665, 1e-4);
    }
  }
}

TEST(level_sensor_at_rest_reads_one_g_up) {
  const std::vector<unsigned char> p = json::hex(vectors()["dmp"][0]["packet"].str);
  ImuSample out;
  parse_dmp_packet(p.data(), DmpScale(), &out);
  CHECK_NEAR(out.quat_wxyz[0], 1.0, 1e-9);
  CHECK_NEAR(out.accel_mps2[2], 9.80665, 1e-5);
}
