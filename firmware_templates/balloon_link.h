/* balloon_link.h: decoder of the balloon camera's UART track packets, for the robot side.
 *
 * Header-only C99 (also compiles as C++, e.g. in an Arduino sketch); no malloc, no stdio.
 * The camera (Nicla Vision, main.py) sends one 24-byte packet per frame, little-endian:
 *
 *   off size field
 *    0   2   sync 0xBA 0x11
 *    2   1   version = 1
 *    3   1   flags: bit0 TRACKING (lock held after this frame), bit1 BLOB (blob chosen)
 *    4   1   target: active colour target, 0..7
 *    5   1   dt: ms since the previous frame, saturating at 255; 0 on frame 0
 *    6   2   frame counter (u16, wraps)
 *    8   2   x  (i16, 1/16 px)  \  0 when not tracking
 *   10   2   y  (i16, 1/16 px)   |
 *   12   2   r  (u16, 1/16 px)  /  uncertainty radius
 *   14   8   bx, by, bw, bh (u16, px): the chosen blob's box; 0 when no blob
 *   22   2   CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of bytes 0..21
 *
 * To select a target, send the line "T<id>\n" (bl_select_command builds it); the target
 * field of the packets that follow acknowledges it.
 *
 * The decoder takes one byte at a time and keeps a 24-byte window. It hunts for the sync,
 * collects 24 bytes, then checks version, CRC and fields (reserved flag bits, target range).
 * A rejected candidate loses only its first byte and the hunt restarts right after it, so a
 * fake sync in line noise cannot swallow a real packet. Same rules as balloon_cli/link.py.
 *
 * Arduino usage:
 *
 *   #include "balloon_link.h"
 *   bl_decoder dec;
 *   bl_packet pkt;
 *   void setup() { Serial1.begin(115200); bl_init(&dec); }
 *   void loop() {
 *     while (Serial1.available())
 *       if (bl_feed(&dec, (uint8_t)Serial1.read(), &pkt)) {
 *         if (pkt.tracking) steer_to(pkt.x16 / 16.0f, pkt.y16 / 16.0f);
 *       }
 *   }
 *   // choose target 1:  char cmd[4]; Serial1.write(cmd, bl_select_command(1, cmd));
 */
#ifndef BALLOON_LINK_H
#define BALLOON_LINK_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BL_SYNC0 0xBAu
#define BL_SYNC1 0x11u
#define BL_VERSION 1u
#define BL_PACKET_SIZE 24u
#define BL_MAX_TARGETS 8u
#define BL_FLAG_TRACKING 0x01u
#define BL_FLAG_BLOB 0x02u

/* One decoded packet. Positions are integers in 1/16 pixel: x_px = x16 / 16.0f. */
typedef struct {
    uint16_t frame;    /* frame counter, wraps at 65536 */
    uint8_t flags;     /* raw flags byte */
    uint8_t tracking;  /* 1 while the camera holds a lock (x16, y16, r16 valid) */
    uint8_t has_blob;  /* 1 when a blob was chosen this frame (bx..bh valid) */
    uint8_t target;    /* active target id, 0..7 */
    uint8_t dt_ms;     /* ms since the previous frame, 255 = 255 or more */
    int16_t x16;       /* track x, 1/16 px */
    int16_t y16;       /* track y, 1/16 px */
    uint16_t r16;      /* uncertainty radius, 1/16 px */
    uint16_t bx, by, bw, bh;  /* blob box, px */
} bl_packet;

/* Decoder state: a window of the bytes of the current candidate, and counters. */
typedef struct {
    uint8_t buf[BL_PACKET_SIZE];
    uint8_t len;             /* bytes in buf */
    uint32_t packets;        /* valid packets decoded */
    uint32_t bad_crc;        /* candidates rejected for their CRC */
    uint32_t bad_version;    /* candidates with a version other than 1 */
    uint32_t bad_field;      /* CRC fine but reserved flag bits set or target > 7 */
    uint32_t skipped_bytes;  /* bytes discarded while hunting for the sync */
} bl_decoder;

