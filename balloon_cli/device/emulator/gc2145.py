"""The GC2145 image sensor's register file, and its auto-exposure / auto-white-balance loops.

Registers are 8-bit, in pages selected by ``0xFE`` bits[2:0] (bit7: soft reset). Modelled on
page 0 (device.md §6): exposure lines ``0x03``(bits 4..0)/``0x04`` (default 0x04E2), global gain
``0xB0`` (0x55), pre/post gain ``0xB1``/``0xB2`` (0x40), AWB channel gains ``0xB3``/``0xB4``/
``0xB5`` (0x40 ≈ 1.0×), AEC enable ``0xB6`` bit0, AWB enable ``0x82`` bit1, and the seed's
R/G/B gains ``0xAD``/``0xAE``/``0xAF`` (unverified on hardware; modelled as extra channel gains,
neutral at their defaults). Everything else is stored and read back without effect.

The frames are modelled as already well exposed at the default register values (the video was
recorded with AE/AWB on), so "neutral" means the defaults: while AEC/AWB are enabled their
registers drift back towards them with a time constant in virtual time; frozen, they stay put.
"""

from __future__ import annotations

import math

import numpy as np

CHIP_ID = 0x21  # sensor id reported by get_id(); the chip's id registers hold 0x2145
PAGE_REG = 0xFE
EXPOSURE_DEFAULT = 0x04E2
GAIN_DEFAULT = 0x55
UNIT_GAIN = 0x40
SEED_GAIN_DEFAULTS = (0x54, 0x40, 0x58)  # 0xAD/0xAE/0xAF: the values the seed reads on a Nicla
AE_TIME_CONSTANT_MS = 250.0
AWB_TIME_CONSTANT_MS = 400.0

_PAGE0_DEFAULTS = {
    0xF0: 0x21, 0xF1: 0x45,  # chip id
    0x03: EXPOSURE_DEFAULT >> 8, 0x04: EXPOSURE_DEFAULT & 0xFF,
    0x80: 0xFF, 0x81: 0x26, 0x82: 0xFE,  # ISP enables; 0x82 bit1 = AWB
    0xAD: SEED_GAIN_DEFAULTS[0], 0xAE: SEED_GAIN_DEFAULTS[1], 0xAF: SEED_GAIN_DEFAULTS[2],
    0xB0: GAIN_DEFAULT, 0xB1: UNIT_GAIN, 0xB2: UNIT_GAIN,
    0xB3: UNIT_GAIN, 0xB4: UNIT_GAIN, 0xB5: UNIT_GAIN, 0xB6: 0x01,  # 0xB6 bit0 = AEC
}
_PAGE2_DEFAULTS = {0xD0: 0x40, 0xD1: 0x40, 0xD2: 0x40, 0xD3: 0x40, 0xD5: 0x00}


