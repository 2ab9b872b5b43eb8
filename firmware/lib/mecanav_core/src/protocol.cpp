// Packet codec for the link: little-endian bodies, CRC-16 big-endian trailer.
#include "protocol.h"

#include <string.h>

#include "cobs.h"
#include "crc16.h"

namespace mecanav {
namespace {

class Writer {
 public:
  explicit Writer(uint8_t* p) : p_(p) {}
  void u8(uint8_t v) { p_[n_++] = v; }
  void u16(uint16_t v) { u8(v & 0xFF); u8(v >> 8); }
  void u32(uint32_t v) { u16(v & 0xFFFF); u16(v >> 16); }
  void i16(int16_t v) { u16(static_cast<uint16_t>(v)); }
  void i32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  void f32(float v) { uint32_t u; memcpy(&u, &v, 4); u32(u); }
  size_t size() const { return n_; }

 private:
  uint8_t* p_;
  size_t n_ = 0;
};

class Reader {
 public:
  explicit Reader(const uint8_t* p) : p_(p) {}
  uint8_t u8() { return p_[n_++]; }
  uint16_t u16() { uint16_t lo = u8(); return static_cast<uint16_t>(lo | (u8() << 8)); }
  uint32_t u32() { uint32_t lo = u16(); return lo | (static_cast<uint32_t>(u16()) << 16); }
  int16_t i16() { return static_cast<int16_t>(u16()); }
  int32_t i32() { return static_cast<int32_t>(u32()); }
  float f32() { uint32_t u = u32(); float v; memcpy(&v, &u, 4); return v; }

