"""Bring-up of a rig, step by step (``pwb doctor --backend URL``): cameras, lamps, timing.

Stage: tools. What an operator checks once after wiring a rig, and again after changing
it, each step from the frames the cameras deliver:

1. **cameras**: each opens and delivers frames of the rig's size, at the rig's rate;
2. **light timing**: one lamp is switched on from dark while frames are read; the frames'
   mean level gives the *latency* (switch command returned -> output starts to rise) and
   the *settle time* (-> full output), on the frames' timebase. The settle time is saved
   in the calibration folder (section ``light_timing``) and the capture's settle wait
   (:func:`pwb.reconstruction.capture.settle_wait_s`) uses it instead of the rig's guess;
3. **lamps**: each ceiling lamp alone: a lamp that gives no light is named (burnt out,
   unplugged); the pattern it throws on the desk, compared with the pattern each of the
   rig's lamp positions would throw (irradiance ``h / r^3`` of a point source, with the
   camera's vignetting and the glass cancelled by dividing by the mean over the lamps),
   names a lamp wired to the wrong channel;
4. **under and side lights**: each brightens its camera's image;
5. **exposure**: the under-lit desk neither clips nor is too dark; the lamps' frames too.

Nothing here raises for a failed step: each step is a :class:`pwb.check.Check`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pwb.check import Check
from pwb.config import FRAME_CHECKS, FrameChecks
from pwb.errors import BackendError, ConfigError, PwbError

log = logging.getLogger(__name__)

#: Calibration-folder section holding the measured light timing.
SECTION = "light_timing"
#: A camera's measured frame interval may be off the rig's by this fraction.
RATE_TOL = 0.15
#: Frames read per camera for the camera check.
CAMERA_FRAMES = 6
#: Longest wait for a lamp to reach full output (s, frames' timebase).
MAX_SETTLE_S = 2.0
#: A lamp whose light adds less than this fraction of the median lamp's: no light.
MIN_LAMP_FRACTION = 0.25
#: A wiring match needs this much correlation with the expected pattern.
MIN_PATTERN_CORR = 0.5
#: Exposure limits: at most this fraction of desk pixels at full scale...
MAX_CLIPPED = 0.01
#: ...and a 99th percentile of at least this (fraction of full scale) under a ceiling lamp.
MIN_BRIGHT_P99 = 0.15
#: The under lights must add at least this to the empty desk's mean (mostly backscatter).
MIN_UNDER_GAIN = 0.005


@dataclass(frozen=True)
class LightTiming:
    """Light-switch timing measured from frames.

    Attributes
    ----------
    latency_s : float
        From the switch command's return to the first rise of the lamp's output, seconds on
        the frames' timebase (includes the controller's and the frames' delays).
    settle_s : float
        From the switch command's return to full output (what a capture must wait).
    resolution_s : float
        Frame interval the figures were read at (they are interpolated between frames).
    light : int
        Ceiling lamp measured.
    """

    latency_s: float
    settle_s: float
    resolution_s: float
    light: int

    def to_dict(self) -> dict:
        return {"latency_s": self.latency_s, "settle_s": self.settle_s,
                "resolution_s": self.resolution_s, "light": self.light}


def save_light_timing(folder: str | Path, timing: LightTiming, rig: str = "") -> Path:
    """Write the ``light_timing`` section into a calibration folder (others kept)."""
    from pwb.calibration.store import Section, update_section

    return update_section(folder, SECTION, Section(timing.to_dict()), rig)


def load_light_timing(folder: str | Path) -> LightTiming | None:
    """The measured timing in a calibration folder; None where ``pwb doctor`` wrote none."""
    from pwb.calibration.store import load_calibration

    try:
        cal = load_calibration(folder)
    except ConfigError:
        return None
    sec = cal.sections.get(SECTION)
    if sec is None:
        return None
    d = sec.data
    try:
        t = LightTiming(float(d["latency_s"]), float(d["settle_s"]), float(d["resolution_s"]),
                        int(d["light"]))
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(Path(folder) / "calibration.json", f"sections.{SECTION}",
                          f"is damaged ({e})", "run `pwb doctor --backend URL` again") from None
    if not (np.isfinite(t.settle_s) and 0 <= t.settle_s <= 10):
        raise ConfigError(Path(folder) / "calibration.json", f"sections.{SECTION}.settle_s",
                          f"must be 0..10 s, got {t.settle_s}",
                          "run `pwb doctor --backend URL` again")
    return t


def use_light_timing(backend, folder: str | Path) -> LightTiming | None:
    """Give ``backend`` the settle time measured for this rig (``backend.settle_s``)."""
    t = load_light_timing(folder)
    if t is not None:
        backend.settle_s = t.settle_s
        log.info("lights settle in %.3f s (measured by pwb doctor)", t.settle_s)
    return t


@dataclass
class BringUpReport:
    """What the bring-up found."""

    checks: list = field(default_factory=list)
    timing: LightTiming | None = None
    wiring: dict[int, int] = field(default_factory=dict)  # channel -> lamp it behaves as
    burnt_out: list[int] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)


# -- frames ------------------------------------------------------------------------------------

class _Frames:
    """Reads the backend's cameras in step (under, then side) and keeps the latest time."""

    def __init__(self, backend):
        self.b = backend
        self.t_seen = -np.inf
        self.period = backend.frame_period or (1.0 / backend.rig.render.fps
                                               if backend.rig is not None else 1 / 30)

    def read(self, name: str = "under"):
        f, _info = self.b.cameras[name].read()  # info is ground truth: never read here
        self.t_seen = max(self.t_seen, f.timestamp)
        return f

    def now(self) -> float:
        """When a command returns, on the frames' timebase."""
        return float(self.b.clock()) if self.b.clock is not None else self.t_seen + self.period

    def settled(self, name: str, wait_s: float, n: int = 2) -> np.ndarray:
        """Mean of ``n`` frames exposed ``wait_s`` after now (call right after a switch)."""
        t0 = self.now()
        imgs = []
        for _ in range(int(wait_s / self.period) + 60):
            f = self.read(name)
            if f.timestamp > t0 + wait_s:
                imgs.append(f.image.astype(np.float32))
                if len(imgs) == n:
                    return np.mean(imgs, axis=0)
        raise BackendError(f"camera {name!r} gave no frame {wait_s:.2f} s after a switch")


