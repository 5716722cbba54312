"""drivers: real devices (OpenCV cameras, serial light controller) and the replay backend."""
