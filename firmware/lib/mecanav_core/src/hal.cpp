// One main-loop pass: the Due's loop() is exactly this call.
#include "hal.h"

namespace mecanav {

void run_once(Hal& hal, Firmware& fw) {
  const uint32_t t0 = hal.micros();
  uint8_t buf[64];
  for (size_t n; (n = hal.serial_read(buf, sizeof buf)) > 0;) fw.feed_rx(buf, n);
  int32_t counts[4];
  hal.read_counts(counts);
  uint8_t packet[kDmpPacketBytes];
  const bool fresh = hal.read_dmp_packet(packet);
  int16_t pwm[4];
  fw.step(t0, counts, fresh ? packet : nullptr, pwm);
  hal.write_pwm(pwm);
  size_t room = hal.serial_writable();
  while (room > 0) {
    const size_t n = fw.take_tx(buf, room < sizeof buf ? room : sizeof buf);
    if (n == 0) break;
    hal.serial_write(buf, n);
    room -= n;
  }
  fw.note_busy_us(hal.micros() - t0);
}

}  // namespace mecanav
