// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, MSB first, no final xor.
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace mecanav {

uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc = 0xFFFF);

}  // namespace mecanav
