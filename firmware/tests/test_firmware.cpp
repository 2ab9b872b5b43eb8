// The firmware core end to end: commands in, PWM and telemetry out, watchdog, DMP status.
#include <vector>

#include "firmware.h"
#include "harness.h"
#include "kinematics.h"
#include "motor_model.h"
#include "vectors.h"

using namespace mecanav;

namespace {

struct Rig {
  Firmware fw;
  MotorModel motor[4];
  int16_t pwm[4] = {0, 0, 0, 0};
  uint32_t now_us = 1000;
  std::vector<Packet> received;

  void send(const Packet& p) {
    uint8_t frame[kMaxFrame + 1];
    const size_t n = encode_frame(p, frame, sizeof frame);
    fw.feed_rx(frame, n);
  }
  void wheel_command(float v, uint16_t seq = 1) {
    Packet p;
    p.type = kWheelCommand;
    p.wheel_command = {seq, {v, v, v, v}};
    send(p);
  }
  // Runs the loop every 1 ms for duration_us, like the Due's main loop.
  void run(uint32_t duration_us, const uint8_t* dmp = nullptr) {
    const uint32_t end = now_us + duration_us;
    FrameDecoder dec;
    while (now_us != end) {
      int32_t counts[4];
      for (int i = 0; i < 4; ++i) {
        motor[i].advance(pwm[i], 1e-3);
        counts[i] = motor[i].counts();
      }
      now_us += 1000;
      fw.step(now_us, counts, dmp, pwm);
      uint8_t buf[256];
      Packet p;
      for (size_t n; (n = fw.take_tx(buf, sizeof buf)) > 0;)
        for (size_t i = 0; i < n; ++i)
          if (dec.push(buf[i], &p)) received.push_back(p);
    }
  }
  std::vector<Telemetry> telemetry() const {
    std::vector<Telemetry> out;
    for (const Packet& p : received)
      if (p.type == kTelemetry) out.push_back(p.telemetry);
    return out;
  }
};

}  // namespace

TEST(motors_stay_off_and_watchdog_flag_is_set_before_any_command) {
  Rig r;
  r.run(100000);
  for (int i = 0; i < 4; ++i) CHECK_EQ(r.pwm[i], 0);
  const auto t = r.telemetry();
  CHECK(!t.empty());
  CHECK(t.back().flags & kFlagWatchdog);
  CHECK(t.back().flags & kFlagDefaultConfig);
}

TEST(watchdog_stops_motors_after_300ms) {
  Rig r;
  r.wheel_command(0.5f);
  r.run(1000);  // the loop pass that receives the command stamps it
  r.run(299000);
  for (int i = 0; i < 4; ++i) CHECK(r.pwm[i] > 0);
  CHECK(!(r.telemetry().back().flags & kFlagWatchdog));
  r.run(1000);  // 300 ms after the command
  for (int i = 0; i < 4; ++i) CHECK_EQ(r.pwm[i], 0);
  r.run(40000);
  const Telemetry last = r.telemetry().back();
  CHECK(last.flags & kFlagWatchdog);
  for (int i = 0; i < 4; ++i) CHECK_EQ(last.target_mps[i], 0.0f);
}

TEST(fresh_commands_keep_the_watchdog_quiet) {
  Rig r;
  for (int k = 0; k < 10; ++k) {
    r.wheel_command(0.3f, static_cast<uint16_t>(k));
    r.run(200000);
    for (int i = 0; i < 4; ++i) CHECK(r.pwm[i] > 0);
  }
  CHECK(!(r.telemetry().back().flags & kFlagWatchdog));
  CHECK_EQ(r.telemetry().back().cmd_seq, 9);
}

TEST(wheels_reach_commanded_speed_in_closed_loop) {
  Rig r;
  for (int k = 0; k < 5; ++k) {
    r.wheel_command(0.4f);
    r.run(100000);
  }
  const Telemetry t = r.telemetry().back();
  for (int i = 0; i < 4; ++i) {
    CHECK_NEAR(r.motor[i].v_mps, 0.4, 0.02);
    CHECK_NEAR(t.speed_mps[i], 0.4, 0.02);
  }
}

TEST(body_command_drives_wheels_by_inverse_kinematics) {
  Rig r;
  Packet p;
  p.type = kBodyCommand;
  p.body_command = {3, 0.2f, 0.1f, 0.5f};
  float want[4];
  inverse_kinematics({0.2f, 0.1f, 0.5f}, 0.1f, 0.1f, want);
  for (int k = 0; k < 5; ++k) {
    r.send(p);
    r.run(100000);
  }
  const Telemetry t = r.telemetry().back();
  for (int i = 0; i < 4; ++i) {
    CHECK_NEAR(t.target_mps[i], want[i], 1e-6);
    CHECK_NEAR(r.motor[i].v_mps, want[i], 0.02);
  }
}