 private:
  const uint8_t* p_;
  size_t n_ = 0;
};

void write_body(const Packet& k, Writer& w) {
  switch (k.type) {
    case kHello: w.u32(k.hello.nonce); break;
    case kWheelCommand:
      w.u16(k.wheel_command.cmd_seq);
      for (float v : k.wheel_command.target_mps) w.f32(v);
      break;
    case kBodyCommand:
      w.u16(k.body_command.cmd_seq);
      w.f32(k.body_command.vx_mps); w.f32(k.body_command.vy_mps); w.f32(k.body_command.wz_rad_s);
      break;
    case kPidConfig: {
      const PidConfig& c = k.pid_config;
      w.f32(c.kp); w.f32(c.ki); w.f32(c.kd); w.f32(c.kff);
      w.f32(c.i_limit_pwm); w.f32(c.max_wheel_mps); w.u16(c.pwm_max);
      break;
    }
    case kBaseConfig: {
      const BaseConfig& c = k.base_config;
      w.f32(c.wheel_diameter_m); w.f32(c.half_wheelbase_m); w.f32(c.half_track_m);
      w.u32(c.counts_per_rev); w.u32(c.telemetry_period_us); w.u32(c.watchdog_timeout_us);
      break;
    }
    case kHelloReply: {
      const HelloReply& r = k.hello_reply;
      w.u32(r.nonce); w.u8(r.protocol_version); w.u8(r.fw_major); w.u8(r.fw_minor);
      w.u8(r.fw_patch); w.u32(r.counts_per_rev); w.u32(r.telemetry_period_us);
      w.u32(r.control_period_us);
      break;
    }
    case kConfigAck: w.u8(k.config_ack.acked_type); w.u8(k.config_ack.status); break;
    case kTelemetry: {
      const Telemetry& t = k.telemetry;
      w.u32(t.seq); w.u32(t.micros);
      for (int32_t v : t.counts) w.i32(v);
      for (float v : t.speed_mps) w.f32(v);
      for (float v : t.target_mps) w.f32(v);
      for (int16_t v : t.pwm) w.i16(v);
      for (float v : t.quat_wxyz) w.f32(v);
      for (float v : t.gyro_rad_s) w.f32(v);
      for (float v : t.accel_mps2) w.f32(v);
      w.u16(t.control_period_us); w.u16(t.busy_us_max); w.u16(t.flags);
      w.u16(t.cmd_seq); w.u16(t.rx_bad); w.u16(t.tx_dropped); w.u8(t.dmp_status);
      break;
    }
    default: break;
  }
}

void read_body(Reader& r, Packet* k) {
  switch (k->type) {
    case kHello: k->hello.nonce = r.u32(); break;
    case kWheelCommand:
      k->wheel_command.cmd_seq = r.u16();
      for (float& v : k->wheel_command.target_mps) v = r.f32();
      break;
    case kBodyCommand:
      k->body_command.cmd_seq = r.u16();
      k->body_command.vx_mps = r.f32(); k->body_command.vy_mps = r.f32();
      k->body_command.wz_rad_s = r.f32();
      break;
    case kPidConfig: {
      PidConfig& c = k->pid_config;
      c.kp = r.f32(); c.ki = r.f32(); c.kd = r.f32(); c.kff = r.f32();
      c.i_limit_pwm = r.f32(); c.max_wheel_mps = r.f32(); c.pwm_max = r.u16();
      break;
    }
    case kBaseConfig: {
      BaseConfig& c = k->base_config;
      c.wheel_diameter_m = r.f32(); c.half_wheelbase_m = r.f32(); c.half_track_m = r.f32();
      c.counts_per_rev = r.u32(); c.telemetry_period_us = r.u32();
      c.watchdog_timeout_us = r.u32();
      break;
    }
    case kHelloReply: {
      HelloReply& h = k->hello_reply;
      h.nonce = r.u32(); h.protocol_version = r.u8(); h.fw_major = r.u8();
      h.fw_minor = r.u8(); h.fw_patch = r.u8(); h.counts_per_rev = r.u32();
      h.telemetry_period_us = r.u32(); h.control_period_us = r.u32();
      break;
    }
    case kConfigAck: k->config_ack.acked_type = r.u8(); k->config_ack.status = r.u8(); break;
    case kTelemetry: {
      Telemetry& t = k->telemetry;
      t.seq = r.u32(); t.micros = r.u32();
      for (int32_t& v : t.counts) v = r.i32();
      for (float& v : t.speed_mps) v = r.f32();
      for (float& v : t.target_mps) v = r.f32();
      for (int16_t& v : t.pwm) v = r.i16();
      for (float& v : t.quat_wxyz) v = r.f32();
      for (float& v : t.gyro_rad_s) v = r.f32();
      for (float& v : t.accel_mps2) v = r.f32();
      t.control_period_us = r.u16(); t.busy_us_max = r.u16(); t.flags = r.u16();
      t.cmd_seq = r.u16(); t.rx_bad = r.u16(); t.tx_dropped = r.u16(); t.dmp_status = r.u8();
      break;
    }
    default: break;
  }
}

}  // namespace

size_t body_size(uint8_t type) {
  switch (type) {
    case kHello: return kBodyHello;
    case kWheelCommand: return kBodyWheelCommand;
    case kBodyCommand: return kBodyBodyCommand;
    case kPidConfig: return kBodyPidConfig;
    case kBaseConfig: return kBodyBaseConfig;
    case kTelemetry: return kBodyTelemetry;
    case kHelloReply: return kBodyHelloReply;
    case kConfigAck: return kBodyConfigAck;
    default: return 0;
  }
}

DecodeResult decode_packet(const uint8_t* p, size_t n, Packet* out) {
  if (n < 4) return DecodeResult::kTooShort;
  const uint16_t crc = static_cast<uint16_t>((p[n - 2] << 8) | p[n - 1]);
  if (crc != crc16_ccitt_false(p, n - 2)) return DecodeResult::kBadCrc;
  if (p[0] != kProtocolVersion) return DecodeResult::kBadVersion;
  const size_t body = body_size(p[1]);
  if (body == 0) return DecodeResult::kUnknownType;
  if (n - 4 != body) return DecodeResult::kBadLength;
  out->type = p[1];
  Reader r(p + 2);
  read_body(r, out);
  return DecodeResult::kOk;
}

size_t encode_packet(const Packet& pkt, uint8_t* out, size_t cap) {
  const size_t body = body_size(pkt.type);
  if (body == 0 || cap < body + 4) return 0;
  out[0] = kProtocolVersion;
  out[1] = pkt.type;
  Writer w(out + 2);
  write_body(pkt, w);
  const uint16_t crc = crc16_ccitt_false(out, body + 2);
  out[body + 2] = static_cast<uint8_t>(crc >> 8);
  out[body + 3] = static_cast<uint8_t>(crc & 0xFF);
  return body + 4;
}

size_t encode_frame(const Packet& pkt, uint8_t* out, size_t cap) {
  uint8_t raw[kMaxPacket];
  const size_t n = encode_packet(pkt, raw, sizeof raw);
  if (n == 0) return 0;
  const size_t m = cobs_encode(raw, n, out, cap > 0 ? cap - 1 : 0);
  if (m == 0) return 0;
  out[m] = 0;
  return m + 1;
}

bool FrameDecoder::push(uint8_t byte, Packet* out) {
  if (byte != 0) {
    if (discarding_) return false;
    if (len_ == sizeof buf_) {  // oversized: drop until the next delimiter
      discarding_ = true;
      len_ = 0;
      ++bad_frames_;
      return false;
    }
    buf_[len_++] = byte;
    return false;
  }
  if (discarding_ || len_ == 0) {
    discarding_ = false;
    return false;
  }
  uint8_t raw[kMaxFrame];
  size_t n = 0;
  const bool framed = cobs_decode(buf_, len_, raw, sizeof raw, &n);
  len_ = 0;
  if (framed && decode_packet(raw, n, out) == DecodeResult::kOk) {
    ++good_frames_;
    return true;
  }
  ++bad_frames_;
  return false;
}

}  // namespace mecanav
