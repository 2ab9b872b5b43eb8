// run_once over a simulated HAL: serial in, PWM out, telemetry out through a small TX window.
#include <deque>
#include <vector>

#include "hal.h"
#include "harness.h"
#include "motor_model.h"

using namespace mecanav;

namespace {

class SimHal : public Hal {
 public:
  uint32_t now_us = 0;
  MotorModel motor[4];
  int16_t pwm[4] = {0, 0, 0, 0};
  std::deque<uint8_t> to_fw;
  std::vector<uint8_t> from_fw;
  size_t tx_window = 16;  // like a UART FIFO that drains slowly

  uint32_t micros() override { return now_us; }
  void read_counts(int32_t counts[4]) override {
    for (int i = 0; i < 4; ++i) counts[i] = motor[i].counts();
  }
  bool read_dmp_packet(uint8_t*) override { return false; }
  void write_pwm(const int16_t p[4]) override {
    for (int i = 0; i < 4; ++i) pwm[i] = p[i];
  }
  size_t serial_read(uint8_t* buf, size_t cap) override {
    size_t n = 0;
    while (n < cap && !to_fw.empty()) {
      buf[n++] = to_fw.front();
      to_fw.pop_front();
    }
    return n;
  }
  size_t serial_writable() override { return tx_window; }
  void serial_write(const uint8_t* buf, size_t n) override {
    from_fw.insert(from_fw.end(), buf, buf + n);
  }
};

}  // namespace

TEST(run_once_moves_commands_to_pwm_and_telemetry_to_serial) {
  SimHal hal;
  Firmware fw;
  Packet p;
  p.type = kWheelCommand;
  p.wheel_command = {5, {0.3f, 0.3f, 0.3f, 0.3f}};
  uint8_t frame[64];
  const size_t n = encode_frame(p, frame, sizeof frame);
  hal.to_fw.insert(hal.to_fw.end(), frame, frame + n);
  for (int k = 0; k < 200; ++k) {  // 200 ms, one pass per ms
    for (int i = 0; i < 4; ++i) hal.motor[i].advance(hal.pwm[i], 1e-3);
    hal.now_us += 1000;
    run_once(hal, fw);
  }
  for (int i = 0; i < 4; ++i) CHECK(hal.pwm[i] > 0);
  FrameDecoder dec;
  Packet q;
  int telemetry = 0;
  uint16_t last_cmd_seq = 0;
  for (uint8_t b : hal.from_fw) {
    if (dec.push(b, &q) && q.type == kTelemetry) {
      ++telemetry;
      last_cmd_seq = q.telemetry.cmd_seq;
    }
  }
  CHECK_EQ(telemetry, 10);  // 50 Hz for 200 ms, none lost in the 16-byte window
  CHECK_EQ(last_cmd_seq, 5);
  CHECK_EQ(dec.bad_frames(), 0u);
}
