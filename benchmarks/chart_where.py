"""What a chart ``where`` filter can cost: the longest expression the grammar allows.

``python benchmarks/chart_where.py [N]`` writes a GeoPackage of N point features
(default 200 000) with two attributes into a temporary folder and prints the seconds
GDAL takes to read it through :func:`swarmplan.io.charts.read_chart` with no filter,
a simple ``where`` and a 500-character one (the most :func:`check_where` accepts: 40
ORed comparisons), plus the extrapolation to ``MAX_FEATURES``. The grammar admits no
functions or sub-queries, so the time is one pass over the features.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyogrio
import shapely

from swarmplan.io import charts


def main(n: int) -> None:
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rocks.gpkg"
        xy = rng.uniform(0, 10_000, size=(n, 2))
        depth = rng.uniform(-5, 30, n)
        kind = rng.integers(0, 100, n).astype(np.int32)
        pyogrio.raw.write(path, geometry=shapely.to_wkb(shapely.points(xy)), field_data=[depth, kind],
                          fields=["VALSOU", "CATOBS"], layer="rocks", driver="GPKG", geometry_type="Point", crs=None)
        longest = " OR ".join(f"(CATOBS = {k} AND VALSOU < {k % 7})" for k in range(40))
        longest = longest[: charts.MAX_WHERE_CHARS].rsplit(" OR ", 1)[0]
        cases = {"no filter": None, "simple": "VALSOU < 2", f"{len(longest)} characters": longest}
        print(f"{n:,} point features, GeoPackage")
        for name, where in cases.items():
            spec = {"type": "file", "path": path.name}  # keep-in: points read, not buffered
            if where:
                spec["where"] = where
            t0 = time.perf_counter()
            _, info = charts.read_chart(spec, "bench", Path(tmp), None, None, None, "keep_in")
            wall = time.perf_counter() - t0
            print(f"  {name:>16}: {wall:6.2f} s, {info['features']:,} features kept; "
                  f"x{charts.MAX_FEATURES / n:.0f} for MAX_FEATURES: {wall * charts.MAX_FEATURES / n:6.1f} s")


if __name__ == "__main__":
    import warnings

    warnings.filterwarnings("ignore", message="'crs' was not provided")
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200_000)