class GC2145:
    """Paged register file with AE/AWB dynamics.

    Example:
        >>> s = GC2145()
        >>> s.write(0xFE, 0); s.read(0xB0)
        85
        >>> s.ae_enabled, s.awb_enabled
        (True, True)
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Load the default table (what the driver's ``reset()`` writes)."""
        self.pages = [bytearray(256) for _ in range(8)]
        for addr, value in _PAGE0_DEFAULTS.items():
            self.pages[0][addr] = value
        for addr, value in _PAGE2_DEFAULTS.items():
            self.pages[2][addr] = value
        self.page = 0
        self._exposure = float(EXPOSURE_DEFAULT)  # continuous state behind the registers
        self._gain = float(GAIN_DEFAULT)
        self._awb = [float(UNIT_GAIN)] * 3

    # -- I2C access ----------------------------------------------------------------------------
    def read(self, addr: int) -> int:
        addr = _byte(addr, "address")
        if addr == PAGE_REG:
            return self.page
        return self.pages[self.page][addr]

    def write(self, addr: int, value: int) -> None:
        addr, value = _byte(addr, "address"), _byte(value, "value")
        if addr == PAGE_REG:
            if value & 0x80:
                self.reset()  # soft reset bit
            self.page = value & 0x07
            return
        self.pages[self.page][addr] = value
        if self.page == 0:
            if addr in (0x03, 0x04):
                self._exposure = float(self.exposure_lines)
            elif addr == 0xB0:
                self._gain = float(value)
            elif addr in (0xB3, 0xB4, 0xB5):
                self._awb[addr - 0xB3] = float(value)

    # -- page-0 fields the driver touches ------------------------------------------------------
    @property
    def exposure_lines(self) -> int:
        p0 = self.pages[0]
        return ((p0[0x03] & 0x1F) << 8) | p0[0x04]

    @property
    def ae_enabled(self) -> bool:
        return bool(self.pages[0][0xB6] & 0x01)

    @property
    def awb_enabled(self) -> bool:
        return bool(self.pages[0][0x82] & 0x02)

    def set_ae(self, enable: bool) -> None:
        """Driver ``set_auto_exposure``: page 0, toggle 0xB6 bit0 (exposure_us is ignored)."""
        self.page = 0
        p0 = self.pages[0]
        p0[0xB6] = (p0[0xB6] | 0x01) if enable else (p0[0xB6] & ~0x01 & 0xFF)

    def set_awb(self, enable: bool) -> None:
        """Driver ``set_auto_whitebal``: page 0, toggle 0x82 bit1 (rgb_gain_db is ignored)."""
        self.page = 0
        p0 = self.pages[0]
        p0[0x82] = (p0[0x82] | 0x02) if enable else (p0[0x82] & ~0x02 & 0xFF)

    # -- dynamics and image effect ---------------------------------------------------------------
    def advance(self, ms: float) -> None:
        """Let ``ms`` of virtual time pass: enabled loops pull their registers to neutral."""
        p0 = self.pages[0]
        if self.ae_enabled:
            k = math.exp(-ms / AE_TIME_CONSTANT_MS)
            self._exposure = EXPOSURE_DEFAULT + (self._exposure - EXPOSURE_DEFAULT) * k
            self._gain = GAIN_DEFAULT + (self._gain - GAIN_DEFAULT) * k
            lines = _settle(self._exposure, EXPOSURE_DEFAULT, 0x1FFF)
            p0[0x03] = (p0[0x03] & 0xE0) | (lines >> 8)
            p0[0x04] = lines & 0xFF
            p0[0xB0] = _settle(self._gain, GAIN_DEFAULT, 0xFF)
        if self.awb_enabled:
            k = math.exp(-ms / AWB_TIME_CONSTANT_MS)
            for i in range(3):
                self._awb[i] = UNIT_GAIN + (self._awb[i] - UNIT_GAIN) * k
                p0[0xB3 + i] = _settle(self._awb[i], UNIT_GAIN, 0xFF)

    def channel_factors(self) -> np.ndarray:
        """Per-channel (R, G, B) multipliers the registers apply to the scene, float32."""
        p0 = self.pages[0]
        overall = (self.exposure_lines / EXPOSURE_DEFAULT) * (p0[0xB0] / GAIN_DEFAULT)
        overall *= (p0[0xB1] / UNIT_GAIN) * (p0[0xB2] / UNIT_GAIN)
        awb = np.array([p0[0xB3], p0[0xB4], p0[0xB5]], np.float32) / UNIT_GAIN
        seed = np.array([p0[0xAD], p0[0xAE], p0[0xAF]], np.float32) / np.array(SEED_GAIN_DEFAULTS, np.float32)
        return (overall * awb * seed).astype(np.float32)


def _byte(value: int, what: str) -> int:
    value = int(value)
    if not 0 <= value <= 0xFF:
        raise ValueError(f"register {what} must be 0..255, got {value}")
    return value


def _settle(value: float, target: int, top: int) -> int:
    """Round towards the target so a running loop reaches it exactly."""
    rounded = math.floor(value) if value > target else math.ceil(value)
    return max(0, min(top, int(rounded)))
