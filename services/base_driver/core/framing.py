"""COBS byte stuffing and the CRC-16/CCITT-FALSE used on the Due link."""

from __future__ import annotations

import binascii

from services.base_driver.core.errors import FramingError


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.

    ``binascii.crc_hqx`` is the same MSB-first CCITT register; seeding it with
    0xFFFF gives the CCITT-FALSE variant (check value of ``b"123456789"`` is 0x29B1).
    """
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """COBS (Cheshire & Baker, 1999): ``data`` re-coded without any 0x00 byte.

    The canonical encoder (as in the PacketSerial Arduino library): a full block
    of 254 non-zero bytes is closed with code 0xFF and a new block opened, so a
    run that ends exactly on a block boundary is followed by code 0x01. The
    delimiter is not appended; the caller adds the trailing 0x00.
    """
    out = bytearray(b"\x00")
    code_index = 0
    code = 1
    for byte in data:
        if byte == 0:
            out[code_index] = code
            code_index = len(out)
            out.append(0)
            code = 1
            continue
        out.append(byte)
        code += 1
        if code == 0xFF:
            out[code_index] = code
            code_index = len(out)
            out.append(0)
            code = 1
    out[code_index] = code
    return bytes(out)


def cobs_decode(frame: bytes) -> bytes:
    """Undo :func:`cobs_encode` on one frame without its delimiter.

    Each code byte after the first stands for a 0x00 in the output, unless the
    previous code was 0xFF (a full 254-byte block, no zero). Packets on this
    link are shorter than 254 bytes, so the fast path only walks the code chain
    and zeroes the code positions; frames with a 0xFF code take the block path.

    Raises
    ------
    FramingError
        If the frame is empty, or a code byte is 0x00 or points past its end.
    """
    n = len(frame)
    if n == 0:
        raise FramingError("COBS frame: expected at least a code byte, got 0 bytes")
    out = bytearray(frame)
    i = 0
    while i < n:
        code = frame[i]
        if code == 0xFF:
            return _cobs_decode_blocks(frame)
        if code == 0:
            raise FramingError(f"COBS code byte 0x00 at offset {i} of a {n}-byte frame")
        out[i] = 0
        i += code
    if i > n:
        raise FramingError(
            f"COBS last block runs {i - n} bytes past the end of a {n}-byte frame"
        )
    del out[0]
    return bytes(out)


def _cobs_decode_blocks(frame: bytes) -> bytes:
    out = bytearray()
    i = 0
    n = len(frame)
    while i < n:
        code = frame[i]
        if code == 0:
            raise FramingError(f"COBS code byte 0x00 at offset {i} of a {n}-byte frame")
        end = i + code
        if end > n:
            raise FramingError(
                f"COBS block at offset {i} wants {code - 1} bytes, {n - i - 1} remain"
            )
        out += frame[i + 1 : end]
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
