// The Due <-> Pi link: messages, packet codec and framing (see protocol/PROTOCOL.md).
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace mecanav {

constexpr uint8_t kProtocolVersion = 1;
constexpr size_t kMaxPacket = 128;  // header + body + CRC, either direction
constexpr size_t kMaxFrame = kMaxPacket + kMaxPacket / 254 + 1;

enum MsgType : uint8_t {
  kHello = 0x01,
  kWheelCommand = 0x02,
  kBodyCommand = 0x03,
  kPidConfig = 0x04,
  kBaseConfig = 0x05,
  kTelemetry = 0x80,
  kHelloReply = 0x81,
  kConfigAck = 0x82,
};

enum Flag : uint16_t {
  kFlagWatchdog = 0x0001,
  kFlagDmpFailed = 0x0002,
  kFlagImuStale = 0x0004,
  kFlagPwmSaturated = 0x0008,
  kFlagDefaultConfig = 0x0010,
};

struct Hello { uint32_t nonce; };
struct WheelCommand { uint16_t cmd_seq; float target_mps[4]; };
struct BodyCommand { uint16_t cmd_seq; float vx_mps, vy_mps, wz_rad_s; };
struct PidConfig {
  float kp, ki, kd, kff;  // PWM per m/s, per m, per m/s^2 (x s), per m/s
  float i_limit_pwm;      // bound on |ki * integral|
  float max_wheel_mps;    // targets are clamped to this
  uint16_t pwm_max;       // <= 255
};
struct BaseConfig {
  float wheel_diameter_m, half_wheelbase_m, half_track_m;
  uint32_t counts_per_rev, telemetry_period_us, watchdog_timeout_us;
};
struct HelloReply {
  uint32_t nonce;
  uint8_t protocol_version, fw_major, fw_minor, fw_patch;
  uint32_t counts_per_rev, telemetry_period_us, control_period_us;
};
struct ConfigAck { uint8_t acked_type, status; };
struct Telemetry {
  uint32_t seq, micros;
  int32_t counts[4];
  float speed_mps[4], target_mps[4];
  int16_t pwm[4];
  float quat_wxyz[4], gyro_rad_s[3], accel_mps2[3];
  uint16_t control_period_us, busy_us_max, flags, cmd_seq, rx_bad, tx_dropped;
  uint8_t dmp_status;
};

// Body sizes (bytes between the type byte and the CRC).
constexpr size_t kBodyHello = 4, kBodyWheelCommand = 18, kBodyBodyCommand = 14,
                 kBodyPidConfig = 26, kBodyBaseConfig = 24, kBodyTelemetry = 117,
                 kBodyHelloReply = 20, kBodyConfigAck = 2;

size_t body_size(uint8_t type);  // 0 for an unknown type

// A decoded packet: the type plus one of the bodies.
struct Packet {
  uint8_t type;
  union {
    Hello hello;
    WheelCommand wheel_command;
    BodyCommand body_command;
    PidConfig pid_config;
    BaseConfig base_config;
    HelloReply hello_reply;
    ConfigAck config_ack;
    Telemetry telemetry;
  };
};

enum class DecodeResult : uint8_t { kOk, kTooShort, kBadCrc, kBadVersion, kUnknownType, kBadLength };

// Packet (COBS removed) -> Packet.
DecodeResult decode_packet(const uint8_t* p, size_t n, Packet* out);

// Packet -> bytes of the packet (no COBS). Returns its length, 0 if cap is short.
size_t encode_packet(const Packet& pkt, uint8_t* out, size_t cap);

// Packet -> COBS frame with its trailing 0x00. Returns its length, 0 if cap is short.
size_t encode_frame(const Packet& pkt, uint8_t* out, size_t cap);

// Splits a byte stream on 0x00 and decodes each frame; counts failures, never fails.
class FrameDecoder {
 public:
  // Feeds one byte; returns true when it completed a valid packet (then in *out).
  bool push(uint8_t byte, Packet* out);
  uint32_t bad_frames() const { return bad_frames_; }
  uint32_t good_frames() const { return good_frames_; }

 private:
  uint8_t buf_[kMaxFrame];
  size_t len_ = 0;
  bool discarding_ = false;
  uint32_t bad_frames_ = 0;
  uint32_t good_frames_ = 0;
};

}  // namespace mecanav
