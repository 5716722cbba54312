"""Latency of the live loop, its frame rate at the cameras' rate, button to mesh.

Run: ``python benchmarks/bench_latency.py [--quick] [--out FILE]``. Plays the demo scenario
through the live workbench (``pwb.startup.start``) with a real UDP listener on loopback,
three times per run (``_prerender.FrameStore``): rendering (the frames kept), then from
memory as fast as the loop takes them, then from memory paced at the cameras' rate.

- ``frame_to_datagram_ms_*``: per under-desk frame, the time from ``read()`` returning
  (both cameras' frames in gesture mode) to ``sendto`` having returned for every datagram
  of that frame, in the rendering pass (rendering is not counted: on hardware the frame
  arrives from the camera);
- ``live_fps``: under-desk exposures the loop consumed per wall-clock second in the
  pass from memory (capture and hull included): the rate it can sustain with rendering
  off its clock; ``live_paced_late_frames``: frames the paced pass handed over more than
  one frame period late (a real camera would have dropped them);
- ``button_to_mesh_frames``: from the press's acceptance to the mesh's announcement, in
  frame periods of the twin's clock (the paced pass), with the exposures read and what
  ran after the capture (:func:`button_to_mesh`).

Writes ``benchmarks/results/latency.json`` and prints it beside the paper's budget
(section 8). The calibration folder ``calibration/`` is made on first use (about 90 s on
the twin).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from _common import ROOT, Reference, parse_args, write_results
from _prerender import FrameStore

from pwb.env import configure_llvm

PAPER = [("vision (1 object / 5 objects)", "43 / 60 ms"), ("network (UDP)", "8 ms"),
         ("system latency (theory, confirmed)", "101-118 ms"),
         ("target for selection (section 3)", "75-100 ms")]


def button_to_mesh(rep: dict, meshes: list, period: float) -> list[dict]:
    """From the virtual button's press being accepted (the switch to CAPTURE) to the mesh's
    announcement, in the twin's clock and in frame periods: the light switches, the settle
    waits and the exposures up to the last frame read (its timestamp), then what ran after
    it on the wall clock (the last view's polygon, the side cone, the hull, the export and
    the datagram: on hardware the camera clock runs on during it) and any per-view work
    done during the capture that outlasted the next light's settle wait. The button's dwell
    (``MODES.button_dwell_s``, before the press is accepted) is given beside, not counted.
    """
    from pwb.config import MODES

    starts = [tr["t"] for tr in rep["transitions"] if tr["to"] == "capture"]
    out = []
    for t0, m in zip(starts, meshes, strict=False):
        if not m.get("ok"):
            continue
        after_s = (m["after_capture_ms"] + m["overlap_excess_ms"]) / 1e3
        t_mesh = m["t"] + after_s
        out.append({"frames": (t_mesh - t0) / period, "s": t_mesh - t0,
                    "capture_frames": (m["t"] - t0) / period,
                    "exposures": m["exposures"], "frames_kept": m["frames_kept"],
                    "capture_s": m["t"] - t0, "after_capture_ms": m["after_capture_ms"],
                    "overlap_excess_ms": m["overlap_excess_ms"], "hull_ms": m["hull_ms"],
                    "button_dwell_s": MODES.button_dwell_s,
                    "bound": "the capture: per light one switch, then each camera read "
                             "until it delivers a frame exposed the settle time "
                             "(ceiling_lights.settle_s + margin) after the switch, the next "
                             "light switched at once (the side camera runs half a period "
                             "behind: 1-2 frame periods a light); retakes while the "
                             "pressing hand is still in view; then the hull after the "
                             "last frame (each other view's polygon made during the next "
                             "light's settle wait)"})
    return out


def bundle_peer(repeats: int) -> tuple[dict, dict]:
    """pwb's OSC encoder against python-osc's builders on the same bundle.

    The content is what the live loop sends for five objects moving on the desk (one
    ``/tuio/2Dobj`` bundle from :class:`pwb.output.tuio.TuioEncoder`: source, alive, five
    set messages and fseq). pwb: :func:`pwb.output.osc.message` for each message and
    :func:`pwb.output.osc.bundle`. python-osc: ``OscMessageBuilder`` (each argument added
    with its type tag) and ``OscBundleBuilder``, then ``.build().dgram``. Both give the same
    bytes (checked). Median over ``repeats`` bundles, in microseconds; the whole
    ``TuioEncoder.update`` of that frame (kinematics, change test, the bundle) beside.
    """
    from pythonosc.osc_bundle import OscBundle
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    from pwb.output import osc
    from pwb.output.tuio import TuioEncoder, TuioObject

    enc = TuioEncoder()

    def objs(t):
        return [TuioObject(k + 1, k, 0.1 * k + 0.05 * t, -0.05 * k + 0.02 * t, 0.3 * k + t)
                for k in range(5)]

    enc.update(0.0, objects=objs(0.0))
    (dgram,) = enc.update(1 / 30, objects=objs(1 / 30))
    content = []  # (address, types, args)
    for el in OscBundle(dgram):
        types = "".join({int: "i", float: "f", str: "s"}[type(a)] for a in el.params)
        content.append((el.address, types, tuple(el.params)))

    def pwb_bundle():
        return osc.bundle([osc.message(a, t, *args) for a, t, args in content])

    def pythonosc_bundle():
        b = OscBundleBuilder(IMMEDIATELY)
        for a, t, args in content:
            m = OscMessageBuilder(address=a)
            for tag, arg in zip(t, args, strict=True):
                m.add_arg(arg, tag)
            b.add_content(m.build())
        return b.build().dgram

    same = pwb_bundle() == pythonosc_bundle() == dgram

    def med_us(fn):
        for _ in range(50):
            fn()
        ts = np.empty(repeats)
        for i in range(repeats):
            t0 = time.perf_counter()
            fn()
            ts[i] = time.perf_counter() - t0
        return float(np.median(ts) * 1e6)

    t = [2 / 30]

    def update():
        t[0] += 1 / 30
        enc.update(t[0], objects=objs(t[0]))

    figures = {"pwb_bundle_us": med_us(pwb_bundle),
               "pythonosc_bundle_us": med_us(pythonosc_bundle)}
    meta = {"bundle_peer": {"content": "one /tuio/2Dobj bundle: source, alive, 5 set, fseq",
                            "bytes": len(dgram), "identical_bytes": bool(same),
                            "tuio_encoder_update_us": med_us(update),
                            "repeats": repeats}}
    return figures, meta


LIVE_FPS_NOTE = (
    "live_fps: under-desk exposures the live loop consumed per wall-clock second (wb.run "
    "only: gesture, object and capture modes, the hull included) with the twin's frames "
    "pre-rendered: the scenario is played once rendering (its frames kept, "
    "_prerender.FrameStore), then again served from memory as fast as the loop takes "
    "them: the rate the pipeline can sustain, rendering not on its clock (>= 30: it keeps "
    "up with 30 fps cameras). live_paced: a third pass serving each frame no earlier than "
    "its exposure time on the wall clock (free-running cameras at their rate); "
    "live_paced_late_frames counts frames the loop took up more than one frame period "
    "after their exposure (a real camera would have dropped them). live_fps_rendering: "
    "the old figure, frames per second of the rendering pass (the renderer's speed). "
    "passes_identical: the later passes asked for exactly the first pass's renders and "
    "saw the same modes, meshes and rays")


def live_pass(store: FrameStore, cal: Path, name: str, max_frames: int | None) -> dict:
    """One play of the demo through the live workbench with a real UDP listener; the
    backend's renders go through ``store`` (``name`` "render": kept; "timed": served from
    memory; "paced": served at the cameras' rate)."""
    from pwb.backends import open_backend
    from pwb.output.listen import TuioListener
    from pwb.output.transport import UdpTransport
    from pwb.startup import DEFAULT_BACKEND, backend_options, start

    with TuioListener("127.0.0.1", 0) as lis:
        lis.start()
        backend = open_backend(DEFAULT_BACKEND, **backend_options(DEFAULT_BACKEND))
        store.attach(backend)
        store.start_pass()
        with UdpTransport([("127.0.0.1", lis.port)]) as tx:
            wb = start(backend, cal, Path("out/bench_latency"), tx)
            misses0 = store.misses
            under0 = store.served.get("under", 0)
            store.pace = name == "paced"
            t0 = time.perf_counter()
            rep = wb.run(max_frames=max_frames)
            wall = time.perf_counter() - t0
        backend.close()
        time.sleep(0.2)
        received = len(lis.events)
    signature = (rep["frames"], [(tr["t"], tr["to"]) for tr in rep["transitions"]],
                 [(m["t"], m["ok"], m["exposures"], m.get("faces")) for m in wb.stats.meshes],
                 rep["rays"]["ok"], sorted(rep["rays"]["failed"].items()))
    return {"wb": wb, "rep": rep, "wall": wall, "backend": backend, "received": received,
            "under_served": store.served.get("under", 0) - under0,
            "misses": store.misses - (misses0 if name == "render" else 0),
            "late_s": list(store.late_s), "signature": signature}