def _level(image: np.ndarray) -> float:
    return float(np.mean(image[::2, ::2]))


# -- the steps ---------------------------------------------------------------------------------

def check_cameras(backend, fr: _Frames) -> list:
    out = []
    rig = backend.rig
    for name, cam in backend.cameras.items():
        want = (rig.camera(name).width, rig.camera(name).height) if rig is not None else None
        try:
            frames = [fr.read(name) for _ in range(CAMERA_FRAMES)]
        except (PwbError, StopIteration) as e:
            out.append(Check(f"camera-{name}", False, f"no frames: {e}",
                             "check the camera's cable and its device index in the URL"))
            continue
        h, w = frames[0].image.shape[:2]
        problems = []
        if want is not None and (w, h) != want:
            problems.append(f"frames are {w}x{h}, the rig says {want[0]}x{want[1]}")
        if (cam.width, cam.height) != (w, h):
            problems.append(f"the camera reports {cam.width}x{cam.height} but delivers {w}x{h}")
        t = np.array([f.timestamp for f in frames])
        dt = float(np.median(np.diff(t)))
        rate = 1.0 / dt if dt > 0 else float("inf")
        if np.any(np.diff(t) <= 0):
            problems.append("timestamps do not increase")
        if abs(dt - fr.period) > RATE_TOL * fr.period:
            problems.append(f"{rate:.1f} frames/s, the rig expects {1 / fr.period:.1f}")
        jumps = int(sum(b.index - a.index - 1 for a, b in zip(frames, frames[1:], strict=False)))
        detail = f"{w}x{h} at {rate:.1f} frames/s" + (f", {jumps} dropped" if jumps else "")
        out.append(Check(f"camera-{name}", not problems,
                         detail + ("; " + "; ".join(problems) if problems else ""),
                         "set the camera's resolution and frame rate to the rig's, or fix "
                         "[under_camera]/[side_camera] and render.fps in the rig file"
                         if problems else ""))
    return out