/* CRC-16/CCITT-FALSE (bl_crc16("123456789", 9) == 0x29B1), bit by bit: small, and 22
 * bytes a frame are cheap. */
static inline uint16_t bl_crc16(const uint8_t *data, uint8_t n) {
    uint16_t crc = 0xFFFFu;
    uint8_t i, b;
    for (i = 0; i < n; i++) {
        crc = (uint16_t)(crc ^ ((uint16_t)data[i] << 8));
        for (b = 0; b < 8; b++)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

/* Little-endian fields of the window. */
static inline uint16_t bl_u16_(const uint8_t *p) {
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

/* Two's complement int16 from its bits, without implementation-defined conversions. */
static inline int16_t bl_i16_(const uint8_t *p) {
    uint16_t v = bl_u16_(p);
    return (int16_t)(v < 0x8000u ? (int32_t)v : (int32_t)v - 65536);
}

static inline void bl_init(bl_decoder *d) {
    d->len = 0;
    d->packets = d->bad_crc = d->bad_version = d->bad_field = d->skipped_bytes = 0;
}

/* Drop the first byte of the window, then everything up to the next possible sync (0xBA
 * followed by 0x11, or a 0xBA that ends the window). */
static inline void bl_drop_(bl_decoder *d) {
    uint8_t i = 1, j;
    while (i < d->len &&
           !(d->buf[i] == BL_SYNC0 && (i + 1 == d->len || d->buf[i + 1] == BL_SYNC1)))
        i++;
    d->skipped_bytes += i;
    for (j = 0; i < d->len; i++, j++)
        d->buf[j] = d->buf[i];
    d->len = j;
}

/* Feed one received byte. Returns 1 when it completed a valid packet (written to *out),
 * else 0 (*out untouched). */
static inline int bl_feed(bl_decoder *d, uint8_t byte, bl_packet *out) {
    const uint8_t *b = d->buf;
    d->buf[d->len++] = byte;
    if (d->len == 1) {
        if (byte != BL_SYNC0) {
            d->len = 0;
            d->skipped_bytes++;
        }
        return 0;
    }
    if (d->len == 2) {
        if (byte != BL_SYNC1)
            bl_drop_(d);
        return 0;
    }
    if (d->len < BL_PACKET_SIZE)
        return 0;
    if (b[2] != BL_VERSION) {
        d->bad_version++;
        bl_drop_(d);
        return 0;
    }
    if (bl_crc16(b, 22) != bl_u16_(b + 22)) {
        d->bad_crc++;
        bl_drop_(d);
        return 0;
    }
    if ((b[3] & (uint8_t)~(BL_FLAG_TRACKING | BL_FLAG_BLOB)) || b[4] >= BL_MAX_TARGETS) {
        d->bad_field++;
        bl_drop_(d);
        return 0;
    }
    out->flags = b[3];
    out->tracking = (uint8_t)(b[3] & BL_FLAG_TRACKING);
    out->has_blob = (uint8_t)((b[3] & BL_FLAG_BLOB) >> 1);
    out->target = b[4];
    out->dt_ms = b[5];
    out->frame = bl_u16_(b + 6);
    out->x16 = bl_i16_(b + 8);
    out->y16 = bl_i16_(b + 10);
    out->r16 = bl_u16_(b + 12);
    out->bx = bl_u16_(b + 14);
    out->by = bl_u16_(b + 16);
    out->bw = bl_u16_(b + 18);
    out->bh = bl_u16_(b + 20);
    d->packets++;
    d->len = 0;
    return 1;
}

/* Write the command selecting `target` ("T1\n", NUL-terminated) to out; returns the number
 * of bytes to send (3), or 0 (out untouched) when target is not 0..7. */
static inline int bl_select_command(uint8_t target, char out[4]) {
    if (target >= BL_MAX_TARGETS)
        return 0;
    out[0] = 'T';
    out[1] = (char)('0' + target);
    out[2] = '\n';
    out[3] = '\0';
    return 3;
}

#ifdef __cplusplus
}
#endif

#endif /* BALLOON_LINK_H */
