// The hardware the firmware needs, as a small interface, and one main-loop pass over it.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "dmp.h"
#include "firmware.h"

namespace mecanav {

class Hal {
 public:
  virtual ~Hal() = default;
  virtual uint32_t micros() = 0;                         // wrapping us clock
  virtual void read_counts(int32_t counts[4]) = 0;       // cumulative, FL FR RL RR
  virtual bool read_dmp_packet(uint8_t packet[kDmpPacketBytes]) = 0;  // true if new
  virtual void write_pwm(const int16_t pwm[4]) = 0;      // -255..255 per wheel
  virtual size_t serial_read(uint8_t* buf, size_t cap) = 0;  // what is available
  virtual size_t serial_writable() = 0;                  // bytes writable now
  virtual void serial_write(const uint8_t* buf, size_t n) = 0;
};

// Serial in -> firmware step -> PWM out -> serial out; records the pass's busy time.
void run_once(Hal& hal, Firmware& fw);

}  // namespace mecanav