def measure_light_timing(backend, fr: _Frames, light: int) -> tuple[LightTiming | None, str]:
    """Switch ``light`` on from dark and read its rise from the frames' mean level."""
    ctl = backend.lights
    ctl.set_under(False)
    ctl.set_side(False)
    ctl.set_ceiling(None)
    levels = [_level(fr.read().image) for _ in range(4)]
    t_end = fr.now() + MAX_SETTLE_S / 2
    while max(levels[-4:]) - min(levels[-4:]) > 0.01 * max(levels[-1], 1e-3):
        f = fr.read()  # whatever was lit before goes dark
        levels.append(_level(f.image))
        if f.timestamp > t_end:
            break
    dark = levels[-3:]
    ctl.set_ceiling(light)
    t_switch = fr.now()
    series = []
    while True:
        f = fr.read()
        series.append((f.timestamp, _level(f.image)))
        if f.timestamp > t_switch + MAX_SETTLE_S:
            break
        if len(series) >= 8:  # settled: the last five within 1 % of their range
            last = [v for _, v in series[-5:]]
            span = max(v for _, v in series) - float(np.mean(dark))
            if span > 0 and max(last) - min(last) < 0.01 * span and min(last) > 0.9 * (
                    float(np.mean(dark)) + span):
                break
    ctl.set_ceiling(None)
    lo = float(np.mean(dark))
    hi = float(np.mean([v for _, v in series[-3:]]))
    noise = float(np.std(dark)) + 1e-4
    if hi - lo < max(5 * noise, 0.01):
        return None, f"lamp {light} did not brighten the desk ({lo:.3f} -> {hi:.3f})"
    t = np.array([s[0] for s in series])
    v = (np.array([s[1] for s in series]) - lo) / (hi - lo)

    def crossing(x: float) -> float:
        i = int(np.argmax(v >= x))
        if i == 0:  # already there at the first frame: from the switch on
            return t_switch + (float(t[0]) - t_switch) * x / max(float(v[0]), x)
        return float(t[i - 1] + (x - v[i - 1]) / (v[i] - v[i - 1]) * (t[i] - t[i - 1]))

    if v[0] >= 0.9:  # full within the first frame: the lamp is faster than the camera
        return LightTiming(0.0, float(t[0] - t_switch), float(fr.period), int(light)), ""
    t10, t90 = crossing(0.1), crossing(0.9)
    ramp = max((t90 - t10) / 0.8, 0.0)
    start = t10 - 0.1 * ramp
    latency = max(start - t_switch, 0.0)
    settle = max(start + ramp - t_switch, latency)
    return LightTiming(float(latency), float(settle), float(fr.period), int(light)), ""


def _expected_patterns(backend, lights_world: np.ndarray, shape) -> tuple[np.ndarray, np.ndarray]:
    """Irradiance of each lamp on the desk as the under camera sees it, (L, h, w), and the
    valid-pixel mask (rays that meet the desk inside its area)."""
    rig = backend.rig
    model = backend.nominal_models.get("under") or rig.under_camera.model()
    h, w = shape
    sy, sx = model.height / h, model.width / w
    vv, uu = np.mgrid[0:h, 0:w]
    pts = np.stack([(uu.ravel() + 0.5) * sx - 0.5, (vv.ravel() + 0.5) * sy - 0.5], axis=1)
    desk = model.unproject_to_plane(pts, rig.desk.z)
    hx, hy = rig.desk.half_extent
    ok = (np.abs(desk[:, 0]) < 0.95 * hx) & (np.abs(desk[:, 1]) < 0.95 * hy)
    d = lights_world[:, None, :] - desk[None, :, :]
    r = np.linalg.norm(d, axis=2)
    e = d[:, :, 2] / r ** 3
    return e.reshape(len(lights_world), h, w), ok.reshape(h, w)


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    den = float(np.sqrt((a * a).sum() * (b * b).sum()))
    return float((a * b).sum() / den) if den > 0 else 0.0


