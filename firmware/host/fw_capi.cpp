// C API over mecanav::Firmware for ctypes; one handle = one independent firmware.
#include "fw_capi.h"

#include <new>

#include "firmware.h"

struct fw_handle {
  mecanav::Firmware fw;
};

extern "C" {

uint32_t fw_abi_version(void) { return FW_ABI_VERSION; }

fw_handle* fw_create(void) { return new (std::nothrow) fw_handle(); }

void fw_destroy(fw_handle* h) { delete h; }

void fw_set_dmp_status(fw_handle* h, uint8_t status) { h->fw.set_dmp_status(status); }

void fw_step(fw_handle* h, uint32_t now_us, const int32_t counts[4],
             const uint8_t* dmp_packet, int16_t pwm_out[4]) {
  h->fw.step(now_us, counts, dmp_packet, pwm_out);
}

void fw_feed_rx(fw_handle* h, const uint8_t* bytes, size_t n) { h->fw.feed_rx(bytes, n); }

size_t fw_take_tx(fw_handle* h, uint8_t* buf, size_t cap) { return h->fw.take_tx(buf, cap); }

uint16_t fw_flags(const fw_handle* h) { return h->fw.flags(); }
}
