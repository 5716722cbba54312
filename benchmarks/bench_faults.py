"""Soak and fault benchmark: the live loop on the twin for 10 minutes with faults injected.

Run: ``python benchmarks/bench_faults.py [--quick] [--out FILE]`` (10 min of wall time;
``--quick`` about 1 min). The live workbench (``pwb.startup.start``) runs on the twin with
its lights behind the simulated firmware on a real pty (``lights="serial"``: the real
serial driver), streaming TUIO over loopback UDP to a real :class:`TuioListener` in a
thread. The scenario is the demo's events repeated every 12 s (pointing, an object placed,
the virtual button pressed and the object captured, a second object, both moved and taken
away), long enough that the loop, not the scenario, ends the run.

Faults, on a schedule (one every ``duration / (faults + 1)`` s, kinds in turn):

- ``camera_unplugged``: the under-desk camera raises ``BackendError`` (no cable can be
  pulled here: a wrapper around the real twin camera does it, and "re-plugs" when the loop
  reopens the backend); the loop must reopen and go on;
- ``serial_garbage``: bytes of noise written into the light controller's pty (device side),
  and the loop's lights re-sent, so the driver reads the noise;
- ``lamp_burnt_out``: the gesture light gives no light for 3 s (``TwinLights.burnt_out``);
- ``client_vanished``: the TUIO client closes its socket for 3 s, then a new one binds the
  same port (the transport sees ICMP refusals);
- ``datagram_flood``: 20 000 bad datagrams (lying sizes, deep nesting, non-UTF-8, wrong
  types, random bytes) at the listener in 2 s, between the loop's own.

A fault is survived when, within 30 s after it ends, the loop has processed 10 more
under-desk frames (and for the network faults, the client has received and decoded 10 more
of the loop's datagrams) with no exception out of the loop. Figures:

- ``rss_growth_mb``: median RSS of the last tenth of the run minus the median of the tenth
  after warm-up (the first fifth of the run, and at least the scenario's first cycle: every
  mode and the first capture have run once), MB (target <= 5);
- ``latency_drift``: median frame-to-datagram latency of the last minute over the first
  minute after warm-up, like with like: per mode (gesture and object frames cost
  differently, and which modes a minute holds depends on where the scenario is), each
  divided by a reference workload timed once a second in the same window (segmenting and
  encoding a fixed frame: the shared machine's speed at that moment); windows widen to
  two or three minutes where a mode has fewer than 20 frames; the largest over the modes.
  Raw ratios are in the meta (target <= 1.1);
- ``faults_survived_ratio``: survived / injected (target 1.0);
- ``frames_lost_beyond_faults``: under-desk frames the source made that the loop never
  read (index gaps at the camera), or read twice, beyond those the faults removed (none of
  these faults consumes a frame) (target 0). The side camera is read in gesture mode only,
  by design: its frames passed over in object mode are reported in the meta, not as lost.

Wall-clock figures on a shared 2-core machine are noisy; the drift is a ratio within one run.
The calibration folder ``calibration/`` is made on first use (about 90 s on the twin).
"""

from __future__ import annotations

import os
import socket
import struct
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
from _common import ROOT, parse_args, write_results

from pwb.env import configure_llvm

KINDS = ("camera_unplugged", "serial_garbage", "lamp_burnt_out", "client_vanished",
         "datagram_flood")
CYCLE_S = 12.0


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def reference_workload():
    """A fixed piece of the loop's own work (segment a synthetic frame with three objects,
    encode three objects), timed once a second: how fast the machine is at that moment.
    Latencies are divided by it, so the drift is the loop's, not the shared machine's."""
    from pwb.output.tuio import TuioEncoder, TuioObject
    from pwb.segmentation.blobs import find_blobs

    vv, uu = np.mgrid[0:240, 0:320]
    img = np.zeros((240, 320), np.float32)
    for cu, cv, r in ((80, 60, 20), (200, 120, 30), (260, 190, 15)):
        img[(uu - cu) ** 2 + (vv - cv) ** 2 < r * r] = 0.8
    objs = [TuioObject(i + 1, i, 0.1 * i, 0.05 * i, 0.3 * i) for i in range(3)]

    def run() -> float:
        t0 = time.perf_counter()
        for _ in range(3):
            find_blobs(img, min_area_px=20)
            TuioEncoder().update(0.0, objects=objs)
        return (time.perf_counter() - t0) * 1e3

    return run


