"""``pwb doctor``: check that this machine can run the twin, and say how to fix what cannot.

With ``--backend URL`` it brings up a rig instead (:mod:`pwb.bringup`: cameras, each lamp,
the wiring, the measured light timing, exposure; :func:`bring_up_main`).

Each check returns a :class:`Check`; none raises. Mitsuba is probed in a child process
because a bad LLVM makes drjit *abort* (SIGABRT), which no ``try`` can catch, and because a
failed JIT start would poison this interpreter for the rest of the run.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import TextIO

from pwb import env
from pwb.check import Check

log = logging.getLogger(__name__)

#: Generous: the first LLVM JIT compile of a render kernel takes ~1 s on two cores.
PROBE_TIMEOUT_S = 120.0
#: Lines of the probe's stderr shown when it fails.
STDERR_TAIL_LINES = 12
#: Every check, in the order run and reported.
CHECK_NAMES = ("llvm19-lib", "mitsuba-render", "mitsuba-variant", "opencv", "trimesh-manifold",
               "openexr", "rig")

_SETUP_FIX = "run `bash scripts/setup.sh` (as root for the apt step)"
_LLVM_FIX = (f"apt-get update && apt-get install -y libllvm19 (or run `bash scripts/setup.sh` "
             f"as root), and leave {env.LLVM_ENV_VAR} unset or pointing at {env.LLVM19_PATH}")


# The child process: reports the variants, then renders a 16x16 lit rectangle and clips it.
# It imports nothing from pwb, so it probes the installed Mitsuba alone.
_PROBE_SCRIPT = r"""
import json, sys
import mitsuba as mi
print("VARIANTS " + json.dumps(list(mi.variants())), flush=True)
mi.set_variant(sys.argv[1])
import drjit as dr
import numpy as np
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "direct"},
    "sensor": {
        "type": "perspective", "fov": 60,
        "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 3], target=[0, 0, 0],
                                                   up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": 16, "height": 16, "pixel_format": "luminance",
                 "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": 4},
    },
    "rect": {"type": "rectangle", "bsdf": {"type": "diffuse"}},
    "light": {"type": "point", "position": [0, 0, 1], "intensity": {"type": "spectrum",
                                                                     "value": 5.0}},
})
# dr.clip lowers to llvm.minimum/maximum, which LLVM 14/15 cannot select for x86 vectors:
# the exact abort that a wrong LLVM causes in the twin's real kernels.
img = np.asarray(dr.clip(mi.render(scene), 0.0, 1.0))
print("RENDER " + json.dumps({"shape": list(img.shape), "mean": float(img.mean()),
                              "finite": bool(np.isfinite(img).all())}), flush=True)
