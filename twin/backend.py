"""The twin as a pwb backend: simulated cameras and light controller on one clock.

Opened by ``pwb.backends.open_backend("twin:scenes/scenarios/demo.toml")`` (entry point
``twin``). The two cameras free-run at the rig's frame rate, the side camera half a period
behind the under-desk one (the paper's cameras are not synchronised). Each ``read()``
renders the next exposure of that camera at its own timestamp, with the lights as the
controller had them then, and returns ``(frame, truth)``.
"""

from __future__ import annotations

from pathlib import Path

from pwb.backends import Backend
from pwb.errors import BackendError, ConfigError
from pwb.types import Frame
from twin.lights import SimClock, TwinLights
from twin.scenario import load_scenario
from twin.world import SceneMismatch, TwinWorld


class TwinCamera:
    """A simulated camera (Camera protocol).

    Parameters
    ----------
    world : TwinWorld
    lights : TwinLights
    name : str
        ``"under"`` or ``"side"``.
    period : float
        Seconds between exposures.
    phase : float
        Time of the first exposure.
    loop : bool
        Restart the scenario at its end instead of raising StopIteration (timestamps keep
        increasing).
    """

    def __init__(self, world: TwinWorld, lights: TwinLights, name: str, period: float,
                 phase: float = 0.0, *, loop: bool = False):
        self.world, self.lights, self.name = world, lights, name
        spec = world.rig.camera(name)
        self.width, self.height = spec.width, spec.height
        self.period, self.phase, self.loop = period, phase, loop
        self.index = 0
        self.model = world.models[name]
        self._closed = False

    def read(self):
        if self._closed:
            raise BackendError(f"twin camera {self.name!r} is closed; open the backend again")
        # Free-running: a camera not read for a while delivers its latest exposure (the
        # index counts exposures, so the frames it skipped show as a jump: dropped frames).
        while self.phase + (self.index + 1) * self.period <= self.lights.clock.now:
            self.index += 1
        t = self.phase + self.index * self.period
        duration = self.world.scenario.duration
        if t > duration + 1e-9 and not self.loop:
            raise StopIteration
        t_scene = t % (duration + self.period) if self.loop else t
        self.lights.clock.advance_to(t)
        weights = self.lights.weights_at(t)
        image, truth = self.world.render(self.name, t_scene, weights, self.index)
        truth["timestamp"] = t
        frame = Frame(image, self.index, t, self.name)
        self.index += 1
        return frame, truth

    def close(self) -> None:
        self._closed = True


class _SerialOverPty:
    """The serial driver plus the pty server it talks to; closing one closes both."""

    def __init__(self, driver, server):
        self._driver, self._server = driver, server
        self.count = driver.count

    def __getattr__(self, name):
        return getattr(self._driver, name)

    def close(self) -> None:
        self._driver.close()
        self._server.close()


