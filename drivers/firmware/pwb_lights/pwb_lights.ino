// pwb light controller firmware, protocol 2 (docs/light-protocol.md).
//
// Arduino-class boards (Uno, Nano, Leonardo, Pro Micro: anything with a hardware or USB
// Serial and 9+ digital pins). Each lamp channel drives one digital pin: HIGH turns the
// channel's LED driver (a logic-level MOSFET or the EN input of a constant-current driver)
// on. Channels: ceiling lights 0..PWB_CEILING_LIGHTS-1, then the under-desk illuminators,
// then the side spotlight. The watchdog turns every lamp off when the host has been silent
// for longer than its timeout (set by the host with "W <ms>", default PWB_WATCHDOG_MS).
//
// The same source builds on a PC (drivers/firmware/host/): the tests compile it with g++
// and run it on a pseudo-terminal against the host driver, byte for byte as on a board.
//
// Build options (-D or edit here): PWB_CEILING_LIGHTS (7), PWB_WATCHDOG_MS (2000),
// PWB_BAUD (115200), PWB_LAMP_ON (HIGH; LOW for active-low driver boards).

#include <stdio.h>
#include <string.h>

#ifndef PWB_CEILING_LIGHTS
#define PWB_CEILING_LIGHTS 7
#endif
#ifndef PWB_WATCHDOG_MS
#define PWB_WATCHDOG_MS 2000
#endif
#ifndef PWB_BAUD
#define PWB_BAUD 115200
#endif
#ifndef PWB_LAMP_ON
#define PWB_LAMP_ON HIGH
#endif
#define PWB_UNDER_CHANNELS 1
#define PWB_SIDE_CHANNELS 1
#define PWB_CHANNELS (PWB_CEILING_LIGHTS + PWB_UNDER_CHANNELS + PWB_SIDE_CHANNELS)
#define PWB_FIRMWARE "pwb-lights/2.0"
#define PWB_MAX_FRAME 64
#define PWB_FLAG_WATCHDOG 0x01

// Channel k drives LAMP_PINS[k]. D0/D1 are the UART; D2..D13 then A0..A5 (14..19 on an Uno).
static const uint8_t LAMP_PINS[] = {2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19};
typedef char pwb_enough_pins[(sizeof(LAMP_PINS) >= PWB_CHANNELS) ? 1 : -1];

static const uint32_t CEILING_BITS = (1UL << PWB_CEILING_LIGHTS) - 1;
static const uint32_t UNDER_BITS = ((1UL << PWB_UNDER_CHANNELS) - 1) << PWB_CEILING_LIGHTS;
static const uint32_t ALL_BITS = (1UL << PWB_CHANNELS) - 1;

static uint32_t lamp_mask = 0;
static uint8_t session_id = 0;
static uint8_t flags = 0;
static uint32_t watchdog_ms = PWB_WATCHDOG_MS;
static unsigned long t_last_frame = 0;
static char line[PWB_MAX_FRAME];
static uint8_t line_len = 0;
static bool line_overflow = false;

// -- CRC-8/SMBUS: poly 0x07, init 0 ---------------------------------------------------------
static uint8_t crc8(const char *data, uint8_t n) {
  uint8_t c = 0;
  for (uint8_t i = 0; i < n; i++) {
    c ^= (uint8_t)data[i];
    for (uint8_t b = 0; b < 8; b++) c = (c & 0x80) ? (uint8_t)((c << 1) ^ 0x07) : (uint8_t)(c << 1);
  }
  return c;
}

static int hex_digit(char ch) {
  if (ch >= '0' && ch <= '9') return ch - '0';
  if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
  if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
  return -1;
}

// Parse a whole token as a number in base 16 or 10; false when it is not one.
static bool parse_number(const char *tok, uint8_t base, uint32_t *out) {
  uint32_t v = 0;
  if (!*tok) return false;
  for (const char *p = tok; *p; p++) {
    int d = hex_digit(*p);
    if (d < 0 || d >= base || v > 0x0FFFFFFFUL) return false;
    v = v * base + (uint32_t)d;
  }
  *out = v;
  return true;
}

// -- output ---------------------------------------------------------------------------------
static void send_frame(uint8_t seq, const char *payload) {
  char body[PWB_MAX_FRAME];
  char frame[PWB_MAX_FRAME + 8];
  int n = snprintf(body, sizeof(body), "%02X %s", seq, payload);
  if (n < 0 || n >= (int)sizeof(body)) return;
  int m = snprintf(frame, sizeof(frame), "#%s*%02X\n", body, crc8(body, (uint8_t)n));
  if (m > 0) Serial.write((const uint8_t *)frame, (size_t)m);
}

static void apply_mask(uint32_t mask) {
  for (uint8_t k = 0; k < PWB_CHANNELS; k++) {
    bool on = (mask >> k) & 1;
    if (on != (bool)((lamp_mask >> k) & 1)) digitalWrite(LAMP_PINS[k], on ? PWB_LAMP_ON : !PWB_LAMP_ON);
  }
  lamp_mask = mask;
}