"""


def _no_core_dump() -> None:
    """In the child: an expected SIGABRT should not leave a core file in the cwd."""
    try:
        import resource

        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ImportError, ValueError, OSError):
        pass


def _probe_mitsuba(variant: str) -> tuple[Check, Check]:
    """Run the probe; return the (render, variant) checks."""
    env.configure_llvm()
    cmd = [sys.executable, "-c", _PROBE_SCRIPT, variant]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=PROBE_TIMEOUT_S,
                              env=dict(os.environ), preexec_fn=_no_core_dump)
    except subprocess.TimeoutExpired:
        c = Check("mitsuba-render", False, f"the 16x16 test render took over {PROBE_TIMEOUT_S:g} s",
                  _LLVM_FIX)
        return c, Check("mitsuba-variant", False, "not checked (probe timed out)", _SETUP_FIX)

    lines = dict(ln.split(" ", 1) for ln in proc.stdout.splitlines() if ln.startswith(
        ("VARIANTS ", "RENDER ")))
    variants = json.loads(lines["VARIANTS"]) if "VARIANTS" in lines else None
    if variants is None:
        vcheck = Check("mitsuba-variant", False, "mitsuba did not import in the probe",
                       _SETUP_FIX)
    elif variant in variants:
        vcheck = Check("mitsuba-variant", True, f"{variant} in {len(variants)} variants")
    else:
        vcheck = Check("mitsuba-variant", False,
                       f"{variant} not among {', '.join(variants)}",
                       f"install the pinned mitsuba wheel: {_SETUP_FIX}")

    if proc.returncode == 0 and "RENDER" in lines:
        r = json.loads(lines["RENDER"])
        ok = r["finite"] and r["mean"] > 0
        detail = (f"{variant}: 16x16 render, mean {r['mean']:.3g}, "
                  f"LLVM {os.environ.get(env.LLVM_ENV_VAR, '(drjit default search)')}")
        return Check("mitsuba-render", ok, detail,
                     "" if ok else "the render came back black or NaN; " + _LLVM_FIX), vcheck
    if proc.returncode < 0:
        try:
            how = f"killed by {signal.Signals(-proc.returncode).name}"
        except ValueError:
            how = f"killed by signal {-proc.returncode}"
    else:
        how = f"exit status {proc.returncode}"
    # LLVM's "Cannot select" abort dumps its selection DAG (hundreds of "0x55..: f32 = ..."
    # lines); keep the lines a person can read.
    readable = [ln.rstrip() for ln in proc.stderr.splitlines()
                if ln.strip() and not ln.lstrip().startswith("0x")]
    tail = "\n".join(readable[-STDERR_TAIL_LINES:])
    detail = f"test render failed ({how})" + (f":\n{tail}" if tail else "")
    if "Cannot select" in proc.stderr:
        detail += "\n(drjit 1.5 picked up an LLVM older than 19)"
    return Check("mitsuba-render", False, detail, _LLVM_FIX), vcheck


def _check_llvm_file() -> Check:
    chosen = os.environ.get(env.LLVM_ENV_VAR)
    if os.path.isfile(env.LLVM19_PATH):
        extra = f" ({env.LLVM_ENV_VAR}={chosen})" if chosen and chosen != env.LLVM19_PATH else ""
        return Check("llvm19-lib", True, env.LLVM19_PATH + extra)
    return Check("llvm19-lib", False, f"{env.LLVM19_PATH} is missing", _LLVM_FIX)


def _check_opencv() -> Check:
    try:
        import cv2
        import numpy as np
    except ImportError as e:
        return Check("opencv", False, f"import failed: {e}", _SETUP_FIX)
    if not hasattr(cv2, "CAP_IMAGES"):
        return Check("opencv", False, f"cv2 {cv2.__version__} lacks CAP_IMAGES (replay backend)",
                     _SETUP_FIX)
    img = (np.arange(12 * 16, dtype=np.uint16).reshape(12, 16) % 256).astype(np.uint8)
    ok, buf = cv2.imencode(".png", img)
    back = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if ok else None
    if back is None or back.shape != img.shape or not np.array_equal(back, img):
        return Check("opencv", False, f"cv2 {cv2.__version__}: PNG round trip failed",
                     _SETUP_FIX)
    return Check("opencv", True, f"cv2 {cv2.__version__}, CAP_IMAGES, PNG round trip")


def _check_meshes() -> Check:
    try:
        import manifold3d  # noqa: F401  (trimesh's boolean engine)
        import trimesh
    except ImportError as e:
        return Check("trimesh-manifold", False, f"import failed: {e}", _SETUP_FIX)
    try:
        a = trimesh.creation.box((1.0, 1.0, 1.0))
        b = trimesh.creation.box((1.0, 1.0, 1.0))
        b.apply_translation((0.5, 0.0, 0.0))
        vol = trimesh.boolean.intersection([a, b], engine="manifold").volume
    except Exception as e:  # any engine failure is a broken install for our purposes
        return Check("trimesh-manifold", False, f"boolean intersection failed: {e}", _SETUP_FIX)
    if abs(vol - 0.5) > 1e-6:
        return Check("trimesh-manifold", False, f"box intersection volume {vol}, expected 0.5",
                     _SETUP_FIX)
    return Check("trimesh-manifold", True, f"trimesh {trimesh.__version__}, manifold3d "
                 f"{metadata.version('manifold3d')}, boolean ok")


def _check_openexr() -> Check:
    try:
        import OpenEXR
    except ImportError as e:
        return Check("openexr", False, f"import failed: {e}", _SETUP_FIX)
    return Check("openexr", True, f"OpenEXR {getattr(OpenEXR, '__version__', '?')}")


def _check_rig(rig_path: Path) -> Check:
    from pwb.errors import PwbError
    from pwb.rig import load_rig

    try:
        rig = load_rig(rig_path)
    except PwbError as e:
        return Check("rig", False, str(e), "fix the field named above")
    u, s = rig.under_camera, rig.side_camera
    return Check("rig", True, f"{rig_path.name}: '{rig.name}', under {u.width}x{u.height}, "
                 f"side {s.width}x{s.height}, {rig.ceiling.count} ceiling lights")


def run_checks(rig_path: str | Path | None = None, *,
               variant: str = env.MITSUBA_VARIANT) -> list[Check]:
    """Run every check, in order; never raises.

    Parameters
    ----------
    rig_path : path, optional
        Rig file to load; default :data:`pwb.env.DEFAULT_RIG`.
    variant : str
        Mitsuba variant to probe.
    """
    rig_path = Path(rig_path) if rig_path is not None else env.DEFAULT_RIG
    probe: list[tuple[Check, Check]] = []  # one child process serves two checks

    def mitsuba(i: int) -> Check:
        if not probe:
            probe.append(_probe_mitsuba(variant))
        return probe[0][i]

    steps: list[tuple[str, Callable[[], Check]]] = [
        ("llvm19-lib", _check_llvm_file),
        ("mitsuba-render", lambda: mitsuba(0)),
        ("mitsuba-variant", lambda: mitsuba(1)),
        ("opencv", _check_opencv),
        ("trimesh-manifold", _check_meshes),
        ("openexr", _check_openexr),
        ("rig", lambda: _check_rig(rig_path)),
    ]
    assert tuple(name for name, _ in steps) == CHECK_NAMES
    checks = []
    for name, step in steps:
        try:
            checks.append(step())
        except Exception as e:  # a check that crashes is a failed check, not a crashed doctor
            log.debug("check %s crashed", name, exc_info=True)
            checks.append(Check(name, False, f"{type(e).__name__}: {e}", "report this as a bug"))
    return checks


def format_check(c: Check) -> str:
    """One check as console lines: ``[ ok ] name  detail``, plus ``fix:`` when it failed."""
    head, *rest = c.detail.splitlines() or [""]
    lines = [f"[{' ok ' if c.ok else 'FAIL'}] {c.name:<17} {head}"]
    lines += [f"{'':24}{ln}" for ln in rest]
    if not c.ok and c.fix:
        lines.append(f"{'':24}fix: {c.fix}")
    return "\n".join(lines)


def main(rig_path: str | Path | None = None, *, out: TextIO | None = None) -> int:
    """Run the checks and write the report to ``out`` (default stdout).

    Returns
    -------
    int
        0 when every check passed, 1 otherwise.
    """
    out = out or sys.stdout
    checks = run_checks(rig_path)
    for c in checks:
        out.write(format_check(c) + "\n")
    failed = [c.name for c in checks if not c.ok]
    if failed:
        out.write(f"{len(failed)} of {len(checks)} checks failed: {', '.join(failed)}\n")
        return 1
    out.write(f"all {len(checks)} checks passed\n")
    return 0


def bring_up_main(url: str, calibration: str | Path | None = None, *,
                  out: TextIO | None = None, **options) -> int:
    """Open ``url``, run the bring-up, write the report; save the timing in ``calibration``.

    Parameters
    ----------
    url : str
        Backend URL; the twin is opened looping (a bring-up outlasts a short scenario).
    calibration : path, optional
        Folder the measured light timing goes to (section ``light_timing``); None: not saved.
    **options
        For the backend's opener (the twin's ``render_rig=``, ``burnt_out=``, ...).

    Returns
    -------
    int
        0 when every step passed, 1 otherwise.
    """
    from pwb.backends import open_backend
    from pwb.bringup import bring_up, save_light_timing
    from pwb.errors import PwbError

    out = out or sys.stdout
    if url.startswith("twin:"):
        options.setdefault("loop", True)
    try:
        backend = open_backend(url, **options)
    except PwbError as e:
        out.write(format_check(Check("open", False, str(e), "fix the URL or the device named "
                                     "above")) + "\n")
        return 1
    with backend:
        rep = bring_up(backend)
    for c in rep.checks:
        out.write(format_check(c) + "\n")
    if rep.timing is not None and calibration is not None:
        try:
            save_light_timing(calibration, rep.timing, getattr(backend.rig, "path", ""))
            out.write(f"saved the light timing (settle {1e3 * rep.timing.settle_s:.0f} ms) in "
                      f"{calibration}: the capture waits that long after each switch\n")
        except (OSError, PwbError) as e:
            out.write(f"could not save the light timing in {calibration}: {e}\n")
    failed = [c.name for c in rep.checks if not c.ok]
    if failed:
        out.write(f"{len(failed)} of {len(rep.checks)} bring-up steps failed: "
                  f"{', '.join(failed)}\n")
        return 1
    out.write(f"all {len(rep.checks)} bring-up steps passed\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
