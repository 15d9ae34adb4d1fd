"""ArduPilot SITL instances for a plan's vehicles (tests, ``benchmarks/sitl.py``).

The binaries come from an ArduPilot build (``../shared/sitl/build.sh``:
``ardupilot/build/sitl/bin``); the environment variable ``SWARMPLAN_SITL_BIN`` names
that folder. Each vehicle runs as its own instance (``-I k``: MAVLink on TCP
``5760 + 10 k``), in its own folder, with its home at its start and the parameter
files ArduPilot's ``sim_vehicle.py`` uses for that model (``Tools/autotest``, found
beside the build, or ``SWARMPLAN_SITL_DEFAULTS``): boats are Rover's ``motorboat``
(FRAME_CLASS 2, with its 3 m/s wind, 0.5 m/s tide and waves), aircraft ``plane`` or
Copter's ``quad``.
"""

from __future__ import annotations

import math
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

ENV_BIN = "SWARMPLAN_SITL_BIN"
ENV_DEFAULTS = "SWARMPLAN_SITL_DEFAULTS"

#: vehicle type -> (binary, model, default parameter files under Tools/autotest)
MODELS = {
    "boat": ("ardurover", "motorboat", ("default_params/rover.parm", "default_params/motorboat.parm")),
    "rover": ("ardurover", "rover", ("default_params/rover.parm",)),
    "plane": ("arduplane", "plane", ("models/plane.parm",)),
    "copter": ("arducopter", "+", ("default_params/copter.parm",)),
}

#: The motorboat model's top speed, m/s: its full throttle balances its hull drag at
#: 10 m/s (libraries/SITL/SIM_Sailboat.cpp, which MotorBoat reuses), so a boat planned
#: faster can never keep its schedule there. Such a boat runs on the rover model (20 m/s,
#: SIM_Rover.h) with the boat's parameters (FRAME_CLASS 2: the boat's navigation).
MOTORBOAT_TOP_MPS = 10.0
FAST_BOAT = ("ardurover", "rover", ("default_params/rover.parm", "default_params/motorboat.parm"))


def sitl_bin() -> Path | None:
    """The SITL binary folder named by ``SWARMPLAN_SITL_BIN`` (None when unset)."""
    value = os.environ.get(ENV_BIN)
    return Path(value) if value else None


def missing(vehicle_types) -> str | None:
    """Why SITL cannot fly these vehicle types here (None: it can)."""
    folder = sitl_bin()
    if folder is None:
        return f"{ENV_BIN} is not set (the folder of ArduPilot's SITL binaries, ../shared/sitl/build.sh)"
    for vt in vehicle_types:
        if vt not in MODELS:
            return f"no SITL model for vehicle type {vt!r}"
        if not (folder / MODELS[vt][0]).is_file():
            return f"{folder / MODELS[vt][0]} not found"
    if _defaults_dir(folder) is None:
        return f"Tools/autotest not found beside {folder}; set {ENV_DEFAULTS}"
    return None


def _defaults_dir(folder: Path) -> Path | None:
    given = os.environ.get(ENV_DEFAULTS)
    for cand in ([Path(given)] if given else []) + [folder.parents[2] / "Tools" / "autotest"
                                                     if len(folder.parents) > 2 else folder]:
        if (cand / "default_params").is_dir():
            return cand
    return None


@dataclass
class Instance:
    """One running SITL vehicle: its process, MAVLink URL and folder."""

    vid: str
    process: subprocess.Popen
    url: str
    folder: Path

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start(vid: str, vehicle_type: str, lat: float, lon: float, heading_deg: float, instance: int, folder,
          speedup: float = 10.0, speed_mps: float = 0.0) -> Instance:
    """Start one SITL vehicle at ``lat, lon`` facing ``heading_deg``; ``folder`` holds its eeprom and logs.
    A boat planned at ``speed_mps`` above 90 % of :data:`MOTORBOAT_TOP_MPS` runs on :data:`FAST_BOAT`."""
    bin_dir = sitl_bin()
    why = missing([vehicle_type])
    if why:
        raise RuntimeError(why)
    exe, model, params = MODELS[vehicle_type]
    if vehicle_type == "boat" and speed_mps > 0.9 * MOTORBOAT_TOP_MPS:
        exe, model, params = FAST_BOAT
    defaults = _defaults_dir(bin_dir)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cmd = [str(bin_dir / exe), "--model", model, "--speedup", f"{speedup:g}", "-I", str(instance), "--wipe",
           "--home", f"{lat:.7f},{lon:.7f},0,{heading_deg % 360:.0f}",
           "--defaults", ",".join(str(defaults / p) for p in params)]
    with open(folder / "sitl.out", "wb") as out:
        proc = subprocess.Popen(cmd, cwd=folder, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    return Instance(vid, proc, f"tcp:127.0.0.1:{5760 + 10 * instance}", folder)


def heading(lonlat0, lonlat1) -> float:
    """Initial heading from one lon/lat to another, degrees clockwise from north (flat-earth, short legs)."""
    (lon0, lat0), (lon1, lat1) = lonlat0, lonlat1
    return math.degrees(math.atan2((lon1 - lon0) * math.cos(math.radians(lat0)), lat1 - lat0))


def wait_port(port: int, timeout_s: float = 60.0) -> bool:
    """Wait until something listens on TCP ``port`` on this machine (a SITL instance's SERIAL0)."""
    import socket
    import time

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with socket.socket() as s:
            s.settimeout(1.0)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.5)
    return False


def start_for(crafts, folder, speedup: float = 10.0, first_instance: int = 0) -> list[Instance]:
    """One SITL instance per craft (``swarmplan.fly.session.Craft``), at its start facing its first leg."""
    out = []
    try:
        for k, c in enumerate(crafts):
            pts = c.doc["mission"]["items"]
            lat, lon = c.doc["mission"]["plannedHomePosition"][:2]
            nxt = next((p["params"][4:6] for p in pts[1:] if p["command"] == 16
                        and (p["params"][4], p["params"][5]) != (lat, lon)), (lat, lon + 1e-3))
            inst = start(c.id, c.vehicle_type, lat, lon, heading((lon, lat), (nxt[1], nxt[0])),
                         first_instance + k, Path(folder) / c.id, speedup, float(c.route.speed_mps))
            out.append(inst)
        for inst in out:
            port = int(inst.url.rsplit(":", 1)[1])
            if not wait_port(port):
                raise RuntimeError(f"{inst.vid}: SITL did not open port {port} (see {inst.folder / 'sitl.out'})")
    except BaseException:
        for inst in out:
            inst.stop()
        raise
    return out