// Why a mask is refused, or 0 when it is accepted (the same rule as the host's Channels.refuse).
static const char *refuse(uint32_t mask) {
  if (mask & ~ALL_BITS) return "bits_beyond_the_channels";
  uint32_t c = mask & CEILING_BITS;
  if (c & (c - 1)) return "more_than_one_ceiling_light";
  if (c && (mask & UNDER_BITS)) return "ceiling_and_under_lights_together";
  return 0;
}

// -- one frame ------------------------------------------------------------------------------
static void handle_frame(char *s, uint8_t n) {
  // "#SS K [ARG]*CC": find the last '*', check the CRC over what lies between '#' and it.
  int star = -1;
  for (int i = n - 1; i >= 0; i--) if (s[i] == '*') { star = i; break; }
  bool shape = star >= 4 && star + 3 == n && hex_digit(s[star + 1]) >= 0 && hex_digit(s[star + 1]) < 16 &&
               hex_digit(s[star + 2]) >= 0 && hex_digit(s[star + 2]) < 16;
  // the frame's digits are upper-case hex
  for (int i = 1; shape && i < 3; i++) shape = (s[i] >= '0' && s[i] <= '9') || (s[i] >= 'A' && s[i] <= 'F');
  if (shape) shape = (s[star + 1] < 'a') && (s[star + 2] < 'a') && s[3] == ' ';
  for (int i = 1; shape && i < star; i++) shape = (s[i] > ' ' && s[i] <= '~') || (s[i] == ' ' && s[i - 1] != ' ' && s[i + 1] != '*');
  if (!shape) { send_frame(0, "N SYNTAX"); return; }
  uint8_t want = (uint8_t)(hex_digit(s[star + 1]) * 16 + hex_digit(s[star + 2]));
  if (crc8(s + 1, (uint8_t)(star - 1)) != want) { send_frame(0, "N CRC"); return; }
  t_last_frame = millis();  // any good frame feeds the watchdog

  s[star] = 0;
  uint8_t seq = (uint8_t)(hex_digit(s[1]) * 16 + hex_digit(s[2]));
  char *tok[4];
  uint8_t ntok = 0;
  for (char *p = s + 4; ntok < 4;) {
    tok[ntok++] = p;
    char *sp = strchr(p, ' ');
    if (!sp) break;
    *sp = 0;
    p = sp + 1;
  }
  char out[PWB_MAX_FRAME];
  const char *kind = tok[0];
  uint8_t nargs = ntok - 1;
  uint32_t v = 0;
  bool ok = false;
  if (kind[1] == 0) {
    switch (kind[0]) {
      case 'V':
      case 'S':
      case 'P': ok = nargs == 0; break;
      case 'H': ok = nargs == 1 && parse_number(tok[1], 16, &v) && v >= 1 && v <= 0xFF;
        if (ok) session_id = (uint8_t)v;
        break;
      case 'W': ok = nargs == 1 && parse_number(tok[1], 10, &v) && v <= 600000UL;
        if (ok) watchdog_ms = v;
        break;
      case 'L': ok = nargs == 1 && parse_number(tok[1], 16, &v);
        if (ok) {
          const char *why = refuse(v);
          if (why) {
            snprintf(out, sizeof(out), "N MASK %s", why);
            send_frame(seq, out);
            return;
          }
          apply_mask(v);
        }
        break;
    }
  }
  if (!ok) {
    snprintf(out, sizeof(out), "N SYNTAX %.8s", kind);
    send_frame(seq, out);
    return;
  }
  if (kind[0] == 'V') {
    snprintf(out, sizeof(out), "I 2 %d %d %d %lu %s", PWB_CEILING_LIGHTS, PWB_UNDER_CHANNELS,
             PWB_SIDE_CHANNELS, (unsigned long)watchdog_ms, PWB_FIRMWARE);
  } else {
    snprintf(out, sizeof(out), "A %04lX %02X %02X", (unsigned long)lamp_mask, session_id, flags);
    flags = 0;
  }
  send_frame(seq, out);
}

// -- Arduino entry points -------------------------------------------------------------------
void setup() {
  for (uint8_t k = 0; k < PWB_CHANNELS; k++) {
    pinMode(LAMP_PINS[k], OUTPUT);
    digitalWrite(LAMP_PINS[k], !PWB_LAMP_ON);
  }
  Serial.begin(PWB_BAUD);
  t_last_frame = millis();
  send_frame(0, "B " PWB_FIRMWARE);
}

void loop() {
  while (Serial.available() > 0) {
    int ch = Serial.read();
    if (ch < 0) break;
    if (ch == '\n') {
      if (!line_overflow && line_len > 0 && line[0] == '#') handle_frame(line, line_len);
      line_len = 0;
      line_overflow = false;
    } else if (ch == '\r') {
      continue;
    } else if (ch == '#') {  // a frame starts here: whatever came before on the line is noise
      line[0] = '#';
      line_len = 1;
      line_overflow = false;
    } else if (line_len < PWB_MAX_FRAME - 1) {
      line[line_len++] = (char)ch;
    } else {
      line_overflow = true;
    }
  }
  if (watchdog_ms && lamp_mask && (unsigned long)(millis() - t_last_frame) > watchdog_ms) {
    apply_mask(0);
    flags |= PWB_FLAG_WATCHDOG;
  }
}
