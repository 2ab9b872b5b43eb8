/* C API of the firmware core for the host library libmecanav_fw.so (lock-step simulation). */
#ifndef MECANAV_FW_CAPI_H
#define MECANAV_FW_CAPI_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__)
#define FW_API __attribute__((visibility("default")))
#else
#define FW_API
#endif

#define FW_ABI_VERSION 1u
#define FW_DMP_PACKET_BYTES 42

typedef struct fw_handle fw_handle;

/* ABI version of this library (FW_ABI_VERSION); a wrapper checks it first. */
FW_API uint32_t fw_abi_version(void);
/* A firmware with the seed robot's defaults; NULL if out of memory. */
FW_API fw_handle* fw_create(void);
FW_API void fw_destroy(fw_handle* h);
/* i2cdevlib dmpInitialize() status: 0 ok, 1 memory load failed, 2 config failed. */
FW_API void fw_set_dmp_status(fw_handle* h, uint8_t status);
/* One main-loop pass at now_us: counts are the four cumulative encoder counts
 * (FL, FR, RL, RR); dmp_packet is a 42-byte MotionApps 2.0 FIFO packet or NULL
 * when none is new; pwm_out receives the PWM (-255..255) to apply until the next
 * call. */
FW_API void fw_step(fw_handle* h, uint32_t now_us, const int32_t counts[4],
             const uint8_t* dmp_packet, int16_t pwm_out[4]);
/* Bytes from the host to the firmware. */
FW_API void fw_feed_rx(fw_handle* h, const uint8_t* bytes, size_t n);
/* Bytes from the firmware to the host: copies up to cap, returns the count. */
FW_API size_t fw_take_tx(fw_handle* h, uint8_t* buf, size_t cap);
/* Telemetry flags of the latest telemetry (FLAG_* in PROTOCOL.md). */
FW_API uint16_t fw_flags(const fw_handle* h);

#ifdef __cplusplus
}
#endif

#endif
