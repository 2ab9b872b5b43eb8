// Arduino Due HAL: the seed's pins (thesis Appendix A) wired to mecanav::Firmware.
//
// Motor n: IN1 (PWM forward), IN2 (PWM reverse), encoder A, encoder B
//   1 FL:  9, 10, 22, 24      2 FR:  8,  7, 28, 26
//   3 RL:  5,  6, 23, 25      4 RR:  4,  3, 29, 27
// MPU6050 on I2C (SDA 20, SCL 21), DMP polled from its FIFO. Link: Serial
// (programming port) at 115200 baud.
//
// MECANAV_ENCODER_EDGES (platformio.ini build_flags) picks the encoder edges that
// interrupt: 4 = every edge of A and B, 2 = both edges of A, 1 = rising edges of
// A. Counts stay in 4x units (48 960 per turn) in every mode; README.md
// "Encoder counting load" has the interrupt arithmetic behind the choice.
#include <Arduino.h>
#include <Wire.h>

#include "I2Cdev.h"
#include "MPU6050_6Axis_MotionApps20.h"
#include "hal.h"
#include "quadrature.h"

namespace {

struct MotorPins {
  uint8_t in1, in2, enc_a, enc_b;
};

constexpr MotorPins kPins[4] = {{9, 10, 22, 24}, {8, 7, 28, 26}, {5, 6, 23, 25}, {4, 3, 29, 27}};
constexpr uint32_t kBaud = 115200;

#ifndef MECANAV_ENCODER_EDGES
#define MECANAV_ENCODER_EDGES 4
#endif
static_assert(MECANAV_ENCODER_EDGES == 4 || MECANAV_ENCODER_EDGES == 2 ||
                  MECANAV_ENCODER_EDGES == 1,
              "MECANAV_ENCODER_EDGES must be 4, 2 or 1");
constexpr mecanav::EdgeCounting kCounting =
    static_cast<mecanav::EdgeCounting>(MECANAV_ENCODER_EDGES);

mecanav::QuadratureDecoder g_enc[4] = {mecanav::QuadratureDecoder(kCounting),
                                       mecanav::QuadratureDecoder(kCounting),
                                       mecanav::QuadratureDecoder(kCounting),
                                       mecanav::QuadratureDecoder(kCounting)};
MPU6050 g_mpu;
bool g_dmp_ready = false;

// Direct port reads: up to every edge of 8 channels interrupts, so keep the ISR short.
inline bool fast_read(uint8_t pin) {
  const PinDescription& d = g_APinDescription[pin];
  return (d.pPort->PIO_PDSR & d.ulPin) != 0;
}

template <int N>
void encoder_isr() {
  g_enc[N].update(fast_read(kPins[N].enc_a), fast_read(kPins[N].enc_b));
}

class DueHal : public mecanav::Hal {
 public:
  uint32_t micros() override { return ::micros(); }
  void read_counts(int32_t counts[4]) override {
    for (int i = 0; i < 4; ++i) counts[i] = g_enc[i].count();  // aligned 32-bit: atomic
  }
  bool read_dmp_packet(uint8_t packet[mecanav::kDmpPacketBytes]) override {
    uint8_t fifo[64];
    if (!g_dmp_ready || !g_mpu.dmpGetCurrentFIFOPacket(fifo)) return false;
    memcpy(packet, fifo, mecanav::kDmpPacketBytes);
    return true;
  }
  void write_pwm(const int16_t pwm[4]) override {
    // The seed's drive: PWM on IN1 forward or IN2 reverse, the other pin low.
    for (int i = 0; i < 4; ++i) {
      const int v = pwm[i];
      analogWrite(kPins[i].in1, v > 0 ? v : 0);
      analogWrite(kPins[i].in2, v < 0 ? -v : 0);
    }
  }
  size_t serial_read(uint8_t* buf, size_t cap) override {
    size_t n = 0;
    while (n < cap && Serial.available() > 0) buf[n++] = static_cast<uint8_t>(Serial.read());
    return n;
  }
  size_t serial_writable() override { return static_cast<size_t>(Serial.availableForWrite()); }
  void serial_write(const uint8_t* buf, size_t n) override { Serial.write(buf, n); }
};

DueHal g_hal;
mecanav::Firmware g_fw;

void attach_encoder(int n, void (*isr)()) {
  pinMode(kPins[n].enc_a, INPUT_PULLUP);
  pinMode(kPins[n].enc_b, INPUT_PULLUP);
  g_enc[n].begin(fast_read(kPins[n].enc_a), fast_read(kPins[n].enc_b));
  switch (kCounting) {
    case mecanav::EdgeCounting::k4x:
      attachInterrupt(digitalPinToInterrupt(kPins[n].enc_a), isr, CHANGE);
      attachInterrupt(digitalPinToInterrupt(kPins[n].enc_b), isr, CHANGE);
      break;
    case mecanav::EdgeCounting::k2x:
      attachInterrupt(digitalPinToInterrupt(kPins[n].enc_a), isr, CHANGE);
      break;
    case mecanav::EdgeCounting::k1x:
      attachInterrupt(digitalPinToInterrupt(kPins[n].enc_a), isr, RISING);
      break;
  }
}

}  // namespace

void setup() {
  for (const MotorPins& p : kPins) {
    pinMode(p.in1, OUTPUT);
    pinMode(p.in2, OUTPUT);
    analogWrite(p.in1, 0);
    analogWrite(p.in2, 0);
  }
  attach_encoder(0, encoder_isr<0>);
  attach_encoder(1, encoder_isr<1>);
  attach_encoder(2, encoder_isr<2>);
  attach_encoder(3, encoder_isr<3>);
  Serial.begin(kBaud);
  Wire.begin();
  Wire.setClock(400000);
  g_mpu.initialize();
  const uint8_t status = g_mpu.dmpInitialize();  // 0 ok, 1 memory load, 2 config
  if (status == 0) {
    g_mpu.CalibrateAccel(6);
    g_mpu.CalibrateGyro(6);
    g_mpu.setDMPEnabled(true);
    g_dmp_ready = true;
  }
  g_fw.set_dmp_status(status);
}

void loop() { mecanav::run_once(g_hal, g_fw); }
