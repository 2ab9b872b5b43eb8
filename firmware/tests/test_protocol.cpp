// Protocol tests against the shared vectors: CRC, COBS, every message both ways.
#include <cstring>
#include <vector>

#include "cobs.h"
#include "crc16.h"
#include "harness.h"
#include "protocol.h"
#include "vectors.h"

using namespace mecanav;
using Bytes = std::vector<unsigned char>;

TEST(crc16_check_value_is_0x29B1) {
  const char* s = "123456789";
  CHECK_EQ(crc16_ccitt_false(reinterpret_cast<const uint8_t*>(s), 9), 0x29B1);
}

TEST(crc16_matches_vectors) {
  for (const json::Value& c : vectors()["crc16_ccitt_false"].arr) {
    Bytes d = json::hex(c["data"].str);
    CHECK_EQ(crc16_ccitt_false(d.data(), d.size()), static_cast<int>(c["crc"].num));
  }
}

TEST(cobs_encode_and_decode_match_vectors) {
  for (const json::Value& c : vectors()["cobs"].arr) {
    Bytes d = json::hex(c["decoded"].str), e = json::hex(c["encoded"].str);
    uint8_t out[600];
    const size_t n = cobs_encode(d.data(), d.size(), out, sizeof out);
    CHECK(Bytes(out, out + n) == e);
    CHECK(std::memchr(out, 0, n) == nullptr);
    size_t m = 0;
    CHECK(cobs_decode(e.data(), e.size(), out, sizeof out, &m));
    CHECK(Bytes(out, out + m) == d);
  }
}

TEST(cobs_rejects_invalid_frames) {
  for (const json::Value& c : vectors()["cobs_invalid"].arr) {
    Bytes e = json::hex(c.str);
    uint8_t out[600];
    size_t m = 0;
    const bool ok = cobs_decode(e.data(), e.size(), out, sizeof out, &m);
    // Either COBS itself fails or what comes out is not a valid packet.
    Packet p;
    CHECK(!ok || decode_packet(out, m, &p) != DecodeResult::kOk);
  }
}

TEST(cobs_encode_refuses_a_short_buffer) {
  uint8_t in[10] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  uint8_t out[10];
  CHECK_EQ(cobs_encode(in, sizeof in, out, sizeof out), static_cast<size_t>(0));
}

namespace {

void f4(const json::Value& a, const float* v, int n) {
  for (int i = 0; i < n; ++i) CHECK_EQ(v[i], static_cast<float>(a[i].num));
}

void check_fields(const Packet& p, const json::Value& f) {
  switch (p.type) {
    case kHello: CHECK_EQ(p.hello.nonce, static_cast<uint32_t>(f["nonce"].num)); break;
    case kWheelCommand:
      CHECK_EQ(p.wheel_command.cmd_seq, static_cast<uint16_t>(f["cmd_seq"].num));
      f4(f["target_mps"], p.wheel_command.target_mps, 4);
      break;
    case kBodyCommand:
      CHECK_EQ(p.body_command.cmd_seq, static_cast<uint16_t>(f["cmd_seq"].num));
      CHECK_EQ(p.body_command.vx_mps, static_cast<float>(f["vx_mps"].num));
      CHECK_EQ(p.body_command.vy_mps, static_cast<float>(f["vy_mps"].num));
      CHECK_EQ(p.body_command.wz_rad_s, static_cast<float>(f["wz_rad_s"].num));
      break;
    case kPidConfig:
      CHECK_EQ(p.pid_config.kp, static_cast<float>(f["kp"].num));
      CHECK_EQ(p.pid_config.ki, static_cast<float>(f["ki"].num));
      CHECK_EQ(p.pid_config.kff, static_cast<float>(f["kff"].num));
      CHECK_EQ(p.pid_config.i_limit_pwm, static_cast<float>(f["i_limit_pwm"].num));
      CHECK_EQ(p.pid_config.max_wheel_mps, static_cast<float>(f["max_wheel_mps"].num));
      CHECK_EQ(p.pid_config.pwm_max, static_cast<uint16_t>(f["pwm_max"].num));
      break;
    case kBaseConfig:
      CHECK_EQ(p.base_config.wheel_diameter_m, static_cast<float>(f["wheel_diameter_m"].num));
      CHECK_EQ(p.base_config.half_track_m, static_cast<float>(f["half_track_m"].num));
      CHECK_EQ(p.base_config.counts_per_rev, static_cast<uint32_t>(f["counts_per_rev"].num));
      CHECK_EQ(p.base_config.watchdog_timeout_us,
               static_cast<uint32_t>(f["watchdog_timeout_us"].num));
      break;
    case kHelloReply:
      CHECK_EQ(p.hello_reply.nonce, static_cast<uint32_t>(f["nonce"].num));
      CHECK_EQ(p.hello_reply.protocol_version, static_cast<uint8_t>(f["protocol_version"].num));
      CHECK_EQ(p.hello_reply.control_period_us,
               static_cast<uint32_t>(f["control_period_us"].num));
      break;
    case kConfigAck:
      CHECK_EQ(p.config_ack.acked_type, static_cast<uint8_t>(f["acked_type"].num));
      CHECK_EQ(p.config_ack.status, static_cast<uint8_t>(f["status"].num));
      break;
    case kTelemetry: {
      const Telemetry& t = p.telemetry;
      CHECK_EQ(t.seq, static_cast<uint32_t>(f["seq"].num));
      CHECK_EQ(t.micros, static_cast<uint32_t>(f["micros"].num));
      for (int i = 0; i < 4; ++i) {
        CHECK_EQ(t.counts[i], static_cast<int32_t>(f["counts"][i].num));
        CHECK_EQ(t.pwm[i], static_cast<int16_t>(f["pwm"][i].num));
      }
      f4(f["speed_mps"], t.speed_mps, 4);
      f4(f["target_mps"], t.target_mps, 4);
      const json::Value& q = f["orientation"];
      CHECK_EQ(t.quat_wxyz[0], static_cast<float>(q["w"].num));
      CHECK_EQ(t.quat_wxyz[3], static_cast<float>(q["z"].num));
      CHECK_EQ(t.gyro_rad_s[2], static_cast<float>(f["gyro_rad_s"]["z"].num));
      CHECK_EQ(t.accel_mps2[2], static_cast<float>(f["accel_mps2"]["z"].num));
      CHECK_EQ(t.flags, static_cast<uint16_t>(f["flags"].num));
      CHECK_EQ(t.busy_us_max, static_cast<uint16_t>(f["busy_us_max"].num));
      CHECK_EQ(t.cmd_seq, static_cast<uint16_t>(f["cmd_seq"].num));
      CHECK_EQ(t.rx_bad, static_cast<uint16_t>(f["rx_bad"].num));
      CHECK_EQ(t.dmp_status, static_cast<uint8_t>(f["dmp_status"].num));
      break;
    }
    default: CHECK(false);
  }
}

}  // namespace