def looping_scenario(path: Path, cycles: int) -> Path:
    """The demo's events repeated every CYCLE_S seconds, ``cycles`` times."""
    demo = (ROOT / "scenes" / "scenarios" / "demo.toml")
    data = tomllib.loads(demo.read_text())

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    out = ['name = "soak"', f'rig = "{ROOT / "scenes" / "rigs" / "reference.toml"}"',
           f"duration = {cycles * CYCLE_S}", "seed = 0", "realism = true", ""]
    for o in data["objects"]:
        out += ["[[objects]]", f'id = "{o["id"]}"', f'mesh = "{o["mesh"]}"', ""]
    out += ['[[arms]]', 'id = "right"', ""]
    for k in range(cycles):
        for e in data["events"]:
            if k and "lights" in e:
                continue
            out.append("[[events]]")
            for key, v in e.items():
                out.append(f"{key} = {val(v + k * CYCLE_S if key == 't' else v)}")
            out.append("")
    path.write_text("\n".join(out))
    return path


class UnpluggableCamera:
    """Around a real twin camera (test double: no cable can be pulled here): raises
    BackendError on the reads it is told to fail, else reads the real camera."""

    def __init__(self, cam):
        self.cam, self.fail = cam, 0
        self.name, self.width, self.height = cam.name, cam.width, cam.height
        self.read_count, self.gaps, self._last = 0, 0, None

    def read(self):
        from pwb.errors import BackendError

        if self.fail:
            self.fail -= 1
            raise BackendError(f"camera {self.name!r} stopped delivering frames (bench: "
                               "unplugged)")
        frame, info = self.cam.read()
        # frames the source made that no one read (the twin skips what the clock passed)
        if self._last is not None and frame.index > self._last + 1:
            self.gaps += frame.index - self._last - 1
        self._last = frame.index
        self.read_count += 1
        return frame, info

    def close(self):
        pass


class Replug:
    """The backend as the loop sees it: closing it is unplugging, reopening re-plugs it."""

    def __init__(self, backend):
        self.real = backend
        self.under = UnpluggableCamera(backend.cameras["under"])
        self.side = UnpluggableCamera(backend.cameras["side"])
        backend.cameras = {"under": self.under, "side": self.side}

    def __getattr__(self, name):
        return getattr(self.real, name)

    def close(self):
        pass

    def reopen(self):
        return self


def bad_datagrams(rng) -> list[bytes]:
    from pwb.output import osc

    head = osc.BUNDLE_HEAD + osc.IMMEDIATE
    deep = osc.message("/tuio/2Dcur", "s", "alive")
    for _ in range(200):
        deep = osc.bundle([deep])
    return [head + struct.pack(">i", -8) + b"\0" * 4,
            osc.message("/tuio/2Dcur", "s", "alive")[:-4] + b"\xff\xfe\xfd\0",
            b"/tuio/2Dcur\0,ss\0alive\0\0\0bad\0", deep, bytes(rng.integers(0, 256, 300,
                                                                            dtype=np.uint8))]


class Client:
    """The TUIO client: a TuioListener in a thread, which can vanish and come back."""

    def __init__(self):
        from pwb.output.listen import TuioListener

        self._cls = TuioListener
        self.lis = TuioListener("127.0.0.1", 0).start()
        self.port = self.lis.port
        self.good = 0  # datagrams decoded without error, over every incarnation
        self._base_good = 0

    def decoded(self) -> int:
        d = self.lis.decoder
        return self._base_good + self.lis.datagrams - d.errors

    def vanish(self):
        self._base_good = self.decoded()
        self.lis.stop()

    def come_back(self):
        self.lis = self._cls("127.0.0.1", self.port).start()

    def close(self):
        self.lis.stop()


