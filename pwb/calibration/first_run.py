"""The first-run calibration: make what a calibration folder lacks before the live loop.

Stage: calibration, start-up. ``pwb run`` (and the benchmarks) call
:func:`ensure_calibration` with the backend URL. On the twin, every missing section is made
by playing its calibration scenario (:mod:`pwb.calibration.sessions`) and every library
object is learned (:mod:`pwb.tracking.learning`), once. On hardware nothing is played:
a missing ``under``/``side`` section or library is refused with the commands to run, and
a missing ``lights`` section is a note (the rig's nominal lights work, less well).
"""

from __future__ import annotations

import logging
import tomllib
from collections.abc import Callable
from pathlib import Path

from pwb.calibration.store import load_calibration
from pwb.errors import ConfigError

log = logging.getLogger(__name__)

OBJECT_LIBRARY = Path("scenes/objects/library.toml")


def missing_sections(url: str, folder: str | Path) -> list[str]:
    """What ``folder`` lacks for ``pwb run`` on ``url``: of under, side, objects, lights.

    ``lights`` counts as missing on the twin only (on hardware the nominal lights are used).
    """
    folder = Path(folder)
    have = set()
    if (folder / "calibration.json").is_file():
        have = set(load_calibration(folder).sections)
    missing = [s for s in ("under", "side") if s not in have]
    if not (folder / "objects.json").is_file():
        missing.append("objects")
    if "lights" not in have and url.startswith("twin:"):
        missing.append("lights")
    return missing


def ensure_calibration(url: str, folder: str | Path, learn: list[str] | None = None, *,
                       report: Callable[[str], None] | None = None) -> list[str]:
    """Make what the calibration folder lacks, on the twin; say what to run elsewhere.

    Parameters
    ----------
    url : str
        The backend the live loop will run on.
    folder : path
        Calibration folder (made where missing).
    learn : list of str, optional
        Twin only: the objects to learn (default every mesh of
        ``scenes/objects/library.toml``).
    report : callable(str), optional
        Where progress lines go (default: logging).

    Returns
    -------
    made : list of str
        The sections made (empty where nothing was missing).

    Raises
    ------
    ConfigError
        Not the twin and a section other than ``lights`` is missing; or a session failed.
    """
    from pwb.calibration.sessions import (
        calibrate_lights_session,
        calibrate_side_session,
        calibrate_under_session,
    )
    from pwb.env import REPO_ROOT
    from pwb.tracking.learning import learn_object

    report = report or log.info
    folder = Path(folder)
    missing = missing_sections(url, folder)
    if not url.startswith("twin:"):
        if not (folder / "calibration.json").is_file() or \
                "lights" not in load_calibration(folder).sections:
            report("pwb run: no 'lights' section: the reconstruction uses the rig's nominal "
                   "light positions; run `pwb calibrate-lights` to measure them")
        if missing:
            raise ConfigError(folder, "calibration", f"lacks {', '.join(missing)}",
                              "run `pwb calibrate`, `pwb calibrate-side` and `pwb learn NAME` "
                              "for each object on this rig first")
        return []
    if not missing:
        return []
    report(f"pwb run: first run on the twin: calibrating into {folder}/ ({', '.join(missing)})")
    scenarios = REPO_ROOT / "scenes" / "scenarios"
    if "under" in missing:
        calibrate_under_session(f"twin:{scenarios / 'calibrate.toml'}", folder)
    if "side" in missing:
        calibrate_side_session(f"twin:{scenarios / 'calibrate_side.toml'}", folder)
    if "lights" in missing:
        done = calibrate_lights_session(f"twin:{scenarios / 'calibrate_lights.toml'}", folder,
                                        report=report)
        if done.path is None:
            raise ConfigError(folder, "lights", f"light calibration failed: "
                              f"{done.calibration.reason}", "run `pwb calibrate-lights -v`")
    if "objects" in missing:
        names = learn or sorted(tomllib.loads((REPO_ROOT / OBJECT_LIBRARY).read_text())
                                ["objects"])
        for name in names:
            learn_object(name, calibration=folder)
    return missing