TEST(every_vector_message_decodes_to_its_fields_and_reencodes_to_its_bytes) {
  const json::Value& msgs = vectors()["messages"];
  CHECK_EQ(msgs.size(), static_cast<size_t>(8));
  for (const json::Value& m : msgs.arr) {
    Bytes packet = json::hex(m["packet"].str), frame = json::hex(m["frame"].str);
    Packet p;
    CHECK(decode_packet(packet.data(), packet.size(), &p) == DecodeResult::kOk);
    CHECK_EQ(static_cast<int>(p.type), static_cast<int>(m["type"].num));
    check_fields(p, m["fields"]);
    uint8_t out[kMaxFrame + 1];
    const size_t n = encode_packet(p, out, sizeof out);
    CHECK(Bytes(out, out + n) == packet);
    const size_t k = encode_frame(p, out, sizeof out);
    CHECK(Bytes(out, out + k) == frame);
    CHECK_EQ(body_size(p.type) + 4, packet.size());
  }
}

TEST(decoder_reports_crc_version_type_and_length_errors) {
  Bytes good = json::hex(vectors()["messages"][0]["packet"].str);
  Packet p;
  Bytes bad = good;
  bad[2] ^= 0x01;
  CHECK(decode_packet(bad.data(), bad.size(), &p) == DecodeResult::kBadCrc);
  CHECK(decode_packet(good.data(), 3, &p) == DecodeResult::kTooShort);
  auto refresh = [](Bytes& b) {
    const uint16_t c = crc16_ccitt_false(b.data(), b.size() - 2);
    b[b.size() - 2] = c >> 8;
    b[b.size() - 1] = c & 0xFF;
  };
  bad = good;
  bad[0] = 2;
  refresh(bad);
  CHECK(decode_packet(bad.data(), bad.size(), &p) == DecodeResult::kBadVersion);
  bad = good;
  bad[1] = 0x7F;
  refresh(bad);
  CHECK(decode_packet(bad.data(), bad.size(), &p) == DecodeResult::kUnknownType);
  bad = good;
  bad.insert(bad.begin() + 2, 0xAA);
  refresh(bad);
  CHECK(decode_packet(bad.data(), bad.size(), &p) == DecodeResult::kBadLength);
}

TEST(frame_decoder_survives_garbage_and_resynchronises) {
  Bytes frame = json::hex(vectors()["messages"][1]["frame"].str);
  Bytes stream = {0x13, 0x37, 0xFF, 0x00, 0x00};  // junk frame, empty frame
  stream.insert(stream.end(), frame.begin(), frame.end());
  for (int i = 0; i < 300; ++i) stream.push_back(0x55);  // oversized run
  stream.push_back(0x00);
  Bytes cut(frame.begin(), frame.begin() + 5);  // truncated frame
  stream.insert(stream.end(), cut.begin(), cut.end());
  stream.push_back(0x00);
  stream.insert(stream.end(), frame.begin(), frame.end());
  FrameDecoder d;
  Packet p;
  int good = 0;
  for (unsigned char b : stream) {
    if (d.push(b, &p)) {
      ++good;
      CHECK_EQ(static_cast<int>(p.type), static_cast<int>(kWheelCommand));
    }
  }
  CHECK_EQ(good, 2);
  CHECK_EQ(d.bad_frames(), 3u);
}