def main() -> None:
    args = parse_args("latency", __doc__.splitlines()[0])
    configure_llvm()
    ref = Reference()
    ref.sample()
    import os

    from pwb.calibration.first_run import ensure_calibration
    from pwb.startup import DEFAULT_BACKEND

    os.chdir(ROOT)
    cal = Path("calibration")
    ensure_calibration(DEFAULT_BACKEND, cal, None)
    runs = 1 if args.quick else 3
    max_frames = 180 if args.quick else None
    lat, per_stage, frames, b2m = [], {}, 0, []
    fps, fps_rendering, paced, same = [], [], [], []
    for _ in range(runs):
        store = FrameStore()
        passes = {}
        for name in ("render", "timed", "paced"):
            out = live_pass(store, cal, name, max_frames)
            passes[name] = out
        ren, timed, pac = passes["render"], passes["timed"], passes["paced"]
        wb, rep = ren["wb"], ren["rep"]
        # the frame -> datagram figures as before: the rendering pass (rendering excluded)
        lat += wb.stats.latency_ms
        for k, v in wb.stats.stage_ms.items():
            per_stage.setdefault(k, []).extend(v)
        frames += rep["frames"]["under"]
        fps_rendering.append(rep["frames"]["under"] / ren["wall"])
        fps.append(timed["under_served"] / timed["wall"])
        paced.append(pac)
        same.append(all(p["signature"] == ren["signature"] and p["misses"] == 0
                        for p in (timed, pac)))
        b2m.extend(button_to_mesh(pac["rep"], pac["wb"].stats.meshes,
                                  pac["backend"].frame_period))
        received = ren["received"]
        wall = ren["wall"]
    a = np.asarray(lat)
    figures = {"frame_to_datagram_ms_median": float(np.median(a)),
               "frame_to_datagram_ms_p95": float(np.percentile(a, 95)),
               "live_fps": float(np.median(fps))}
    period = paced[-1]["backend"].frame_period
    late = [x for p in paced for x in p["late_s"]]
    figures["live_paced_late_frames"] = int(sum(x > period for x in late))
    if b2m:
        figures["button_to_mesh_frames"] = float(np.median([b["frames"] for b in b2m]))
    meta = {"runs": runs, "frames": frames, "events_received_last_run": received,
            "wall_s_last_run": wall, "targets": {"median": 2.0, "p95": 5.0},
            "stage_ms_median": {k: float(np.median(v)) for k, v in per_stage.items()},
            "stage_ms_p95": {k: float(np.percentile(v, 95)) for k, v in per_stage.items()},
            "transitions_last_run": rep["transitions"], "paper": dict(PAPER),
            "live_fps_note": LIVE_FPS_NOTE,
            "live_fps_rendering": float(np.median(fps_rendering)),
            "live_paced": [{"wall_s": p["wall"], "under_frames": p["under_served"],
                            "fps": p["under_served"] / p["wall"],
                            "late_frames": len(p["late_s"]),
                            "late_over_one_period": int(sum(x > period for x in p["late_s"])),
                            "max_late_ms": 1e3 * max(p["late_s"], default=0.0)}
                           for p in paced],
            "passes_identical": bool(all(same)),
            "button_to_mesh": b2m}
    f, m = bundle_peer(2000 if args.quick else 20000)
    figures.update(f)
    meta.update(m)
    ref.add_to(figures, meta)
    write_results(args.out, figures, meta)
    print("\npaper's budget (section 8)            pwb (this run, no rendering)")
    for (k, v), ours in zip(PAPER, [f"{meta['stage_ms_median'].get('objects', 0):.2f} ms "
                                    "objects stage (median)",
                                    "loopback sendto inside the figure above",
                                    f"{figures['frame_to_datagram_ms_median']:.2f} ms median "
                                    "frame -> datagram", ""], strict=True):
        print(f"  {k:<36} {v:<12} {ours}")


if __name__ == "__main__":
    main()