def check_lamps(backend, fr: _Frames, wait_s: float, lights_world: np.ndarray,
                checks: FrameChecks = FRAME_CHECKS) -> tuple[list, dict[int, int], list[int]]:
    """Each ceiling lamp alone: gives light, and throws the pattern of its rig position."""
    from scipy.optimize import linear_sum_assignment

    ctl = backend.lights
    n = ctl.count
    ctl.set_ceiling(None)
    dark = fr.settled("under", wait_s)
    imgs = {}
    for k in range(n):
        ctl.set_ceiling(k)
        imgs[k] = fr.settled("under", wait_s)
    ctl.set_ceiling(None)
    step = 4
    lit = {k: np.clip(im - dark, 0, None)[::step, ::step] for k, im in imgs.items()}
    gain = {k: float(np.mean(v)) for k, v in lit.items()}
    med = float(np.median(list(gain.values())))
    burnt = [k for k in range(n) if gain[k] < MIN_LAMP_FRACTION * med
             or float(np.percentile(imgs[k], 99)) < checks.dark_p99]
    good = [k for k in range(n) if k not in burnt]
    exp, ok = _expected_patterns(backend, lights_world, next(iter(lit.values())).shape)
    valid = ok & np.all([lit[k] > 1e-4 for k in good], axis=0) if good else ok
    wiring: dict[int, int] = {}
    corr = np.zeros((n, n))
    if len(good) >= 2 and valid.sum() > 20:
        mean_seen = np.mean([lit[k] for k in good], axis=0)
        mean_exp = np.mean(exp[good], axis=0)
        for k in good:
            seen = np.log(lit[k][valid] / mean_seen[valid])
            for j in good:
                corr[k, j] = _corr(seen, np.log(exp[j][valid] / mean_exp[valid]))
        rows, cols = linear_sum_assignment(-corr[np.ix_(good, good)])
        wiring = {good[r]: good[c] for r, c in zip(rows, cols, strict=True)}
    out = []
    pos = lights_world
    inv = {j: k for k, j in wiring.items()}  # lamp place -> the channel that lights it
    for k in range(n):
        clipped = float(np.mean(imgs[k][::2, ::2] >= 0.999))
        if k in burnt:
            out.append(Check(f"lamp-{k}", False,
                             f"channel {k} gives no light (adds {gain[k]:.4f}, the median lamp "
                             f"{med:.4f})", f"lamp {k} is burnt out or unplugged: check its "
                             "LED, its driver and the wire to channel "
                             f"{k} of the lamp board"))
            continue
        j = wiring.get(k, k)
        problems, fix = [], ""
        if j != k:
            problems.append(f"lights the desk as lamp {j} at ({pos[j][0]:.2f}, {pos[j][1]:.2f}) "
                            f"should (correlation {corr[k, j]:.2f}, with its own position "
                            f"{corr[k, k]:.2f})")
            fix = (f"the lamp hanging at lamp {j}'s place is wired to channel {k}: move the "
                   f"wire on channel {k} to channel {j} (lamp {k}'s place is lit by channel "
                   f"{inv.get(k, '?')}) on the lamp board, or fix [ceiling_lights] in the rig "
                   "file")
        elif wiring and corr[k, k] < MIN_PATTERN_CORR:
            problems.append(f"its light matches no lamp position well (correlation "
                            f"{corr[k, k]:.2f})")
            fix = "check where the lamp hangs against the rig file, then `pwb calibrate-lights`"
        if clipped > MAX_CLIPPED:
            problems.append(f"{100 * clipped:.1f} % of the image clips")
            fix = fix or "lower the camera's exposure or gain, or the lamp's current"
        detail = f"adds {gain[k]:.3f} of full scale" + (
            f", pattern correlation {corr[k, k]:.2f}" if wiring else "")
        out.append(Check(f"lamp-{k}", not problems,
                         detail + ("; " + "; ".join(problems) if problems else ""), fix))
    swapped = {k: j for k, j in wiring.items() if k != j}
    detail = (", ".join(f"channel {k} -> lamp {j}" for k, j in sorted(swapped.items()))
              if swapped else f"every channel lights its own lamp ({len(good)} checked)")
    if len(good) < 2:
        detail = "fewer than two lamps give light: wiring not checked"
    out.append(Check("wiring", not swapped and len(good) >= 2, detail,
                     "rewire the channels named above (see docs/hardware.md, wiring)"
                     if swapped or len(good) < 2 else ""))
    if good:
        p99 = float(np.median([np.percentile(imgs[k][::2, ::2], 99) for k in good]))
        clip = float(np.median([np.mean(imgs[k][::2, ::2] >= 0.999) for k in good]))
        problems = []
        if clip > MAX_CLIPPED:
            problems.append(f"{100 * clip:.1f} % of the desk clips: lower the under camera's "
                            "exposure or gain")
        if p99 < MIN_BRIGHT_P99:
            problems.append(f"too dark: 99th percentile {p99:.3f}, want >= {MIN_BRIGHT_P99}: "
                            "raise the under camera's exposure or gain, or the lamps' current")
        out.append(Check("exposure", not problems,
                         f"desk under one ceiling lamp: 99th percentile {p99:.3f} of full "
                         f"scale, {100 * clip:.2f} % clipped (median lamp)",
                         "; ".join(problems)))
    return out, wiring, burnt


