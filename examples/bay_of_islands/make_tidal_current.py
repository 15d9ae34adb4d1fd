"""Write ``tidal_current_synthetic.nc``: a SYNTHETIC tidal current for the Bay of Islands.

Not a forecast and not a measurement: a made-up field in CF-NetCDF form, so that the
example ``scenario_flows.json`` plans in a current that changes over the bay and over
the tide.  It is a semi-diurnal (M2, 12.42 h) tidal stream flooding toward the
south-east into the bay and ebbing back, 0.25 m/s in open water and up to 0.6 m/s in
the channel between Moturua and Urupukapuka, slack at 09:00 UTC:

    speed(x, y) = 0.25 + 0.35 exp(-((lon - 174.19)^2 + (lat + 35.22)^2) / 0.02^2)   m/s
    current = speed(x, y) sin(2 pi (t - 09:00) / 12.42 h) * (sin 135 deg, cos 135 deg)

on a 0.01 degree grid (174.00-174.30 E, 35.15-35.35 S), hourly from 2025-03-01 06:00
to 18:00 UTC.  Variables ``uo``/``vo`` (eastward/northward, m/s) carry the CF standard
names ``eastward_sea_water_velocity``/``northward_sea_water_velocity``.

    python examples/bay_of_islands/make_tidal_current.py   # needs xarray (and scipy)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

HERE = Path(__file__).parent
OUT = HERE / "tidal_current_synthetic.nc"
PERIOD_H = 12.42
TOWARD_DEG = 135.0  # flood toward the south-east


def field() -> xr.Dataset:
    lon = np.round(np.arange(174.00, 174.30 + 1e-9, 0.01), 4)
    lat = np.round(np.arange(-35.35, -35.15 + 1e-9, 0.01), 4)
    time = np.arange(np.datetime64("2025-03-01T06:00"), np.datetime64("2025-03-01T18:01"), np.timedelta64(1, "h"))
    glon, glat = np.meshgrid(lon, lat)
    speed = 0.25 + 0.35 * np.exp(-((glon - 174.19) ** 2 + (glat + 35.22) ** 2) / 0.02 ** 2)
    hours = (time - np.datetime64("2025-03-01T09:00")) / np.timedelta64(1, "h")
    phase = np.sin(2 * np.pi * hours / PERIOD_H)[:, None, None]
    a = np.radians(TOWARD_DEG)
    uo = (speed[None] * phase * np.sin(a)).astype("float32")
    vo = (speed[None] * phase * np.cos(a)).astype("float32")
    attrs = lambda name, what: {"standard_name": name, "units": "m s-1", "long_name": f"{what} (SYNTHETIC)"}  # noqa: E731
    return xr.Dataset(
        {"uo": (("time", "latitude", "longitude"), uo, attrs("eastward_sea_water_velocity", "eastward current")),
         "vo": (("time", "latitude", "longitude"), vo, attrs("northward_sea_water_velocity", "northward current"))},
        coords={"time": time, "latitude": ("latitude", lat, {"units": "degrees_north", "standard_name": "latitude"}),
                "longitude": ("longitude", lon, {"units": "degrees_east", "standard_name": "longitude"})},
        attrs={"Conventions": "CF-1.8", "title": "SYNTHETIC tidal current, Bay of Islands (not a forecast)",
               "source": "examples/bay_of_islands/make_tidal_current.py (swarmplan): a made-up M2 tidal stream",
               "comment": "For testing and demonstration only. Do not navigate by it."})


if __name__ == "__main__":
    field().to_netcdf(OUT, engine="scipy")  # netCDF-3 (CF): scipy, no HDF5 library needed
    print(f"wrote {OUT}")
