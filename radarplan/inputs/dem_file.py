"""A scenario's DEM file: an ESRI ASCII grid in the scenario's frame, or a GeoTIFF.

Every problem is one line naming the file (never quoting it).  A DEM must be complete
(no NaN or no-data cells) over the area it covers, and cover every route point and radar
site it is asked about; a GeoTIFF is warped onto a regular grid of the scenario's local
frame (rasterio, bilinear), keeping the largest rectangle the source fills.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from radarplan.common.files import FileProblem, read_bytes
from radarplan.common.text import literal
from radarplan.inputs.grid import Grid

MAX_DEM_BYTES = 256 << 20
# A grid value written with 17 significant digits, a sign, an exponent and a separator
# fits in 26 characters; a body longer than this per cell is not the grid its header says.
MAX_CHARS_PER_VALUE = 32
TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")   # classic and BigTIFF
MAX_DEM_CELLS = 16_000_000
_ASC_KEYS = ("ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter", "cellsize",
             "dx", "dy", "nodata_value")


class DemProblem(Exception):
    """One line saying what is wrong with the DEM file."""


def read_dem(path: Path, name: str, frame=None) -> Grid:
    """The DEM in ``path`` (shown to the user as ``name``); ``frame`` is the scenario's
    LocalFrame, needed for a GeoTIFF."""
    return parse_dem(read_dem_bytes(path, name), path.suffix, name, frame)


def read_dem_bytes(path: Path, name: str) -> bytes:
    try:
        return read_bytes(path, MAX_DEM_BYTES, name)
    except FileProblem as exc:
        raise DemProblem(str(exc)) from None


def parse_dem(data: bytes, suffix: str, name: str, frame=None) -> Grid:
    """The DEM in ``data``, read from a file named ``*suffix``."""
    suffix = suffix.lower()
    if suffix not in (".tif", ".tiff", ".asc"):
        raise DemProblem(f"{name}: unknown DEM format (expected .asc or .tif)")
    # The format is judged by content, not by the name: a text file named .tif is no
    # GeoTIFF, and only GDAL's GTiff driver is let near the bytes (no VRT or other
    # format that could name files elsewhere).
    if suffix in (".tif", ".tiff"):
        if data[:4] not in TIFF_MAGIC:
            raise DemProblem(f"{name}: not a GeoTIFF (it does not start with a TIFF header)")
        if frame is None:
            raise DemProblem(f"{name}: a GeoTIFF needs the scenario's origin to be placed "
                             "(origin: {lat_deg: ..., lon_deg: ...})")
        return _read_geotiff(data, name, frame)
    if data[:4] in TIFF_MAGIC:
        raise DemProblem(f"{name}: a TIFF file named .asc; name a GeoTIFF .tif")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise DemProblem(f"{name}: not a UTF-8 text file") from None
    return _read_ascii_grid(text, name)


def _read_ascii_grid(text: str, name: str) -> Grid:
    """ESRI ASCII grid: a header of ``key value`` lines, then rows from north to south."""
    lines = text.splitlines()
    header: dict[str, float] = {}
    first = 0   # the first line of values
    for line_no, line in enumerate(lines, start=1):
        parts = line.split()
        if parts and parts[0].lower() not in _ASC_KEYS:
            break
        first = line_no
        if not parts:
            continue
        if len(parts) != 2:
            raise DemProblem(f"{name}:{line_no}: header lines are 'key value'")
        try:
            value = float(parts[1]) if len(parts[1]) <= 64 else math.nan
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise DemProblem(f"{name}:{line_no}: {literal(parts[0][:20])} is not a finite "
                             "number")
        if parts[0].lower() in header:
            raise DemProblem(f"{name}:{line_no}: {parts[0].lower()} given twice")
        header[parts[0].lower()] = value
    for key in ("ncols", "nrows"):
        if key not in header:
            raise DemProblem(f"{name}: the header lacks {key}")
    ncols, nrows = header["ncols"], header["nrows"]
    if ncols != int(ncols) or nrows != int(nrows) or ncols < 2 or nrows < 2:
        raise DemProblem(f"{name}: ncols and nrows must be whole numbers of at least 2")
    if ncols * nrows > MAX_DEM_CELLS:
        raise DemProblem(f"{name}: more than {MAX_DEM_CELLS} cells")
    ncols, nrows = int(ncols), int(nrows)
    body_lines = lines[first:]
    if sum(len(line) + 1 for line in body_lines) > ncols * nrows * MAX_CHARS_PER_VALUE:
        raise DemProblem(f"{name}: far more data than its {nrows} rows of {ncols} values")
    body = " ".join(body_lines).split()
    dx = header.get("dx", header.get("cellsize"))
    dy = header.get("dy", header.get("cellsize"))
    if dx is None or dy is None or not (dx > 0 and dy > 0) or not math.isfinite(dx + dy):
        raise DemProblem(f"{name}: cellsize (or dx and dy) must be given and positive")
    if "xllcenter" in header and "yllcenter" in header:
        x0, y0 = header["xllcenter"], header["yllcenter"]
    elif "xllcorner" in header and "yllcorner" in header:
        x0, y0 = header["xllcorner"] + dx / 2, header["yllcorner"] + dy / 2
    else:
        raise DemProblem(f"{name}: the header needs xllcorner/yllcorner or xllcenter/yllcenter")
    if len(body) != ncols * nrows:
        raise DemProblem(f"{name}: {len(body)} values for {nrows} rows of {ncols}")
    try:
        z = np.array(body, dtype=float).reshape(nrows, ncols)
    except ValueError:
        raise DemProblem(f"{name}: a value is not a number") from None
    nodata = header.get("nodata_value")
    holes = ~np.isfinite(z) | ((z == nodata) if nodata is not None else False)
    if holes.any():
        raise DemProblem(f"{name}: {int(holes.sum())} cells have no data (NaN or "
                         "nodata_value); fill them before planning")
    # Rows run north to south; the Dem indexes x first, y from the south.
    return _checked(Grid(x0, y0, dx, dy, z[::-1].T.copy()), name)


def _read_geotiff(data: bytes, name: str, frame) -> Grid:
    try:
        import rasterio
        from rasterio.io import MemoryFile
        from rasterio.warp import Resampling, calculate_default_transform, reproject
    except ImportError:
        raise DemProblem(f"{name}: reading GeoTIFF needs rasterio "
                         "(pip install 'radarplan[geo]')") from None
    try:
        # From memory, GTiff only, no side-car files looked for: what is planned on is
        # these bytes and nothing they might point at.
        with rasterio.Env(GDAL_DISABLE_READDIR_ON_OPEN="EMPTY_DIR"), MemoryFile(data) as mem, \
                mem.open(driver="GTiff") as src:
            if src.crs is None:
                raise DemProblem(f"{name}: the GeoTIFF has no CRS; its cells cannot be placed")
            if src.width * src.height > MAX_DEM_CELLS:
                raise DemProblem(f"{name}: more than {MAX_DEM_CELLS} cells")
            grid = src.read(1, masked=True).astype(float)
            if np.ma.count_masked(grid) or not np.isfinite(grid.filled(0.0)).all():
                holes = int(np.ma.count_masked(grid) + (~np.isfinite(grid.filled(0.0))).sum())
                raise DemProblem(f"{name}: {holes} cells have no data (NaN or nodata); "
                                 "fill them before planning")
            dst_crs = frame.crs
            transform, width, height = calculate_default_transform(
                src.crs, dst_crs, src.width, src.height, *src.bounds)
            if width * height > MAX_DEM_CELLS:
                raise DemProblem(f"{name}: more than {MAX_DEM_CELLS} cells in the local frame")
            out = np.full((height, width), np.nan)
            reproject(grid.filled(np.nan), out, src_transform=src.transform, src_crs=src.crs,
                      dst_transform=transform, dst_crs=dst_crs, src_nodata=np.nan,
                      dst_nodata=np.nan, resampling=Resampling.bilinear)
    except DemProblem:
        raise
    except Exception as exc:  # rasterio raises its own classes for every unreadable file
        raise DemProblem(f"{name}: not a readable GeoTIFF ({type(exc).__name__})") from None
    out = _largest_filled(out)
    if out is None:
        raise DemProblem(f"{name}: nothing of it lies in the scenario's frame")
    rows, cols, z = out
    dx, dy = transform.a, -transform.e
    if abs(transform.b) > 1e-9 or abs(transform.d) > 1e-9 or dx <= 0 or dy <= 0:
        raise DemProblem(f"{name}: the warped grid is rotated; cannot use it")
    # Cell centres: the transform maps (col + 0.5, row + 0.5) to x, y (rows from the north).
    x0 = transform.c + (cols.start + 0.5) * dx
    y_top = transform.f - (rows.start + 0.5) * dy
    y0 = y_top - (z.shape[0] - 1) * dy
    return _checked(Grid(x0, y0, dx, dy, z[::-1].T.copy()), name)


def _largest_filled(z: np.ndarray):
    """Rows and columns of a rectangle free of NaN, trimmed from the edges inwards (a
    warped footprint's empty corners); None when nothing is left."""
    r0, r1, c0, c1 = 0, z.shape[0], 0, z.shape[1]
    while r1 - r0 >= 2 and c1 - c0 >= 2:
        block = np.isnan(z[r0:r1, c0:c1])
        if not block.any():
            return slice(r0, r1), slice(c0, c1), z[r0:r1, c0:c1]
        edges = {"top": block[0].mean(), "bottom": block[-1].mean(),
                 "left": block[:, 0].mean(), "right": block[:, -1].mean()}
        worst = max(edges, key=edges.get)
        if edges[worst] == 0.0:   # a hole inside, not an edge to trim
            return None
        if worst == "top":
            r0 += 1
        elif worst == "bottom":
            r1 -= 1
        elif worst == "left":
            c0 += 1
        else:
            c1 -= 1
    return None


def _checked(dem: Grid, name: str) -> Grid:
    if not np.isfinite(dem.z).all() or np.abs(dem.z).max() > 20_000.0:
        raise DemProblem(f"{name}: altitudes must be finite and within 20 km of sea level")
    return dem


def write_ascii_grid(dem: Grid, path: Path) -> None:
    """The DEM as an ESRI ASCII grid in the scenario's frame (what a result folder keeps)."""
    nx, ny = dem.z.shape
    lines = [f"ncols {nx}", f"nrows {ny}", f"xllcenter {dem.x0!r}", f"yllcenter {dem.y0!r}"]
    lines += [f"cellsize {dem.dx!r}"] if dem.dx == dem.dy else [f"dx {dem.dx!r}", f"dy {dem.dy!r}"]
    lines += [" ".join(f"{v:.2f}" for v in dem.z[:, j]) for j in range(ny - 1, -1, -1)]
    path.write_text("\n".join(lines) + "\n")


__all__ = ["DemProblem", "parse_dem", "read_dem", "read_dem_bytes", "write_ascii_grid"]