def check_under_and_side(backend, fr: _Frames, wait_s: float) -> list:
    """The under-desk illuminators brighten the under view without clipping it; the side
    spotlight is switched (an empty desk shows it nothing: it lights only an arm)."""
    ctl = backend.lights
    out = []
    ctl.set_ceiling(None)
    ctl.set_side(False)
    dark_u = fr.settled("under", wait_s)
    ctl.set_under(True)
    lit_u = fr.settled("under", wait_s)
    ctl.set_under(False)
    gain = _level(lit_u) - _level(dark_u)
    clipped = float(np.mean(lit_u[::2, ::2] >= 0.999))
    problems = []
    if gain <= MIN_UNDER_GAIN:
        problems.append("the under-desk illuminators give no light: check their driver and "
                        "the under channel of the lamp board")
    if clipped > MAX_CLIPPED:
        problems.append(f"{100 * clipped:.1f} % of the under-lit desk clips: lower the under "
                        "camera's exposure or gain, or the illuminators' current")
    out.append(Check("under-lights", not problems,
                     f"add {gain:.3f} of full scale to the empty desk, {100 * clipped:.2f} % "
                     "clipped", "; ".join(problems)))
    if "side" in backend.cameras:
        off = fr.settled("side", wait_s)
        ctl.set_side(True)
        on = fr.settled("side", wait_s)
        ctl.set_side(False)
        g = _level(on) - _level(off)
        out.append(Check("side-light", True,
                         f"adds {g:.4f} of full scale to the side view" if g > MIN_UNDER_GAIN
                         else "switched; no change in the side view of the empty desk, as "
                         "designed (the spotlight lights only an arm over the desk: hold one "
                         "there to see it)"))
    return out


def bring_up(backend, *, lights_world: np.ndarray | None = None,
             checks: FrameChecks = FRAME_CHECKS) -> BringUpReport:
    """Run every bring-up step on an opened backend; never raises for a failed step.

    Parameters
    ----------
    backend : pwb.backends.Backend
        Live (twin or hardware), with a light controller and the rig.
    lights_world : (L, 3) float, optional
        Where the lamps hang; default the rig's ``ceiling_lights``.
    """
    rep = BringUpReport()
    if backend.rig is None:
        rep.checks.append(Check("rig", False, f"{backend.url} names no rig",
                                "give the rig in the URL (cv:...,rig=scenes/rigs/x.toml)"))
        return rep
    fr = _Frames(backend)
    try:
        rep.checks += check_cameras(backend, fr)
        if backend.lights is None:
            rep.checks.append(Check("lights", False, f"{backend.url} has no light controller",
                                    "add lights=/dev/ttyACM0 to the cv: URL"))
            return rep
        pos = np.asarray(lights_world if lights_world is not None
                         else backend.rig.ceiling.positions, float)
        gl = backend.rig.ceiling.gesture_light
        why = ""
        for k in [gl] + [i for i in range(backend.lights.count) if i != gl]:
            rep.timing, why = measure_light_timing(backend, fr, k)
            if rep.timing is not None:
                break
        if rep.timing is None:
            rep.checks.append(Check("light-timing", False, why or "no lamp gave light",
                                    "check the lamp board's power and the serial cable"))
            return rep
        t = rep.timing
        fast = t.settle_s <= t.resolution_s * 1.01
        rep.checks.append(Check("light-timing", True,
                                f"lamp {t.light}: " + (
                                    f"at full output in the first frame, at most "
                                    f"{1e3 * t.settle_s:.0f} ms after the switch"
                                    if fast else f"latency {1e3 * t.latency_s:.0f} ms, settled "
                                    f"after {1e3 * t.settle_s:.0f} ms")
                                + f" (rig guesses {1e3 * backend.rig.ceiling.settle_s:.0f} ms; "
                                f"frames every {1e3 * t.resolution_s:.0f} ms)"))
        wait = t.settle_s + 0.5 * fr.period
        lamp_checks, rep.wiring, rep.burnt_out = check_lamps(backend, fr, wait, pos, checks)
        rep.checks += lamp_checks
        rep.checks += check_under_and_side(backend, fr, wait)
    except StopIteration:
        rep.checks.append(Check("frames", False, "the source ended during the bring-up",
                                "use a live backend (or twin:... with a long scenario)"))
    except PwbError as e:
        rep.checks.append(Check("devices", False, str(e), "fix the device named above"))
    finally:
        if backend.lights is not None:
            try:
                backend.lights.set_ceiling(None)
                backend.lights.set_under(False)
                backend.lights.set_side(False)
            except PwbError:
                pass
    return rep
