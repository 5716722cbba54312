// The host build of pwb_lights.ino: the sketch's setup() once, then loop() for ever, with the
// Arduino core replaced by Arduino.h in this folder. Serial is stdin/stdout: run it with both
// on a pty's master side and open the slave side with pyserial. Build (what the tests run):
//   g++ -std=c++11 -O1 -Wall -Wextra -Werror -I drivers/firmware/host
//       drivers/firmware/host/host_main.cpp -o build/pwb_lights_host
#include <signal.h>

#include "Arduino.h"
#include "../pwb_lights/pwb_lights.ino"

int main() {
  signal(SIGPIPE, SIG_IGN);
  host_t0_ms = host_now_ms();
  setup();
  for (;;) loop();
}