def main() -> None:
    args = parse_args("faults", __doc__)
    configure_llvm()
    from pwb.backends import open_backend
    from pwb.calibration.first_run import ensure_calibration
    from pwb.output.transport import UdpTransport
    from pwb.startup import DEFAULT_BACKEND, backend_options, start

    os.chdir(ROOT)
    duration = 60.0 if args.quick else 600.0
    n_faults = 5 if args.quick else 20
    warm = duration / 5
    cal = Path("calibration")
    ensure_calibration(DEFAULT_BACKEND, cal, None)
    out = Path("out/bench_faults")
    out.mkdir(parents=True, exist_ok=True)
    scen = looping_scenario(out / "soak.toml", cycles=int(duration) // 4 + 2)
    url = f"twin:{scen}"
    rng = np.random.default_rng(0)
    client = Client()
    raw = open_backend(url, lights="serial", **backend_options(url))
    twin_lights = raw.lights._server.firmware.lights
    pty_master = raw.lights._server._master
    backend = Replug(raw)
    schedule = [(duration * (i + 1) / (n_faults + 1), KINDS[i % len(KINDS)])
                for i in range(n_faults)]
    faults: list[dict] = []
    samples_rss: list[tuple[float, float]] = []
    samples_lat: list[tuple[float, float]] = []
    errors: list[str] = []
    samples_stage: dict[str, list[tuple[float, float]]] = {}
    samples_ref: list[tuple[float, float]] = []
    ref_run = reference_workload()
    state = {"t0": None, "next": 0, "pending": [], "last_rss": -1e9, "stage_len": {}}
    bad = bad_datagrams(rng)

    def flood():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for i in range(20_000):
                s.sendto(bad[i % len(bad)], ("127.0.0.1", client.port))
                if i % 500 == 0:
                    time.sleep(0.05)

    def inject(kind: str, now: float, wb) -> dict:
        f = {"kind": kind, "t": now, "ends": now, "survived": False,
             "frames_at": wb.stats.frames["under"], "decoded_at": client.decoded()}
        if kind == "camera_unplugged":
            backend.under.fail = 1
        elif kind == "serial_garbage":
            os.write(pty_master, b"\xff\x00NOISE ~~ 17\nOK C9 U7\n\x13\x11")
            wb._lights = None  # the loop re-sends its lights: the driver reads the noise
        elif kind == "lamp_burnt_out":
            twin_lights.burnt_out = frozenset({wb.rig.ceiling.gesture_light})
            f["ends"] = now + 3.0
            f["restore"] = lambda: setattr(twin_lights, "burnt_out", frozenset())
        elif kind == "client_vanished":
            client.vanish()
            f["ends"] = now + 3.0
            f["restore"] = client.come_back
        elif kind == "datagram_flood":
            th = threading.Thread(target=flood, daemon=True)
            th.start()
            f["ends"] = now + 2.0
            f["thread"] = th
        return f

    def status(wb, frame) -> None:
        now = time.perf_counter()
        if state["t0"] is None:
            state["t0"] = now
        t = now - state["t0"]
        if wb.stats.latency_ms:
            samples_lat.append((t, wb.stats.latency_ms[-1], wb.machine.mode.value,
                                int(frame.timestamp // CYCLE_S)))
        for k, v in wb.stats.stage_ms.items():
            if len(v) > state["stage_len"].get(k, 0):
                samples_stage.setdefault(k, []).append((t, v[-1]))
                state["stage_len"][k] = len(v)
        if t - state["last_rss"] >= 1.0:
            samples_rss.append((t, rss_mb()))
            samples_ref.append((t, ref_run()))
            state["last_rss"] = t
        while state["next"] < len(schedule) and t >= schedule[state["next"]][0]:
            f = inject(schedule[state["next"]][1], t, wb)
            faults.append(f)
            state["pending"].append(f)
            state["next"] += 1
        for f in list(state["pending"]):
            if "restore" in f and t >= f["ends"]:
                f.pop("restore")()
            if t < f["ends"] or "restore" in f:
                continue
            f.setdefault("frames_after_end", wb.stats.frames["under"])
            f.setdefault("decoded_after_end", client.decoded())
            net = f["kind"] in ("client_vanished", "datagram_flood")
            if (wb.stats.frames["under"] - f["frames_after_end"] >= 10
                    and (not net or client.decoded() - f["decoded_after_end"] >= 10)):
                f["survived"] = True
                state["pending"].remove(f)
            elif t - f["ends"] > 30.0:
                state["pending"].remove(f)
        if t >= duration:
            wb.stop()

    reports = []
    t_start = time.perf_counter()
    with UdpTransport([("127.0.0.1", client.port)]) as tx:
        while time.perf_counter() - t_start < duration + 60:
            wb = start(backend, cal, out, tx, reopen=backend.reopen, status=status)
            state["stage_len"] = {}
            try:
                reports.append(wb.run())
                if wb._stop:
                    break
                errors.append("the source ended before the run did")
                break
            except Exception as e:  # a fault the loop did not survive: note it, start again
                errors.append(f"{type(e).__name__}: {e}")
                for f in state["pending"]:
                    f["crashed"] = True
                reports.append(wb.report())
        wb.say_goodbye()
    client.close()
    raw.close()

    t_end = samples_lat[-1][0] if samples_lat else duration
    win = 60.0 if not args.quick else duration / 5

    def med(samples, lo, hi):
        v = [x for t, x in samples if lo <= t < hi]
        return float(np.median(v)) if v else float("nan")

    # warm-up: the first fifth, and at least until the scenario's first cycle is over (every
    # mode, the first capture and hull, have run once)
    cycle_start: dict[int, float] = {}
    for t, _, _, c in samples_lat:
        cycle_start.setdefault(c, t)
    warm = max(warm, cycle_start.get(1, warm))
    rss_warm = med(samples_rss, warm, warm + duration / 10)
    rss_end = med(samples_rss, t_end - duration / 10, t_end + 1)
    # drift: like with like. Per mode (a gesture frame and an object frame cost differently,
    # and which modes a minute holds depends on where the scenario is), each latency over
    # the reference workload's median in the same window (the machine is shared and its
    # load changes); windows of one minute, widened to two or three where a mode has fewer
    # than 20 frames in either. The figure is the largest drift over the modes.
    drift, drift_how, per_mode = float("nan"), "no mode had 20 frames in both windows", {}
    for w in (win, 2 * win, 3 * win):
        a0, a1, b0, b1 = warm, warm + w, t_end - w, t_end + 1
        if a1 > b0:
            break
        ref_a, ref_b = med(samples_ref, a0, a1), med(samples_ref, b0, b1)
        per_mode = {}
        for mode in sorted({m for _, _, m, _ in samples_lat}):
            s_m = [(t, x) for t, x, m, _ in samples_lat if m == mode]
            n_a = sum(1 for t, _ in s_m if a0 <= t < a1)
            n_b = sum(1 for t, _ in s_m if b0 <= t < b1)
            la, lb = med(s_m, a0, a1), med(s_m, b0, b1)
            per_mode[mode] = {"first_ms": la, "last_ms": lb, "n_first": n_a, "n_last": n_b,
                              "raw_drift": lb / la if la > 0 else None}
            if n_a >= 20 and n_b >= 20:
                per_mode[mode]["drift"] = (lb / ref_b) / (la / ref_a)
        drifts = [v["drift"] for v in per_mode.values() if "drift" in v]
        if drifts:
            drift = max(drifts)
            drift_how = (f"per mode over the reference workload, windows of {w:.0f} s "
                         f"(reference {ref_a:.2f} ms first, {ref_b:.2f} ms last)")
            break
    all_lat = [(t, x) for t, x, _, _ in samples_lat]
    lat_first = med(all_lat, warm, warm + win)
    lat_last = med(all_lat, t_end - win, t_end + 1)
    step = duration / 10
    windows = {f"{lo:.0f}-{lo + step:.0f}s": {
        "latency_ms": med(all_lat, lo, lo + step), "rss_mb": med(samples_rss, lo, lo + step),
        "reference_ms": med(samples_ref, lo, lo + step),
        **{f"{k}_ms": med(v, lo, lo + step) for k, v in sorted(samples_stage.items())}}
        for lo in np.arange(0, duration, step)}
    # under-desk frames the source made that the loop never read, or read twice; the side
    # camera is not read in object mode by design (its skipped frames are in the meta)
    lost = backend.under.gaps + sum(r.get("repeated", 0) for r in reports)
    survived = sum(1 for f in faults if f["survived"] and not f.get("crashed"))
    figures = {
        "rss_growth_mb": rss_end - rss_warm,
        "latency_drift": drift,
        "faults_survived_ratio": survived / len(faults) if faults else float("nan"),
        "frames_lost_beyond_faults": int(lost),
        "faults_injected": len(faults),
        "frames_under": int(sum(r["frames"]["under"] for r in reports)),
        "latency_first_ms": lat_first,
        "latency_last_ms": lat_last,
        "rss_after_warmup_mb": rss_warm,
    }
    meta = {"duration_s": duration, "quick": args.quick, "warmup_s": warm,
            "latency_drift_how": drift_how, "latency_drift_per_mode": per_mode,
            "per_window_medians": windows,
            "window_s": win, "faults": [{k: v for k, v in f.items()
                                         if k not in ("thread", "restore")} for f in faults],
            "errors_out_of_the_loop": errors,
            "reconnects": sum(r.get("reconnects", 0) for r in reports),
            "bad_frames": sum(r.get("bad_frames", 0) for r in reports),
            "loop_index_gaps_both_cameras": sum(r.get("dropped", 0) for r in reports),
            "under_frames_read": backend.under.read_count,
            "side_frames_skipped_outside_gesture_mode": backend.side.gaps,
            "listener_bad_datagrams": client.lis.decoder.error_reasons,
            "transport": reports[-1].get("transport") if reports else None,
            "note": "wall-clock figures on a shared 2-core machine; the drift is a ratio "
                    "within one run"}
    write_results(args.out, figures, meta)


if __name__ == "__main__":
    main()