def open_twin_backend(arg: str, *, realism: bool | None = None, seed: int | None = None,
                      resolution: tuple[int, int] | None = None, loop: bool = False,
                      fps: float | None = None, lights: str = "direct",
                      render_threads: int | None = None,
                      burnt_out: tuple[int, ...] = (),
                      render_rig: str | Path | None = None,
                      share: TwinWorld | None = None) -> Backend:
    """Open the twin on a scenario file.

    Parameters
    ----------
    arg : str
        Path of a scenario TOML (``scenes/scenarios/demo.toml``).
    realism : bool, optional
        Sensor realism; default from the scenario.
    seed : int, optional
        Default from the scenario.
    resolution : (width, height), optional
        Under-desk camera resolution (e.g. (640, 480)); default from the rig.
    render_threads : int, optional
        drjit worker threads for rendering. The live loop asks for 1: a real camera costs
        the host no CPU, and drjit's idle workers otherwise compete with the pipeline for
        this machine's cores right after each frame (it doubled the measured latency).
    lights : {"direct", "serial"}
        ``"serial"`` puts the twin's lights behind its simulated firmware on a pty and hands
        out the real serial driver (:class:`drivers.serial_lights.SerialLightController`),
        so the hardware code path runs byte for byte against the twin.
    burnt_out : tuple of int
        Ceiling lights that obey commands but give no light (a burnt-out lamp), to see
        what capture reports.
    render_rig : path, optional
        A rig file the twin renders with, while the backend reports the scenario's rig as
        the nominal one: lamps that hang where they hang, not where the rig file says (a
        rig that ``extends`` the scenario's and moves its ``ceiling_lights``), and ramp
        over its ``ceiling_lights.settle_s``. What light self-calibration (``pwb
        calibrate-lights``) and the bring-up (``pwb doctor --backend``) are for.
    share : TwinWorld, optional
        Stage the scenario on this world's loaded Mitsuba scene instead of loading one
        (what ``Backend.restage`` passes; :meth:`TwinWorld.restaged`). The frames are the
        same as a fresh open's.

    Raises
    ------
    BackendError
        The scenario cannot be opened, or cannot share ``share``'s scene (another rig, more
        objects than its slots: the message says which; open it without ``share``).
    """
    if not arg:
        raise BackendError("twin: needs a scenario file, e.g. twin:scenes/scenarios/demo.toml")
    path = Path(arg)
    if render_threads is not None:
        import drjit as dr

        dr.set_thread_count(int(render_threads))
    try:
        scenario = load_scenario(path)
    except ConfigError as e:
        raise BackendError(f"twin: cannot open scenario: {e}") from e
    from pwb.rig import load_rig

    rig = load_rig(scenario.rig_path)
    if resolution is not None:
        rig = rig.with_resolution(int(resolution[0]), int(resolution[1]))
    world_rig = rig
    if render_rig is not None:
        world_rig = load_rig(render_rig)
        if resolution is not None:
            world_rig = world_rig.with_resolution(int(resolution[0]), int(resolution[1]))
        for cam in ("under_camera", "side_camera"):  # the lamps move, the cameras do not
            if getattr(world_rig, cam).model().to_dict() != getattr(rig, cam).model().to_dict():
                raise BackendError(f"twin: render_rig {render_rig} changes the {cam}; it may "
                                   "move the ceiling lights only (the backend hands out the "
                                   "scenario rig's cameras as nominal)")
        if world_rig.ceiling.count != rig.ceiling.count:
            raise BackendError(f"twin: render_rig {render_rig} has {world_rig.ceiling.count} "
                               f"ceiling lights, the scenario's rig {rig.ceiling.count}; move "
                               "the lights, keep their number")
    try:
        world = TwinWorld(scenario, world_rig,
                          realism=scenario.realism if realism is None else realism,
                          seed=scenario.seed if seed is None else seed, share=share)
    except SceneMismatch as e:
        raise BackendError(f"twin: {e}; open it as a new backend") from e
    clock = SimClock()
    # the lamps ramp as they really do (render_rig's settle_s), the nominal rig only guesses
    twin_lights = TwinLights(rig.ceiling.count, world_rig.ceiling.settle_s, clock,
                             scenario.light_keys, under_count=len(rig.under_light_positions),
                             burnt_out=tuple(burnt_out))
    controller = twin_lights
    if lights == "serial":
        from drivers.serial_lights import SerialLightController
        from twin.firmware import serve_pty

        server = serve_pty(twin_lights)
        controller = _SerialOverPty(SerialLightController(server.port_name,
                                                          count=rig.ceiling.count), server)
    elif lights != "direct":
        raise BackendError(f"twin: lights={lights!r}; use 'direct' or 'serial'")
    rate = fps or scenario.fps or rig.render.fps
    period = 1.0 / rate
    cams = {"under": TwinCamera(world, twin_lights, "under", period, 0.0, loop=loop),
            "side": TwinCamera(world, twin_lights, "side", period, period / 2, loop=loop)}
    kept = {"resolution": resolution, "render_threads": render_threads,
            "render_rig": render_rig}

    def restage(url: str, **options) -> Backend:
        scheme, _, new_arg = url.partition(":")
        if scheme != "twin":
            raise BackendError(f"restage({url!r}): a twin backend restages twin: scenarios")
        return open_twin_backend(new_arg, **{**kept, **options}, share=world)

    return Backend(cams, controller, dict(world.models), url=f"twin:{arg}", rig=rig,
                   duration=scenario.duration, frame_period=period,
                   clock=lambda: clock.now, truth_meshes=world.truth_meshes, restage=restage)
