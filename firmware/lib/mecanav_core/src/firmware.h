// The firmware's core: wheel-speed loops, kinematics, watchdog, IMU and the link.
// Hardware-free: the Due HAL (src/main.cpp), the host tests and the host library
// all drive this one class with times, encoder counts, DMP packets and bytes.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "dmp.h"
#include "pid.h"
#include "protocol.h"

namespace mecanav {

// 1.1.0: BODY_COMMAND scales the wheels down together; 4x/2x/1x encoder counting.
constexpr uint8_t kFwMajor = 1, kFwMinor = 1, kFwPatch = 0;

struct FirmwareConfig {
  // Seed robot (thesis §2.2, docs/devices.md); gains tuned on the first-order motor
  // model in tests/test_pid.cpp (320 rpm no-load -> 1.257 m/s at PWM 255).
  PidConfig pid = {300.0f, 1000.0f, 0.0f, 200.0f, 100.0f, 1.25f, 255};
  BaseConfig base = {0.075f, 0.1f, 0.1f, 48960u, 20000u, 300000u};
  uint32_t control_period_us = 10000;
  uint32_t imu_stale_us = 100000;
  DmpScale dmp;
};

class Firmware {
 public:
  explicit Firmware(const FirmwareConfig& cfg = FirmwareConfig());

  // i2cdevlib dmpInitialize() status: 0 = DMP running, 1 = memory load failed,
  // 2 = configuration update failed. Non-zero sets kFlagDmpFailed.
  void set_dmp_status(uint8_t status);

  // One pass of the main loop at now_us (wrapping microsecond clock): applies
  // received commands, runs the PID when a control period has passed, checks the
  // watchdog, parses dmp_packet if not null (42 bytes) and queues telemetry.
  // pwm_out receives the PWM to apply now, -pwm_max..pwm_max per wheel.
  void step(uint32_t now_us, const int32_t counts[4], const uint8_t* dmp_packet,
            int16_t pwm_out[4]);

  // Bytes from the host; decoded immediately, acted on at the next step().
  void feed_rx(const uint8_t* bytes, size_t n);
  // Moves up to cap queued bytes for the host into buf; returns how many.
  size_t take_tx(uint8_t* buf, size_t cap);
  // Time the caller spent in one loop pass; the maximum goes out in telemetry.
  void note_busy_us(uint32_t us);

  const Telemetry& telemetry() const { return telem_; }
  uint16_t flags() const { return telem_.flags; }

 private:
  void handle(const Packet& p);
  void control(uint32_t now_us, const int32_t counts[4]);
  void stop_motors();
  void queue(const Packet& p);
  void send_telemetry(uint32_t now_us);
  bool watchdog_tripped(uint32_t now_us) const;

  FirmwareConfig cfg_;
  WheelPid pid_[4];
  FrameDecoder rx_;
  Telemetry telem_ = {};
  float target_mps_[4] = {0, 0, 0, 0};
  int16_t pwm_[4] = {0, 0, 0, 0};
  int32_t last_counts_[4] = {0, 0, 0, 0};
  uint32_t last_control_us_ = 0, last_telemetry_us_ = 0, last_cmd_us_ = 0,
           last_imu_us_ = 0, busy_max_us_ = 0, seq_ = 0, tx_dropped_ = 0;
  uint16_t cmd_seq_ = 0;
  uint8_t dmp_status_ = 0;
  bool started_ = false, have_cmd_ = false, cmd_pending_ = false, have_imu_ = false,
       default_config_ = true;
  ImuSample imu_ = {{1, 0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  uint8_t tx_[1024];
  size_t tx_head_ = 0, tx_len_ = 0;
};

}  // namespace mecanav
