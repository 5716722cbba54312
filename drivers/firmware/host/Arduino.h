// Host shim of the Arduino core, just what pwb_lights.ino uses: Serial on stdin/stdout,
// millis() on CLOCK_MONOTONIC, and pins that log each change to stderr as
// "MODE <pin> <mode>" and "PIN <pin> <level> <millis>" lines (what a test watches instead of
// a lamp). Not a simulator of an AVR: the protocol logic is what runs for real.
#pragma once
#include <errno.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

#define HIGH 1
#define LOW 0
#define INPUT 0
#define OUTPUT 1

static unsigned long host_t0_ms = 0;

static unsigned long host_now_ms() {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (unsigned long)ts.tv_sec * 1000UL + (unsigned long)(ts.tv_nsec / 1000000L);
}

inline unsigned long millis() { return host_now_ms() - host_t0_ms; }

inline void pinMode(uint8_t pin, uint8_t mode) {
  fprintf(stderr, "MODE %u %u\n", (unsigned)pin, (unsigned)mode);
  fflush(stderr);
}

inline void digitalWrite(uint8_t pin, uint8_t level) {
  fprintf(stderr, "PIN %u %u %lu\n", (unsigned)pin, (unsigned)(level ? 1 : 0), millis());
  fflush(stderr);
}

class HostSerial {
 public:
  void begin(long) {}
  // Bytes waiting; waits up to 1 ms for some when there are none (keeps the loop cheap).
  int available() {
    if (pos_ < len_) return len_ - pos_;
    struct pollfd p = {0, POLLIN, 0};
    int r = poll(&p, 1, 1);
    if (r <= 0) return 0;
    if (p.revents & (POLLHUP | POLLERR) && !(p.revents & POLLIN)) {
      usleep(1000);  // a pty whose other side is closed: wait for it to come back
      return 0;
    }
    ssize_t n = ::read(0, buf_, sizeof(buf_));
    if (n == 0) exit(0);  // stdin closed: the board is unplugged
    if (n < 0) {
      if (errno != EAGAIN && errno != EINTR && errno != EIO) exit(0);
      usleep(1000);
      return 0;
    }
    pos_ = 0;
    len_ = (int)n;
    return len_;
  }
  int read() { return (pos_ < len_ || available() > 0) ? buf_[pos_++] : -1; }
  size_t write(const uint8_t *data, size_t n) {
    size_t done = 0;
    while (done < n) {
      ssize_t w = ::write(1, data + done, n - done);
      if (w < 0) {
        if (errno == EINTR || errno == EAGAIN) continue;
        return done;  // nobody listening: a board's UART drops the bytes too
      }
      done += (size_t)w;
    }
    return done;
  }

 private:
  unsigned char buf_[256];
  int pos_ = 0, len_ = 0;
};

static HostSerial Serial;