TEST(too_fast_body_command_is_scaled_down_keeping_its_direction) {
  Rig r;
  Packet p;
  p.type = kBodyCommand;
  p.body_command = {4, 1.0f, 1.0f, 0.0f};  // diagonal: wheels 0, 2, 2, 0 m/s
  r.send(p);
  r.run(20000);
  const Telemetry t = r.telemetry().back();
  CHECK_NEAR(t.target_mps[0], 0.0, 1e-7);
  CHECK_NEAR(t.target_mps[1], 1.25, 1e-6);  // max_wheel_mps
  CHECK_NEAR(t.target_mps[2], 1.25, 1e-6);
  CHECK_NEAR(t.target_mps[3], 0.0, 1e-7);
}

TEST(telemetry_runs_at_50hz_with_consecutive_sequence_numbers) {
  Rig r;
  r.run(1000000);
  const auto t = r.telemetry();
  CHECK_EQ(t.size(), static_cast<size_t>(50));
  for (size_t i = 1; i < t.size(); ++i) {
    CHECK_EQ(t[i].seq, t[i - 1].seq + 1);
    CHECK_EQ(t[i].micros - t[i - 1].micros, 20000u);
  }
}

TEST(hello_is_answered_with_versions_and_nonce) {
  Rig r;
  Packet p;
  p.type = kHello;
  p.hello.nonce = 0xCAFEF00D;
  r.send(p);
  r.run(1000);
  bool seen = false;
  for (const Packet& q : r.received) {
    if (q.type != kHelloReply) continue;
    seen = true;
    CHECK_EQ(q.hello_reply.nonce, 0xCAFEF00Du);
    CHECK_EQ(q.hello_reply.protocol_version, kProtocolVersion);
    CHECK_EQ(q.hello_reply.counts_per_rev, 48960u);
  }
  CHECK(seen);
}

TEST(bad_pid_config_is_rejected_and_good_one_accepted) {
  Rig r;
  Packet p;
  p.type = kPidConfig;
  p.pid_config = {1.0f, 1.0f, 0.0f, 1.0f, 10.0f, 1.0f, 300};  // pwm_max > 255
  r.send(p);
  p.pid_config.pwm_max = 200;
  r.send(p);
  r.run(20000);
  std::vector<ConfigAck> acks;
  for (const Packet& q : r.received)
    if (q.type == kConfigAck) acks.push_back(q.config_ack);
  CHECK_EQ(acks.size(), static_cast<size_t>(2));
  CHECK_EQ(acks[0].status, 1);
  CHECK_EQ(acks[1].status, 0);
  CHECK_EQ(acks[1].acked_type, static_cast<uint8_t>(kPidConfig));
  CHECK(!(r.telemetry().back().flags & kFlagDefaultConfig));
}

TEST(dmp_failure_is_flagged_with_its_status_code) {
  Rig r;
  r.fw.set_dmp_status(1);
  r.run(40000);
  const Telemetry t = r.telemetry().back();
  CHECK(t.flags & kFlagDmpFailed);
  CHECK(t.flags & kFlagImuStale);
  CHECK_EQ(t.dmp_status, 1);
}

TEST(fresh_dmp_packets_reach_telemetry_and_clear_the_stale_flag) {
  Rig r;
  const std::vector<unsigned char> p = json::hex(vectors()["dmp"][1]["packet"].str);
  r.run(40000, p.data());
  const Telemetry t = r.telemetry().back();
  CHECK(!(t.flags & (kFlagImuStale | kFlagDmpFailed)));
  CHECK_NEAR(t.quat_wxyz[0], 11585.0 / 16384.0, 1e-7);
  CHECK_NEAR(t.quat_wxyz[3], 11585.0 / 16384.0, 1e-7);
}

TEST(garbage_on_the_link_is_counted_not_obeyed) {
  Rig r;
  const uint8_t junk[] = {0x05, 0x01, 0x02, 0x00, 0xFF, 0x00, 0x03, 0x01, 0x02, 0x03, 0x00};
  r.fw.feed_rx(junk, sizeof junk);
  r.run(40000);
  const Telemetry t = r.telemetry().back();
  CHECK_EQ(t.rx_bad, 3);
  CHECK(t.flags & kFlagWatchdog);
  for (int i = 0; i < 4; ++i) CHECK_EQ(r.pwm[i], 0);
}

TEST(speed_is_right_across_encoder_counter_wrap) {
  Firmware fw;
  Packet p;
  p.type = kWheelCommand;
  p.wheel_command = {1, {0.0f, 0.0f, 0.0f, 0.0f}};
  uint8_t frame[64];
  fw.feed_rx(frame, encode_frame(p, frame, sizeof frame));
  int16_t pwm[4];
  int32_t c[4] = {INT32_MAX - 100, INT32_MAX - 100, 0, 0};
  fw.step(0, c, nullptr, pwm);
  // 10 ms later wheel 1 moved +200 counts through the wrap.
  int32_t d[4] = {INT32_MIN + 99, INT32_MAX - 100, 0, 0};
  fw.step(10000, d, nullptr, pwm);
  const double mpc = M_PI * 0.075 / 48960.0;
  CHECK_NEAR(fw.telemetry().speed_mps[0], 200 * mpc / 0.01, 1e-4);
  CHECK_NEAR(fw.telemetry().speed_mps[1], 0.0, 1e-9);
}
