// Firmware core: one step() per main-loop pass, everything timed from now_us.
#include "firmware.h"

#include <math.h>

#include "kinematics.h"

namespace mecanav {
namespace {

bool finite_nonneg(float v) { return isfinite(v) && v >= 0.0f; }

bool valid(const PidConfig& c) {
  return finite_nonneg(c.kp) && finite_nonneg(c.ki) && finite_nonneg(c.kd) &&
         finite_nonneg(c.kff) && finite_nonneg(c.i_limit_pwm) && isfinite(c.max_wheel_mps) &&
         c.max_wheel_mps > 0.0f && c.pwm_max >= 1 && c.pwm_max <= 255;
}

bool valid(const BaseConfig& c) {
  return isfinite(c.wheel_diameter_m) && c.wheel_diameter_m > 0.0f &&
         isfinite(c.half_wheelbase_m) && c.half_wheelbase_m > 0.0f &&
         isfinite(c.half_track_m) && c.half_track_m > 0.0f && c.counts_per_rev > 0 &&
         c.telemetry_period_us >= 5000 && c.telemetry_period_us <= 1000000 &&
         c.watchdog_timeout_us >= 20000 && c.watchdog_timeout_us <= 5000000;
}

float clampf(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

}  // namespace

Firmware::Firmware(const FirmwareConfig& cfg) : cfg_(cfg) {}

void Firmware::set_dmp_status(uint8_t status) { dmp_status_ = status; }

void Firmware::feed_rx(const uint8_t* bytes, size_t n) {
  Packet p;
  for (size_t i = 0; i < n; ++i) {
    if (rx_.push(bytes[i], &p)) handle(p);
  }
}

void Firmware::handle(const Packet& p) {
  Packet reply;
  switch (p.type) {
    case kHello:
      reply.type = kHelloReply;
      reply.hello_reply = {p.hello.nonce, kProtocolVersion, kFwMajor, kFwMinor, kFwPatch,
                           cfg_.base.counts_per_rev, cfg_.base.telemetry_period_us,
                           cfg_.control_period_us};
      queue(reply);
      return;
    case kWheelCommand:
      for (int i = 0; i < 4; ++i) target_mps_[i] = p.wheel_command.target_mps[i];
      cmd_seq_ = p.wheel_command.cmd_seq;
      break;
    case kBodyCommand: {
      const Twist2D t = {p.body_command.vx_mps, p.body_command.vy_mps,
                         p.body_command.wz_rad_s};
      inverse_kinematics(t, cfg_.base.half_wheelbase_m, cfg_.base.half_track_m, target_mps_);
      // Scale all four down together so the body moves in the commanded direction.
      desaturate(target_mps_, cfg_.pid.max_wheel_mps);
      cmd_seq_ = p.body_command.cmd_seq;
      break;
    }
    case kPidConfig:
    case kBaseConfig: {
      const bool ok = p.type == kPidConfig ? valid(p.pid_config) : valid(p.base_config);
      if (ok && p.type == kPidConfig) cfg_.pid = p.pid_config;
      if (ok && p.type == kBaseConfig) cfg_.base = p.base_config;
      if (ok) {
        default_config_ = false;
        for (WheelPid& w : pid_) w.reset();
      }
      reply.type = kConfigAck;
      reply.config_ack = {p.type, static_cast<uint8_t>(ok ? 0 : 1)};
      queue(reply);
      return;
    }
    default:  // firmware-to-host types arriving here are ignored
      return;
  }
  for (float& v : target_mps_) {
    if (!isfinite(v)) v = 0.0f;
    v = clampf(v, -cfg_.pid.max_wheel_mps, cfg_.pid.max_wheel_mps);
  }
  cmd_pending_ = true;
}

bool Firmware::watchdog_tripped(uint32_t now_us) const {
  return !have_cmd_ || now_us - last_cmd_us_ >= cfg_.base.watchdog_timeout_us;
}

void Firmware::stop_motors() {
  for (int i = 0; i < 4; ++i) {
    target_mps_[i] = 0.0f;
    pwm_[i] = 0;
    pid_[i].reset();
  }
}

void Firmware::control(uint32_t now_us, const int32_t counts[4]) {
  const uint32_t dt_us = now_us - last_control_us_;
  const float dt_s = static_cast<float>(dt_us) * 1e-6f;
  const float m_per_count = 3.14159265358979f * cfg_.base.wheel_diameter_m /
                            static_cast<float>(cfg_.base.counts_per_rev);
  const bool stopped = watchdog_tripped(now_us);
  for (int i = 0; i < 4; ++i) {
    // Unsigned difference: correct across int32 wrap of the counters.
    const int32_t delta = static_cast<int32_t>(static_cast<uint32_t>(counts[i]) -
                                               static_cast<uint32_t>(last_counts_[i]));
    last_counts_[i] = counts[i];
    const float speed = static_cast<float>(delta) * m_per_count / dt_s;
    telem_.speed_mps[i] = speed;
    if (!stopped) pwm_[i] = pid_[i].update(cfg_.pid, target_mps_[i], speed, dt_s);
  }
  if (stopped) stop_motors();
  telem_.control_period_us = static_cast<uint16_t>(dt_us > 0xFFFF ? 0xFFFF : dt_us);
  last_control_us_ = now_us;
}

void Firmware::step(uint32_t now_us, const int32_t counts[4], const uint8_t* dmp_packet,
                    int16_t pwm_out[4]) {
  if (!started_) {
    started_ = true;
    last_control_us_ = last_telemetry_us_ = now_us;
    for (int i = 0; i < 4; ++i) last_counts_[i] = counts[i];
    // Announce at once (telemetry then follows every period).
    last_telemetry_us_ = now_us - cfg_.base.telemetry_period_us;
  }
  if (cmd_pending_) {
    cmd_pending_ = false;
    have_cmd_ = true;
    last_cmd_us_ = now_us;
  }
  if (dmp_packet != nullptr) {
    parse_dmp_packet(dmp_packet, cfg_.dmp, &imu_);
    have_imu_ = true;
    last_imu_us_ = now_us;
  }
  if (now_us - last_control_us_ >= cfg_.control_period_us) control(now_us, counts);
  if (watchdog_tripped(now_us)) stop_motors();
  for (int i = 0; i < 4; ++i) {
    telem_.counts[i] = counts[i];
    pwm_out[i] = pwm_[i];
  }
  if (now_us - last_telemetry_us_ >= cfg_.base.telemetry_period_us) {
    const uint32_t late = now_us - last_telemetry_us_ - cfg_.base.telemetry_period_us;
    // Keep a fixed cadence, but do not try to catch up after a long stall.
    last_telemetry_us_ = late >= cfg_.base.telemetry_period_us
                             ? now_us
                             : last_telemetry_us_ + cfg_.base.telemetry_period_us;
    send_telemetry(now_us);
  }
}

void Firmware::send_telemetry(uint32_t now_us) {
  Telemetry& t = telem_;
  t.seq = seq_++;
  t.micros = now_us;
  uint16_t flags = 0;
  const int16_t limit = static_cast<int16_t>(cfg_.pid.pwm_max);
  for (int i = 0; i < 4; ++i) {
    t.target_mps[i] = target_mps_[i];
    t.pwm[i] = pwm_[i];
    if (pwm_[i] >= limit || pwm_[i] <= -limit) flags |= kFlagPwmSaturated;
  }
  for (int i = 0; i < 4; ++i) t.quat_wxyz[i] = imu_.quat_wxyz[i];
  for (int i = 0; i < 3; ++i) {
    t.gyro_rad_s[i] = imu_.gyro_rad_s[i];
    t.accel_mps2[i] = imu_.accel_mps2[i];
  }
  if (watchdog_tripped(now_us)) flags |= kFlagWatchdog;
  if (dmp_status_ != 0) flags |= kFlagDmpFailed;
  if (!have_imu_ || now_us - last_imu_us_ > cfg_.imu_stale_us) flags |= kFlagImuStale;
  if (default_config_) flags |= kFlagDefaultConfig;
  t.flags = flags;
  t.busy_us_max = static_cast<uint16_t>(busy_max_us_ > 0xFFFF ? 0xFFFF : busy_max_us_);
  busy_max_us_ = 0;
  t.cmd_seq = cmd_seq_;
  t.rx_bad = static_cast<uint16_t>(rx_.bad_frames());
  t.tx_dropped = static_cast<uint16_t>(tx_dropped_);
  t.dmp_status = dmp_status_;
  Packet p;
  p.type = kTelemetry;
  p.telemetry = t;
  queue(p);
}

void Firmware::note_busy_us(uint32_t us) {
  if (us > busy_max_us_) busy_max_us_ = us;
}

void Firmware::queue(const Packet& p) {
  uint8_t frame[kMaxFrame + 1];
  const size_t n = encode_frame(p, frame, sizeof frame);
  if (n == 0 || n > sizeof tx_ - tx_len_) {
    ++tx_dropped_;
    return;
  }
  for (size_t i = 0; i < n; ++i) tx_[(tx_head_ + tx_len_ + i) % sizeof tx_] = frame[i];
  tx_len_ += n;
}

size_t Firmware::take_tx(uint8_t* buf, size_t cap) {
  const size_t n = tx_len_ < cap ? tx_len_ : cap;
  for (size_t i = 0; i < n; ++i) buf[i] = tx_[(tx_head_ + i) % sizeof tx_];
  tx_head_ = (tx_head_ + n) % sizeof tx_;
  tx_len_ -= n;
  return n;
}

}  // namespace mecanav
