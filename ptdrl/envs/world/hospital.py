"""Procedural hospital floor plans (after the AWS RoboMaker hospital world, ~25 m x 50 m).

``generate_hospital(seed)`` returns an :class:`~ptdrl.envs.world.maps.OccupancyMap` of a
one-storey hospital: an outer wall; a "racetrack" corridor system (two long ward corridors, an
end corridor joined to them by square L corners and/or rounded corners drawn as curved bands, and
cross corridors meeting them in T junctions); wards of patient rooms (with beds) that open onto
the corridors through single doors; a lobby / waiting area with furniture and side offices; a
nurses' station (a counter in an open hub between the ward corridors); a day room behind every
rounded corner; a few carts parked along corridor walls. The seed permutes and varies the plan
(mirroring, corridor widths and positions, room depths and counts, door positions, which corners
are curved, cross corridor count/positions, furniture) inside the configured envelope.

Everything is rasterised with vectorised numpy masks on a grid whose origin ``(0, 0)`` is the
building's lower-left outer corner (``margin_m`` adds an occupied border outside it, shifting
``origin`` to ``(-margin_m, -margin_m)``). Named places (room centres, lobby, nurses' station,
corridor points) are checked to be at least ``place_clearance`` from any obstacle and mutually
reachable for a disk robot of radius ``robot_radius``. ``generate_hospital_layout`` returns the
same plan with its metadata (rooms, doors, corridor cross-sections, furniture) for tests and
tools.

Canonical frame used while building (before the seeded mirroring): the lobby is at the bottom
(low y), ward corridor "a" on the left (low x), the end corridor at the top.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ptdrl.envs.world.maps import OccupancyMap

Range = tuple[float, float]
Rect = tuple[float, float, float, float]  # world (x0, y0, x1, y1), metres
Point = tuple[float, float]  # world (x, y), metres

_OFFICE_NAMES = (
    "pharmacy",
    "radiology",
    "laboratory",
    "admin_office",
    "staff_room",
    "consultation",
    "records",
    "storage",
)


@dataclass(frozen=True)
class HospitalParams:
    """Layout knobs (metres unless noted); ranges ``(low, high)`` are drawn per item by the seed.

    ``margin_m``: occupied border outside the building. ``corridor_width``: per corridor (the two
    ward corridors, the end corridor, each cross corridor). ``room_depth``: per row of rooms,
    perpendicular to its corridor; ``room_width``: per room along the corridor. ``door_width``:
    per door. ``lobby_depth``: lobby extent along the building. ``lobby_furniture``: number of
    items (reception desk, rows of benches, tables, plants) kept ``furniture_gap`` apart and from
    the walls (or flush against them). ``curve_radius``: centre-line radius of rounded corners.
    ``cross_corridors``: ``(min, max)`` count of corridors joining the ward corridors.
    ``nurses_station_length``: extent of the open hub holding the counter. ``carts``: number of
    carts parked along corridor walls, each leaving ``cart_passage`` free. ``robot_radius`` and
    ``place_clearance``: the generator's own reachability / clearance checks on the places.
    """

    resolution: float = 0.05
    width_m: float = 25.0
    length_m: float = 50.0
    margin_m: float = 0.0
    wall_thickness: float = 0.15
    corridor_width: Range = (1.8, 3.0)
    door_width: Range = (0.9, 1.2)
    room_depth: Range = (3.0, 4.5)
    room_width: Range = (3.0, 4.5)
    lobby_depth: Range = (9.0, 12.0)
    lobby_furniture: int = 10
    furniture_gap: float = 1.0
    curve_radius: Range = (2.0, 4.0)
    cross_corridors: tuple[int, int] = (1, 2)
    nurses_station_length: Range = (5.0, 7.0)
    carts: int = 4
    cart_passage: float = 1.4
    patient_beds: bool = True
    robot_radius: float = 0.2
    place_clearance: float = 0.5


@dataclass(frozen=True)
class Door:
    """A doorway: centre (middle of the wall), unit direction along the wall, nominal width."""

    room: str
    center: Point
    along: Point
    width: float


@dataclass(frozen=True)
class Room:
    """A room; ``rect`` is its interior (walls excluded), None for the non-rectangular day rooms."""

    name: str
    kind: str  # "patient", "office" or "day_room"
    ward: str | None
    rect: Rect | None
    door: Door


@dataclass(frozen=True)
class Section:
    """A scan line across a corridor from wall to wall; ``width`` is the nominal free width."""

    corridor: str
    start: Point
    end: Point
    width: float


@dataclass(frozen=True)
class Furniture:
    """An obstacle: ``area`` is "lobby" / "nurses_station", a room (beds) or a corridor (carts).

    Parts of one piece (the L-shaped counter) share ``group``.
    """

    area: str
    kind: str
    group: int
    rect: Rect


@dataclass(frozen=True, eq=False)
class HospitalLayout:
    """A generated plan: the grid (``occupied[i, j]``, row i = y), places and metadata."""

    occupied: np.ndarray
    resolution: float
    origin: Point
    name: str
    seed: int
    params: HospitalParams
    places: dict[str, Point]
    rooms: tuple[Room, ...]
    corridor_sections: tuple[Section, ...]
    cart_sections: tuple[Section, ...]
    areas: dict[str, Rect]
    furniture: tuple[Furniture, ...]
    building: Rect = (0.0, 0.0, 0.0, 0.0)
    info: dict[str, object] = field(default_factory=dict)

    def to_map(self) -> OccupancyMap:
        return OccupancyMap.from_occupancy(
            self.occupied, self.resolution, self.origin, name=self.name, places=self.places
        )


def generate_hospital(
    seed: int = 0,
    resolution: float = 0.05,
    width_m: float = 25.0,
    length_m: float = 50.0,
    *,
    margin_m: float = 0.0,
    wall_thickness: float = 0.15,
    corridor_width: Sequence[float] = (1.8, 3.0),
    door_width: Sequence[float] = (0.9, 1.2),
    room_depth: Sequence[float] = (3.0, 4.5),
    room_width: Sequence[float] = (3.0, 4.5),
    lobby_depth: Sequence[float] = (9.0, 12.0),
    lobby_furniture: int = 10,
    furniture_gap: float = 1.0,
    curve_radius: Sequence[float] = (2.0, 4.0),
    cross_corridors: Sequence[int] = (1, 2),
    nurses_station_length: Sequence[float] = (5.0, 7.0),
    carts: int = 4,
    cart_passage: float = 1.4,
    patient_beds: bool = True,
    robot_radius: float = 0.2,
    place_clearance: float = 0.5,
) -> OccupancyMap:
    """A procedural hospital floor (see the module docstring); same seed -> identical map."""
    params = make_params(**{k: v for k, v in locals().items() if k != "seed"})
    return generate_hospital_layout(seed, params).to_map()


def make_params(**kwargs: object) -> HospitalParams:
    """``HospitalParams`` from plain values (lists / Hydra ListConfigs are accepted for ranges)."""
    out: dict[str, object] = {}
    for key, value in kwargs.items():
        if key not in _PARAM_NAMES:
            raise TypeError(f"unknown hospital parameter {key!r}")
        default = getattr(HospitalParams, key)
        if isinstance(default, tuple):
            lo, hi = (type(default[0])(v) for v in value)  # type: ignore[union-attr]
            if lo > hi:
                raise ValueError(f"hospital parameter {key!r}: low {lo} > high {hi}")
            out[key] = (lo, hi)
        elif isinstance(default, bool):
            out[key] = bool(value)
        elif isinstance(default, int):
            out[key] = int(value)  # type: ignore[call-overload]
        else:
            out[key] = float(value)  # type: ignore[arg-type]
    return HospitalParams(**out)  # type: ignore[arg-type]


_PARAM_NAMES = frozenset(HospitalParams.__dataclass_fields__)


def generate_hospital_layout(seed: int = 0, params: HospitalParams | None = None) -> HospitalLayout:
    """The plan behind :func:`generate_hospital`, with its metadata."""
    return _Builder(int(seed), params or HospitalParams()).build()


# --------------------------------------------------------------------------------------------
# builder (canonical frame, integer cells: rows = y, cols = x)
# --------------------------------------------------------------------------------------------


@dataclass
class _Strip:
    """Rooms along one corridor wall: rows/cols of the strip, door side, corridor span."""

    ward: str
    r0: int
    r1: int
    c0: int
    c1: int
    side: str  # wall holding the doors: "left", "right", "bottom", "top"
    span: tuple[int, int]  # corridor extent along the strip axis (cells)


@dataclass(frozen=True)
class _Corridor:
    """A straight corridor (cells): ``cross`` spans its width, ``along`` its length."""

    name: str
    axis: str  # "v": runs along rows (y), cross = cols; "h": runs along cols (x), cross = rows
    cross: tuple[int, int]  # free extent across the corridor, wall to wall (cells)
    along: tuple[int, int]  # extent along the corridor (cells)
    carts: bool  # carts may be parked along its walls


@dataclass(frozen=True)
class _Arc:
    """A rounded corner: a quarter annulus whose width varies linearly with the angle."""

    name: str  # "curve_a" / "curve_b"; the last letter tags the ward corridor and day room
    center: tuple[float, float]  # (row, col), cells
    R: int  # centre-line radius (cells)
    theta: tuple[float, float]  # angular extent (degrees, atan2(dy, dx) in the row/col frame)
    w0: int  # width at theta[0] (cells)
    w1: int  # width at theta[1] (cells)
    outer: float  # angle of the diagonal ray through the day room door (degrees)

    def width(self, theta: float | np.ndarray) -> float | np.ndarray:
        """Band width (cells) at angle ``theta`` (degrees)."""
        th0, th1 = self.theta
        return self.w0 + (self.w1 - self.w0) * (theta - th0) / (th1 - th0)


@dataclass(frozen=True, eq=False)
class _Cut:
    """A carved room (canonical cells); ``box``/``mask`` bound where its place may go."""

    name: str
    kind: str  # "patient", "office", "utility" or "day_room"
    ward: str | None
    rect: tuple[int, int, int, int] | None  # interior rows/cols; None for the day rooms
    door_center: tuple[float, float]  # (row, col), cells
    door_along: tuple[float, float]  # unit (row, col) direction along the wall
    door_width: int  # cells
    target: tuple[float, float]  # desired place (row, col), cells
    box: tuple[int, int, int, int]  # rows/cols searched for the place
    mask: np.ndarray | None  # room cells of ``box`` (None: all of it)


@dataclass(frozen=True)
class _Frame:
    """The seeded skeleton of a plan (canonical frame; cells unless noted).

    Columns: ward corridor a is ``xL0:xL1``, b is ``xR0:xR1``, the central block between them
    ``xC0:xC1``. Rows: the lobby ``y_lobby0:y_lobby1``, the wards start at ``yW0``, the end
    corridor is ``yT0:yT1``. ``cA`` / ``cB``: (row, col) centres of the rounded corners.
    """

    mirror_x: bool
    mirror_y: bool
    curved_a: bool
    curved_b: bool
    left_offices: bool  # offices on both sides of the lobby (else only on side b)
    wL: int  # corridor widths: ward a, ward b, end
    wR: int
    wT: int
    dmin: int  # room depth bounds
    dmax: int
    RA: int  # corner radii
    RB: int
    xL0: int
    xL1: int
    xR0: int
    xR1: int
    xC0: int
    xC1: int
    y_lobby0: int
    y_lobby1: int
    yW0: int
    yT0: int
    yT1: int
    cA: tuple[float, float]
    cB: tuple[float, float]


@dataclass(frozen=True)
class _Core:
    """The central block's layout: ward strips, the middle strips (rows, closed top?), cols."""

    strips: tuple[_Strip, ...]
    mids: tuple[tuple[int, int, bool], ...]
    cols: tuple[int, int]  # cols of the middle strips (utility rooms)


class _Builder:
    def __init__(self, seed: int, p: HospitalParams) -> None:
        if p.resolution <= 0:
            raise ValueError(f"resolution must be positive, got {p.resolution}")
        self.seed = seed
        self.p = p
        self.rng = np.random.default_rng(seed)
        self.res = p.resolution
        self.W = self.cells(p.width_m)
        self.H = self.cells(p.length_m)
        self.t = max(1, self.cells(p.wall_thickness))
        self.occ = np.ones((self.H, self.W), dtype=bool)
        self.rooms: list[_Cut] = []
        self.places: dict[str, tuple[float, float]] = {}  # canonical (row, col) float cells
        self.sections: list[tuple[str, tuple, tuple, int]] = []
        self.cart_sections: list[tuple[str, tuple, tuple, int]] = []
        self.areas: dict[str, tuple[int, int, int, int]] = {}
        self.furniture: list[tuple[str, str, int, tuple[int, int, int, int]]] = []
        self.corridors: list[_Corridor | _Arc] = []
        self._group = 0
        self._edt: np.ndarray | None = None

    # --- units -------------------------------------------------------------------------

    def cells(self, metres: float) -> int:
        return round(metres / self.res)

    def draw(self, rng_range: Range) -> int:
        """An integer number of cells whose length lies inside ``rng_range`` (metres)."""
        lo = math.ceil(rng_range[0] / self.res - 1e-6)
        hi = math.floor(rng_range[1] / self.res + 1e-6)
        hi = max(hi, lo)
        return int(self.rng.integers(lo, hi + 1))

    def carve(self, r0: int, r1: int, c0: int, c1: int) -> None:
        self.occ[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = False

    def fill(self, r0: int, r1: int, c0: int, c1: int) -> None:
        self.occ[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = True

    def _centres(self, r0: int, r1: int, c0: int, c1: int) -> tuple[np.ndarray, np.ndarray]:
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, self.H), min(c1, self.W)
        yy = np.arange(r0, r1, dtype=np.float64)[:, None] + 0.5
        xx = np.arange(c0, c1, dtype=np.float64)[None, :] + 0.5
        return yy, xx

    # --- geometry ------------------------------------------------------------------------

    def arc_polar(self, center: tuple[float, float], bbox: tuple[int, int, int, int]):
        r0, r1, c0, c1 = bbox
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, self.H), min(c1, self.W)
        yy, xx = self._centres(r0, r1, c0, c1)
        dy, dx = yy - center[0], xx - center[1]
        rad = np.hypot(dy, dx)
        theta = np.degrees(np.arctan2(dy, dx))
        return (r0, r1, c0, c1), rad, theta

    def carve_arc(self, arc: _Arc) -> None:
        """Carve a quarter annulus whose width varies linearly with the angle (a curved band)."""
        cy, cx = arc.center
        big = arc.R + max(arc.w0, arc.w1) / 2 + 2
        bbox = (int(cy - big), int(cy + big) + 2, int(cx - big), int(cx + big) + 2)
        (r0, r1, c0, c1), rad, theta = self.arc_polar((cy, cx), bbox)
        th0, th1 = arc.theta
        inside = (theta >= th0) & (theta <= th1)
        band = inside & (np.abs(rad - arc.R) <= arc.width(theta) / 2)
        self.occ[r0:r1, c0:c1] &= ~band

    # --- rooms ---------------------------------------------------------------------------

    def partition(self, length: int) -> list[tuple[int, int]]:
        """Split ``length`` cells into rooms of ``room_width`` separated by walls, as offsets."""
        t = self.t
        wmin = math.ceil(self.p.room_width[0] / self.res - 1e-6)
        wmax = max(wmin, math.floor(self.p.room_width[1] / self.res + 1e-6))
        if length < wmin:
            return []
        nmax = (length + t) // (wmin + t)
        nmin = max(1, -(-(length + t) // (wmax + t)))
        if nmin <= nmax:
            n = int(self.rng.integers(nmin, nmax + 1))
            used = length
        else:
            n = nmax
            used = n * wmax + (n - 1) * t
        total = used - (n - 1) * t
        base = total / n
        dev = self.rng.uniform(-1.0, 1.0, n)
        dev -= dev.mean()
        if n > 1 and np.abs(dev).max() > 0:
            amp = min(base - wmin, wmax - base)
            dev *= amp / np.abs(dev).max() * self.rng.uniform(0.0, 1.0)
        else:
            dev[:] = 0.0
        edges = np.round(np.concatenate([[0.0], np.cumsum(base + dev)])).astype(int)
        edges[-1] = total
        start = 0 if used == length or self.rng.random() < 0.5 else length - used
        out = []
        for w in np.diff(edges):
            out.append((start, start + int(w)))
            start += int(w) + t
        return out

    def add_room(
        self,
        name: str,
        kind: str,
        ward: str | None,
        rect: tuple[int, int, int, int],
        side: str,
        span: tuple[int, int],
        bed: bool,
    ) -> bool:
        """Carve a rectangular room with one door through the wall on ``side``."""
        r0, r1, c0, c1 = rect
        t = self.t
        a0, a1 = (r0, r1) if side in ("left", "right") else (c0, c1)
        lo, hi = max(a0, span[0]), min(a1, span[1])
        dw = self.draw(self.p.door_width)
        dmin = math.ceil(self.p.door_width[0] / self.res - 1e-6)
        for margin in (self.cells(0.3), t):
            lo_m, hi_m = lo + margin, hi - margin
            if hi_m - lo_m >= dw:
                break
        else:
            if hi_m - lo_m < dmin:
                return False
            dw = hi_m - lo_m
        d0 = int(self.rng.integers(lo_m, hi_m - dw + 1))
        self.carve(r0, r1, c0, c1)
        if side == "left":
            door = (d0, d0 + dw, c0 - t, c0)
            center, along = (d0 + dw / 2, c0 - t / 2), (1.0, 0.0)
        elif side == "right":
            door = (d0, d0 + dw, c1, c1 + t)
            center, along = (d0 + dw / 2, c1 + t / 2), (1.0, 0.0)
        elif side == "bottom":
            door = (r0 - t, r0, d0, d0 + dw)
            center, along = (r0 - t / 2, d0 + dw / 2), (0.0, 1.0)
        else:
            door = (r1, r1 + t, d0, d0 + dw)
            center, along = (r1 + t / 2, d0 + dw / 2), (0.0, 1.0)
        self.carve(*door)
        if bed:
            self.add_bed(name, rect, side)
        target = ((r0 + r1) / 2, (c0 + c1) / 2)
        self.rooms.append(_Cut(name, kind, ward, rect, center, along, dw, target, rect, None))
        return True

    def add_bed(self, name: str, rect: tuple[int, int, int, int], side: str) -> None:
        """A 0.9 m x 2.0 m bed, head against the wall opposite the door, beside a side wall."""
        r0, r1, c0, c1 = rect
        blen, bw = self.cells(2.0), self.cells(0.9)
        depth = (c1 - c0) if side in ("left", "right") else (r1 - r0)
        breadth = (r1 - r0) if side in ("left", "right") else (c1 - c0)
        if depth < blen + self.cells(1.0) or breadth < bw + self.cells(1.6):
            return
        low = self.rng.random() < 0.5
        if side in ("left", "right"):
            cb = (c1 - blen, c1) if side == "left" else (c0, c0 + blen)
            rb = (r0, r0 + bw) if low else (r1 - bw, r1)
        else:
            rb = (r1 - blen, r1) if side == "bottom" else (r0, r0 + blen)
            cb = (c0, c0 + bw) if low else (c1 - bw, c1)
        self.add_furniture(name, "bed", (rb[0], rb[1], cb[0], cb[1]), self.new_group())

    def fill_strip(self, strip: _Strip, names: list[str] | None = None, bed: bool = True) -> None:
        """Partition a strip into rooms (each with a door onto the corridor)."""
        vertical = strip.side in ("left", "right")
        a0, a1 = (strip.r0, strip.r1) if vertical else (strip.c0, strip.c1)
        count = sum(1 for r in self.rooms if r.ward == strip.ward and strip.ward)
        for k, (s0, s1) in enumerate(self.partition(a1 - a0)):
            if vertical:
                rect = (a0 + s0, a0 + s1, strip.c0, strip.c1)
            else:
                rect = (strip.r0, strip.r1, a0 + s0, a0 + s1)
            if names is not None:
                if k >= len(names):
                    break
                name, kind, ward = names[k], "office", None
            else:
                name, kind, ward = f"{strip.ward}_room_{count + 1}", "patient", strip.ward
            if self.add_room(name, kind, ward, rect, strip.side, strip.span, bed and bool(ward)):
                count += 1

    # --- furniture -------------------------------------------------------------------------

    def keep_clear(self, area: tuple[int, int, int, int], dist_m: float) -> np.ndarray:
        """Cells of ``area`` within ``dist_m`` of an opening in its boundary (bool, area-shaped)."""
        r0, r1, c0, c1 = area
        R0, R1, C0, C1 = max(r0 - 1, 0), min(r1 + 1, self.H), max(c0 - 1, 0), min(c1 + 1, self.W)
        ring = np.zeros((R1 - R0, C1 - C0), dtype=bool)
        ring[[0, -1], :] = True
        ring[:, [0, -1]] = True
        openings = ring & ~self.occ[R0:R1, C0:C1]
        if not openings.any():
            return np.zeros((r1 - r0, c1 - c0), dtype=bool)
        dist = ndimage.distance_transform_edt(~openings)
        near = dist * self.res <= dist_m
        return near[r0 - R0 : r0 - R0 + (r1 - r0), c0 - C0 : c0 - C0 + (c1 - c0)]

    def fits(
        self,
        area_name: str,
        rect: tuple[int, int, int, int],
        keep: np.ndarray,
        gap: int,
        group: int,
        pending: Sequence[tuple[int, int, int, int]] = (),
    ) -> bool:
        ar0, ar1, ac0, ac1 = self.areas[area_name]
        r0, r1, c0, c1 = rect
        if r0 < ar0 or r1 > ar1 or c0 < ac0 or c1 > ac1 or r1 <= r0 or c1 <= c0:
            return False
        for g in (r0 - ar0, ar1 - r1, c0 - ac0, ac1 - c1):
            if 0 < g < gap:
                return False
        if keep[r0 - ar0 : r1 - ar0, c0 - ac0 : c1 - ac0].any():
            return False
        if self.occ[r0:r1, c0:c1].any():
            return False
        others = [f[3] for f in self.furniture if f[0] == area_name and f[2] != group]
        for q0, q1, p0, p1 in [*others, *pending]:
            dy = max(q0 - r1, r0 - q1, 0)
            dx = max(p0 - c1, c0 - p1, 0)
            if math.hypot(dy, dx) < gap:
                return False
        return True

    def random_rect(
        self, area: tuple[int, int, int, int], h: int, w: int, p_wall: float
    ) -> tuple[int, int, int, int] | None:
        ar0, ar1, ac0, ac1 = area
        if ar1 - ar0 < h or ac1 - ac0 < w:
            return None
        if self.rng.random() < p_wall:  # flush against a wall, long side along it
            side = int(self.rng.integers(0, 4))
            if (side < 2) == (h > w):
                h, w = w, h
            if ar1 - ar0 < h or ac1 - ac0 < w:
                return None
            r = int(self.rng.integers(ar0, ar1 - h + 1))
            c = int(self.rng.integers(ac0, ac1 - w + 1))
            r = (ar0, ar1 - h, r, r)[side]
            c = (c, c, ac0, ac1 - w)[side]
        else:
            r = int(self.rng.integers(ar0, ar1 - h + 1))
            c = int(self.rng.integers(ac0, ac1 - w + 1))
        return (r, r + h, c, c + w)

    def add_furniture(self, area: str, kind: str, rect: tuple[int, int, int, int], g: int) -> None:
        self.fill(*rect)
        self.furniture.append((area, kind, g, rect))

    def new_group(self) -> int:
        self._group += 1
        return self._group

    def furnish_lobby(self) -> None:
        area = self.areas["lobby"]
        gap = math.ceil(self.p.furniture_gap / self.res - 1e-6)
        keep = self.keep_clear(area, 1.5)
        budget = max(0, int(self.p.lobby_furniture))
        placed = 0
        rng = self.rng

        def try_item(
            kind: str, size_m: tuple[float, float], p_wall: float, tries: int = 60
        ) -> bool:
            h, w = self.cells(size_m[0]), self.cells(size_m[1])
            if rng.random() < 0.5:
                h, w = w, h
            for _ in range(tries):
                rect = self.random_rect(area, h, w, p_wall)
                g = self._group + 1
                if rect is not None and self.fits("lobby", rect, keep, gap, g):
                    self.add_furniture("lobby", kind, rect, self.new_group())
                    return True
            return False

        if budget > 0 and try_item("reception_desk", (0.7, rng.uniform(2.4, 3.4)), 0.2):
            placed += 1
        # a block of parallel waiting benches with aisles >= furniture_gap
        rows = int(min(rng.integers(2, 5), budget - placed))
        if rows >= 2:
            length = self.cells(rng.uniform(2.0, 3.6))
            depth = self.cells(0.5)
            aisle = gap + self.cells(rng.uniform(0.0, 0.4))
            along_x = rng.random() < 0.5
            extent = rows * depth + (rows - 1) * aisle
            h, w = (extent, length) if along_x else (length, extent)
            for _ in range(60):
                box = self.random_rect(area, h, w, 0.0)
                if box is None:
                    break
                rects = []
                for k in range(rows):
                    o = k * (depth + aisle)
                    if along_x:
                        rects.append((box[0] + o, box[0] + o + depth, box[2], box[3]))
                    else:
                        rects.append((box[0], box[1], box[2] + o, box[2] + o + depth))
                g = self._group + 1
                if all(self.fits("lobby", r, keep, gap, g + i) for i, r in enumerate(rects)):
                    for r in rects:
                        self.add_furniture("lobby", "bench", r, self.new_group())
                    placed += rows
                    break
        kinds = ("bench", "table", "plant", "table", "bench", "plant")
        for _ in range(3 * budget):
            if placed >= budget:
                break
            kind = kinds[int(rng.integers(0, len(kinds)))]
            if kind == "bench":
                ok = try_item("bench", (0.5, rng.uniform(1.8, 3.2)), 0.6, 20)
            elif kind == "table":
                ok = try_item("table", (rng.uniform(0.7, 1.2), rng.uniform(0.7, 1.4)), 0.1, 20)
            else:
                ok = try_item("plant", (0.4, 0.4), 0.8, 20)
            placed += int(ok)

    def furnish_station(self) -> tuple[float, float]:
        """An L-shaped counter in the nurses' hub; returns the desired place (row, col)."""
        area = self.areas["nurses_station"]
        ar0, ar1, ac0, ac1 = area
        gap = math.ceil(self.p.furniture_gap / self.res - 1e-6)
        keep = self.keep_clear(area, 1.5)
        rng = self.rng
        for _ in range(100):
            bar_len = self.cells(rng.uniform(2.5, 3.5))
            thick = self.cells(0.7)
            ret = self.cells(rng.uniform(1.2, 1.6))
            h, w = ret, bar_len
            slack_r = (ar1 - ar0) - h - 2 * gap
            if slack_r < 0:
                ret = max(thick, (ar1 - ar0) - 2 * gap)
                h, slack_r = ret, (ar1 - ar0) - ret - 2 * gap
                if slack_r < 0:
                    return ((ar0 + ar1) / 2, (ac0 + ac1) / 2)
            r = ar0 + gap + int(rng.integers(0, slack_r + 1))
            mid = (ac0 + ac1) // 2
            c = mid - w // 2 + int(rng.integers(-self.cells(1.5), self.cells(1.5) + 1))
            up = rng.random() < 0.5  # return goes up from a bar at the bottom of the box
            left = rng.random() < 0.5
            bar = (r, r + thick, c, c + w) if up else (r + h - thick, r + h, c, c + w)
            rc = (c, c + thick) if left else (c + w - thick, c + w)
            arm = (r + thick, r + h, *rc) if up else (r, r + h - thick, *rc)
            g = self._group + 1
            if self.fits("nurses_station", bar, keep, gap, g) and self.fits(
                "nurses_station", arm, keep, gap, g
            ):
                g = self.new_group()
                self.add_furniture("nurses_station", "counter", bar, g)
                self.add_furniture("nurses_station", "counter", arm, g)
                front = bar[0] - self.cells(0.9) if up else bar[1] + self.cells(0.9)
                return (front, (bar[2] + bar[3]) / 2)
        return ((ar0 + ar1) / 2, (ac0 + ac1) / 2)

    # --- places --------------------------------------------------------------------------

    def clearance(self) -> np.ndarray:
        """Free-space clearance (m) at cell centres, like the map's signed distance."""
        edt = ndimage.distance_transform_edt(np.pad(~self.occ, 1, constant_values=False))
        return (edt[1:-1, 1:-1] - 0.5) * self.res

    def place(
        self,
        name: str,
        region: tuple[int, int, int, int],
        target: tuple[float, float],
        mask: np.ndarray | None = None,
        clearances: Sequence[float] = (0.6,),
    ) -> None:
        """Name the free cell of ``region`` nearest ``target`` with enough clearance."""
        assert self._edt is not None
        r0, r1, c0, c1 = region
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, self.H), min(c1, self.W)
        clear = self._edt[r0:r1, c0:c1]
        yy, xx = self._centres(r0, r1, c0, c1)
        d2 = (yy - target[0]) ** 2 + (xx - target[1]) ** 2
        for need in (*clearances, self.p.place_clearance + self.res):
            ok = clear >= need
            if mask is not None:
                ok &= mask
            if ok.any():
                i, j = np.unravel_index(np.argmin(np.where(ok, d2, np.inf)), ok.shape)
                self.places[name] = (r0 + i + 0.5, c0 + j + 0.5)
                return
        raise RuntimeError(f"hospital seed {self.seed}: no free spot for place {name!r}")

    # --- carts and sections ------------------------------------------------------------------

    def park_carts(self) -> None:
        p, rng = self.p, self.rng
        straight = [c for c in self.corridors if isinstance(c, _Corridor) and c.carts]
        if not straight:
            return
        placed: list[tuple[float, float]] = []
        for _ in range(max(0, int(p.carts))):
            for _attempt in range(40):
                cor = straight[int(rng.integers(0, len(straight)))]
                a0, a1 = cor.cross
                s0, s1 = cor.along
                width = a1 - a0
                depth = min(self.cells(0.6), width - math.ceil(p.cart_passage / self.res - 1e-6))
                if depth < self.cells(0.3):
                    continue
                length = self.cells(rng.uniform(0.8, 1.2))
                m = self.cells(1.5)
                if s1 - s0 - 2 * m <= length:
                    continue
                s = int(rng.integers(s0 + m, s1 - m - length + 1))
                low = rng.random() < 0.5
                q0, q1 = (a0, a0 + depth) if low else (a1 - depth, a1)
                wall = a0 - 1 if low else a1
                pad = self.cells(0.5)
                if cor.axis == "v":  # corridor runs along rows; cross axis = cols
                    rect = (s, s + length, q0, q1)
                    wall_cells = self.occ[s - pad : s + length + pad, wall]
                    body = self.occ[s - pad : s + length + pad, a0:a1]
                    centre = (s + length / 2, (q0 + q1) / 2)
                else:
                    rect = (q0, q1, s, s + length)
                    wall_cells = self.occ[wall, s - pad : s + length + pad]
                    body = self.occ[a0:a1, s - pad : s + length + pad]
                    centre = ((q0 + q1) / 2, s + length / 2)
                if not wall_cells.all() or body.any():
                    continue
                near = [*placed, *[v for k, v in self.places.items() if k.startswith("corridor")]]
                if any(math.dist(centre, q) < self.cells(2.0) for q in near):
                    continue
                self.add_furniture(cor.name, "cart", rect, self.new_group())
                placed.append(centre)
                s_mid = s + length / 2
                e = 2
                if cor.axis == "v":
                    seg = ((s_mid, a0 - e), (s_mid, a1 + e))
                else:
                    seg = ((a0 - e, s_mid), (a1 + e, s_mid))
                self.cart_sections.append((cor.name, seg[0], seg[1], width - depth))
                break

    def record_sections(self, per_corridor: int = 3) -> None:
        """Scan lines across straight corridors where both walls are solid, and across arcs."""
        e = 2
        for cor in self.corridors:
            if isinstance(cor, _Arc):
                for frac in (0.25, 0.75):
                    th = cor.theta[0] + frac * (cor.theta[1] - cor.theta[0])
                    u = (math.sin(math.radians(th)), math.cos(math.radians(th)))
                    w = cor.width(th)
                    cy, cx = cor.center
                    ra, rb = cor.R - w / 2 - e, cor.R + w / 2 + e
                    seg = ((cy + ra * u[0], cx + ra * u[1]), (cy + rb * u[0], cx + rb * u[1]))
                    self.sections.append((cor.name, seg[0], seg[1], w))
                continue
            a0, a1 = cor.cross
            s0, s1 = cor.along
            if s1 <= s0:
                continue
            if cor.axis == "v":
                body = self.occ[s0:s1, a0:a1].any(axis=1)
                walls = self.occ[s0:s1, a0 - 1] & self.occ[s0:s1, a1]
            else:
                body = self.occ[a0:a1, s0:s1].any(axis=0)
                walls = self.occ[a0 - 1, s0:s1] & self.occ[a1, s0:s1]
            valid = np.flatnonzero(walls & ~body)
            if valid.size == 0:
                continue
            picks = self.rng.choice(valid, size=min(per_corridor, valid.size), replace=False)
            for k in np.sort(picks):
                s = s0 + int(k) + 0.5
                if cor.axis == "v":
                    seg = ((s, a0 - e), (s, a1 + e))
                else:
                    seg = ((a0 - e, s), (a1 + e, s))
                self.sections.append((cor.name, seg[0], seg[1], a1 - a0))

    # --- the plan ------------------------------------------------------------------------

    def build(self) -> HospitalLayout:
        """The plan, phase by phase; the order fixes the RNG stream (same seed -> same map)."""
        f = self.draw_frame()
        self.lay_out_corridors(f)
        arcs = self.carve_corners(f)
        core = self.lay_out_core(f)
        self.fill_wards(f, core)
        self.add_utility_rooms(core.mids, *core.cols)
        self.add_offices(f)
        day_rooms = [self.add_day_room(arc) for arc in arcs]
        self.furnish_lobby()
        station_target = self.furnish_station()
        self.name_places(station_target)
        self.park_carts()
        self.record_sections()
        return self.finish(f.mirror_x, f.mirror_y, arcs, day_rooms)

    def draw_frame(self) -> _Frame:
        """Seeded choices (mirroring, depths, widths, corners) and the skeleton's coordinates."""
        p, rng, t, W, H = self.p, self.rng, self.t, self.W, self.H
        mirror_x = bool(rng.random() < 0.5)
        mirror_y = bool(rng.random() < 0.5)
        dL, dR, dT = (self.draw(p.room_depth) for _ in range(3))
        wL, wR, wT = (self.draw(p.corridor_width) for _ in range(3))
        Ly = self.draw(p.lobby_depth)
        corner_kind = int(rng.integers(0, 3))  # 0: a curved, 1: b curved, 2: both curved
        curved_a, curved_b = corner_kind in (0, 2), corner_kind in (1, 2)
        RA, RB = self.draw(p.curve_radius), self.draw(p.curve_radius)
        left_offices = bool(rng.random() < 0.5)
        dmin = math.ceil(p.room_depth[0] / self.res - 1e-6)
        dmax = max(dmin, math.floor(p.room_depth[1] / self.res + 1e-6))

        xL0 = t + dL + t
        xL1 = xL0 + wL
        xR1 = W - t - dR - t
        xR0 = xR1 - wR
        xC0, xC1 = xL1 + t, xR0 - t
        if xC1 - xC0 < 2 * dmin + t:
            raise ValueError(
                f"hospital: width_m={p.width_m} is too narrow for two ward corridors and four "
                "rows of rooms; increase width_m or reduce room_depth / corridor_width"
            )
        y_lobby0, y_lobby1 = t, t + Ly
        yW0 = y_lobby1 + t
        yT1 = H - t - dT - t
        yT0 = yT1 - wT
        ycT = (yT0 + yT1) / 2
        xcL, xcR = (xL0 + xL1) / 2, (xR0 + xR1) / 2
        RA = max(RA, math.ceil(max(wL, wT) / 2) + self.cells(0.5))
        RB = max(RB, math.ceil(max(wR, wT) / 2) + self.cells(0.5))
        cA = (ycT - RA, xcL + RA)
        cB = (ycT - RB, xcR - RB)
        if min(cA[0], cB[0]) - yW0 < self.cells(12.0):
            raise ValueError(f"hospital: length_m={p.length_m} is too short for the wards")
        return _Frame(
            mirror_x=mirror_x,
            mirror_y=mirror_y,
            curved_a=curved_a,
            curved_b=curved_b,
            left_offices=left_offices,
            wL=wL,
            wR=wR,
            wT=wT,
            dmin=dmin,
            dmax=dmax,
            RA=RA,
            RB=RB,
            xL0=xL0,
            xL1=xL1,
            xR0=xR0,
            xR1=xR1,
            xC0=xC0,
            xC1=xC1,
            y_lobby0=y_lobby0,
            y_lobby1=y_lobby1,
            yW0=yW0,
            yT0=yT0,
            yT1=yT1,
            cA=cA,
            cB=cB,
        )

    def lay_out_corridors(self, f: _Frame) -> None:
        """Carve the lobby, the two ward corridors and the end corridor (up to the corners)."""
        t = self.t
        lx0 = f.xL0 if f.left_offices else t
        self.areas["lobby"] = (f.y_lobby0, f.y_lobby1, lx0, f.xR1)
        self.carve(*self.areas["lobby"])
        a_end = math.ceil(f.cA[0]) if f.curved_a else f.yT1
        b_end = math.ceil(f.cB[0]) if f.curved_b else f.yT1
        self.carve(f.y_lobby1, a_end, f.xL0, f.xL1)
        self.carve(f.y_lobby1, b_end, f.xR0, f.xR1)
        top0 = math.floor(f.cA[1]) if f.curved_a else f.xL0
        top1 = math.ceil(f.cB[1]) if f.curved_b else f.xR1
        self.carve(f.yT0, f.yT1, top0, top1)
        a_straight_end = math.floor(f.cA[0]) if f.curved_a else f.yT0
        b_straight_end = math.floor(f.cB[0]) if f.curved_b else f.yT0
        end_along = (
            math.ceil(f.cA[1]) if f.curved_a else f.xL1,
            math.floor(f.cB[1]) if f.curved_b else f.xR0,
        )
        self.corridors += [
            _Corridor("ward_corridor_a", "v", (f.xL0, f.xL1), (f.yW0, a_straight_end), True),
            _Corridor("ward_corridor_b", "v", (f.xR0, f.xR1), (f.yW0, b_straight_end), True),
            _Corridor("end_corridor", "h", (f.yT0, f.yT1), end_along, True),
        ]

    def carve_corners(self, f: _Frame) -> list[_Arc]:
        """The rounded corners between the ward corridors and the end corridor."""
        arcs = []
        if f.curved_a:
            arcs.append(_Arc("curve_a", f.cA, f.RA, (90.0, 180.0), f.wT, f.wL, 135.0))
        if f.curved_b:
            arcs.append(_Arc("curve_b", f.cB, f.RB, (0.0, 90.0), f.wR, f.wT, 45.0))
        for arc in arcs:
            self.carve_arc(arc)
        self.corridors += arcs
        return arcs

    def lay_out_core(self, f: _Frame) -> _Core:
        """The central block: ward strips split by cross corridors and the nurses' hub."""
        rng, t = self.rng, self.t
        dc_hi = max(f.dmin, min(f.dmax, (f.xC1 - f.xC0 - t) // 2))
        dc_lo = max(f.dmin, dc_hi - self.cells(1.0))
        dcL = int(rng.integers(dc_lo, dc_hi + 1))
        dcR = int(rng.integers(dc_lo, dc_hi + 1))
        yCa = math.floor(f.cA[0]) - t - 1 if f.curved_a else f.yT0 - t
        yCb = math.floor(f.cB[0]) - t - 1 if f.curved_b else f.yT0 - t
        yCtop = min(yCa, yCb)
        passages, rem = self.draw_passages(yCtop - f.yW0)
        blocks = self.split_blocks(rem, len(passages) + 1)
        strips: list[_Strip] = []
        mids: list[tuple[int, int, bool]] = []  # rows of each block's middle strip, closed top?
        y = f.yW0
        ward_letters = iter("defghijklmnop")
        cross_id = 0
        for k, blen in enumerate(blocks):
            last = k == len(blocks) - 1
            top_a = yCa if last else y + int(blen)
            top_b = yCb if last else y + int(blen)
            ward = f"ward_{next(ward_letters)}"
            strips.append(_Strip(ward, y, top_a, f.xC0, f.xC0 + dcL, "left", (y, top_a)))
            strips.append(_Strip(ward, y, top_b, f.xC1 - dcR, f.xC1, "right", (y, top_b)))
            mids.append((y, yCtop if last else y + int(blen), last))
            y += int(blen) + t
            if last:
                break
            kind, pw = passages[k]
            self.carve(y, y + pw, f.xL1, f.xR0)
            if kind == "hub":
                self.areas["nurses_station"] = (y, y + pw, f.xL1, f.xR0)
            else:
                cross_id += 1
                name = f"cross_corridor_{cross_id}"
                self.corridors.append(_Corridor(name, "h", (y, y + pw), (f.xC0, f.xC1), False))
            y += pw + t
        return _Core(tuple(strips), tuple(mids), (f.xC0 + dcL + t, f.xC1 - dcR - t))

    def draw_passages(self, length: int) -> tuple[list[tuple[str, int]], int]:
        """Cross corridors and the hub (kind, width in cells) along ``length`` rows of the core,
        dropping cross corridors that leave too little for the wards; also the rows left."""
        p, rng, t = self.p, self.rng, self.t
        wmin = math.ceil(p.room_width[0] / self.res - 1e-6)
        n_cross = int(rng.integers(p.cross_corridors[0], p.cross_corridors[1] + 1))
        passages = [("cross", self.draw(p.corridor_width)) for _ in range(max(0, n_cross))]
        hub_at = int(rng.integers(0, len(passages) + 1))
        passages.insert(hub_at, ("hub", self.draw(p.nurses_station_length)))

        def remaining() -> int:
            return length - sum(w for _, w in passages) - 2 * t * len(passages)

        while remaining() < (len(passages) + 1) * wmin and len(passages) > 1:
            passages.pop(next(i for i, (k, _) in enumerate(passages) if k == "cross"))
        if remaining() < (len(passages) + 1) * wmin:
            raise ValueError(f"hospital: length_m={p.length_m} is too short for the wards")
        return passages, remaining()

    def split_blocks(self, rem: int, nb: int) -> np.ndarray:
        """Split ``rem`` rows into ``nb`` ward blocks (cells) that rooms can fill exactly."""
        p, t = self.p, self.t
        wmin = math.ceil(p.room_width[0] / self.res - 1e-6)
        wmax = math.floor(p.room_width[1] / self.res + 1e-6)

        def feasible(length: int) -> bool:
            n = (length + t) // (wmin + t)
            return n >= 1 and length <= n * wmax + (n - 1) * t

        for _ in range(50):
            weights = self.rng.uniform(0.5, 1.5, nb)
            blocks = np.floor(rem * weights / weights.sum()).astype(int)
            blocks[-1] += rem - blocks.sum()
            if (blocks >= wmin).all() and all(feasible(int(b)) for b in blocks):
                break
        return blocks

    def fill_wards(self, f: _Frame, core: _Core) -> None:
        """Patient rooms: wards a / b on the outer walls, their corner rooms, end ward c, core."""
        t, W, H, beds = self.t, self.W, self.H, self.p.patient_beds
        a_rooms_end = math.floor(f.cA[0]) if f.curved_a else f.yT0 - t
        b_rooms_end = math.floor(f.cB[0]) if f.curved_b else f.yT0 - t
        outer = [
            _Strip("ward_a", f.yW0, a_rooms_end, t, f.xL0 - t, "right", (f.yW0, a_rooms_end)),
            _Strip("ward_b", f.yW0, b_rooms_end, f.xR1 + t, W - t, "left", (f.yW0, b_rooms_end)),
        ]
        top_c0 = math.ceil(f.cA[1]) if f.curved_a else f.xL0
        top_c1 = math.floor(f.cB[1]) if f.curved_b else f.xR1
        end_strip = _Strip("ward_c", f.yT1 + t, H - t, top_c0, top_c1, "bottom", (top_c0, top_c1))
        for strip in outer:
            self.fill_strip(strip, bed=beds)
        corner_span = (f.yT0, f.yT1)
        if not f.curved_a:
            n = sum(r.ward == "ward_a" for r in self.rooms) + 1
            rect = (f.yT0, H - t, t, f.xL0 - t)
            self.add_room(f"ward_a_room_{n}", "patient", "ward_a", rect, "right", corner_span, beds)
        if not f.curved_b:
            n = sum(r.ward == "ward_b" for r in self.rooms) + 1
            rect = (f.yT0, H - t, f.xR1 + t, W - t)
            self.add_room(f"ward_b_room_{n}", "patient", "ward_b", rect, "left", corner_span, beds)
        self.fill_strip(end_strip, bed=beds)
        for strip in core.strips:
            self.fill_strip(strip, bed=beds)

    def add_offices(self, f: _Frame) -> None:
        """Named offices beside the lobby: on side b, and on side a unless the lobby fills it."""
        t, W, y0, y1 = self.t, self.W, f.y_lobby0, f.y_lobby1
        names = [str(n) for n in self.rng.permutation(_OFFICE_NAMES)]
        self.fill_strip(_Strip("", y0, y1, f.xR1 + t, W - t, "left", (y0, y1)), names[:4], False)
        if f.left_offices:
            self.fill_strip(_Strip("", y0, y1, t, f.xL0 - t, "right", (y0, y1)), names[4:], False)

    def name_places(self, station_target: tuple[float, float]) -> None:
        """A place in every room, the lobby, the nurses' station and every corridor."""
        self._edt = self.clearance()
        for room in self.rooms:
            self.place(room.name, room.box, room.target, room.mask, (0.8, 0.6))
        lr = self.areas["lobby"]
        self.place("lobby", lr, ((lr[0] + lr[1]) / 2, (lr[2] + lr[3]) / 2), None, (1.0, 0.8, 0.6))
        self.place("nurses_station", self.areas["nurses_station"], station_target, None, (0.7,))
        for k, cor in enumerate(self.corridors):
            if isinstance(cor, _Arc):
                th = math.radians(sum(cor.theta) / 2 + float(self.rng.uniform(-15, 15)))
                cy, cx = cor.center
                target = (cy + cor.R * math.sin(th), cx + cor.R * math.cos(th))
                r, c = int(target[0]), int(target[1])
                region = (r - 20, r + 21, c - 20, c + 21)
            else:
                a0, a1 = cor.cross
                s0, s1 = cor.along
                s = s0 + (s1 - s0) * float(self.rng.uniform(0.25, 0.75))
                if cor.axis == "v":
                    region, target = (s0, s1, a0, a1), (s, (a0 + a1) / 2)
                else:
                    region, target = (a0, a1, s0, s1), ((a0 + a1) / 2, s)
            self.place(f"corridor_{k}", region, target, None, (0.7,))

    def add_utility_rooms(self, mids: Sequence[tuple[int, int, bool]], m0: int, m1: int) -> None:
        """Small store rooms in the core between back-to-back wards, opening onto a passage."""
        t, umin = self.t, self.cells(1.5)
        umax = 2 * math.floor(self.p.room_width[1] / self.res + 1e-6)
        if m1 - m0 < umin:
            return
        n = 0
        for b0, b1, closed_top in mids:
            length = b1 - b0
            if length < umin:
                continue
            if not closed_top and length >= 2 * umin + t:
                l1 = min(umax, int(self.rng.integers(umin, length - t - umin + 1)))
                l2 = min(umax, length - t - l1)
                parts = [((b0, b0 + l1), "bottom"), ((b1 - l2, b1), "top")]
            else:  # one way in: a longer store room
                parts = [((b0, b0 + min(umax, length)), "bottom")]
            for (r0, r1), side in parts:
                rect = (r0, r1, m0, m1)
                if self.add_room(f"utility_{n + 1}", "utility", None, rect, side, (m0, m1), False):
                    n += 1

    def add_day_room(self, arc: _Arc) -> str:
        """The room behind a rounded corner: bounded by the outer walls and the curved wall."""
        p, t, W, H = self.p, self.t, self.W, self.H
        tag = arc.name[-1]
        cy, cx = arc.center
        if tag == "a":
            box = (math.floor(cy) + t, H - t, t, math.ceil(cx) - t)
        else:
            box = (math.floor(cy) + t, H - t, math.floor(cx) + t, W - t)
        (r0, r1, c0, c1), rad, theta = self.arc_polar(arc.center, box)
        width = arc.width(np.clip(theta, *arc.theta))  # both corners span 90 degrees
        region = rad >= arc.R + width / 2 + t
        self.occ[r0:r1, c0:c1] &= ~region
        # a door through the curved wall on the diagonal ray
        lo = math.ceil(p.door_width[0] / self.res - 1e-6) + 1
        hi = max(lo, math.floor(p.door_width[1] / self.res + 1e-6) - 1)
        dw = int(self.rng.integers(lo, hi + 1))
        ang = math.radians(arc.outer)
        u = (math.sin(ang), math.cos(ang))
        tang = (u[1], -u[0])
        w = arc.width(arc.outer)
        r_in, r_out = arc.R + w / 2, arc.R + w / 2 + t
        big = int(r_out) + 6
        dbox = (int(cy - big), int(cy + big) + 2, int(cx - big), int(cx + big) + 2)
        (q0, q1, p0, p1), _, _ = self.arc_polar(arc.center, dbox)
        yy, xx = self._centres(q0, q1, p0, p1)
        dy, dx = yy - cy, xx - cx
        s = dy * u[0] + dx * u[1]
        q = dy * tang[0] + dx * tang[1]
        rm = (r_in + r_out) / 2
        # a short straight wall (door frame) along the tangent, then the opening through it
        frame = (np.abs(s - rm) <= t / 2 + 0.5) & (np.abs(q) <= dw / 2 + self.cells(0.4))
        slot = (s >= r_in - 3) & (s <= r_out + 3) & (np.abs(q) <= dw / 2)
        self.occ[q0:q1, p0:p1] |= frame
        self.occ[q0:q1, p0:p1] &= ~slot
        center = (cy + rm * u[0], cx + rm * u[1])
        name = f"day_room_{tag}"
        mask = ~self.occ[r0:r1, c0:c1] & region
        ys, xs = np.nonzero(mask)
        target = (r0 + ys.mean() + 0.5, c0 + xs.mean() + 0.5)
        cut = _Cut(name, "day_room", None, None, center, tang, dw, target, (r0, r1, c0, c1), region)
        self.rooms.append(cut)
        return name

    # --- output --------------------------------------------------------------------------

    def finish(
        self, mx: bool, my: bool, arcs: Sequence[_Arc], day_rooms: Sequence[str]
    ) -> HospitalLayout:
        """Drop cut-off slivers, mirror, pad the margin, convert to metres and check the plan."""
        p, res, W, H = self.p, self.res, self.W, self.H

        def pt(y: float, x: float) -> Point:
            x = W - x if mx else x
            y = H - y if my else y
            return (float(x * res), float(y * res))

        def rect(r0: float, r1: float, c0: float, c1: float) -> Rect:
            xa, ya = pt(r0, c0)
            xb, yb = pt(r1, c1)
            return (min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb))

        def vec(dy: float, dx: float) -> Point:
            return (float(-dx if mx else dx), float(-dy if my else dy))

        # free pockets cut off from every place (rasterisation slivers) become solid
        labels, _ = ndimage.label(~self.occ)
        keep = np.unique([labels[int(r), int(c)] for r, c in self.places.values()])
        self.occ |= ~np.isin(labels, keep[keep > 0])
        grid = self.occ
        if my:
            grid = grid[::-1]
        if mx:
            grid = grid[:, ::-1]
        mc = max(0, self.cells(p.margin_m))
        grid = np.pad(grid, mc, constant_values=True) if mc else np.ascontiguousarray(grid)
        origin = (-mc * res, -mc * res)

        places = {name: pt(*rc) for name, rc in self.places.items()}
        rooms = []
        for r in self.rooms:
            door = Door(r.name, pt(*r.door_center), vec(*r.door_along), r.door_width * res)
            box = rect(*r.rect) if r.rect is not None else None
            rooms.append(Room(r.name, r.kind, r.ward, box, door))
        sections = tuple(Section(n, pt(*a), pt(*b), w * res) for n, a, b, w in self.sections)
        carts = tuple(Section(n, pt(*a), pt(*b), w * res) for n, a, b, w in self.cart_sections)
        furniture = tuple(Furniture(a, k, g, rect(*rc)) for a, k, g, rc in self.furniture)
        layout = HospitalLayout(
            occupied=grid,
            resolution=res,
            origin=origin,
            name=f"hospital_seed{self.seed}",
            seed=self.seed,
            params=p,
            places=places,
            rooms=tuple(rooms),
            corridor_sections=sections,
            cart_sections=carts,
            areas={k: rect(*v) for k, v in self.areas.items()},
            furniture=furniture,
            building=(0.0, 0.0, W * res, H * res),
            info={
                "mirror_x": mx,
                "mirror_y": my,
                "curved_corners": [a.name for a in arcs],
                "day_rooms": list(day_rooms),
            },
        )
        check_layout(layout)
        return layout


def check_layout(layout: HospitalLayout) -> None:
    """Raise ``RuntimeError`` unless all places are clear of walls and mutually reachable."""
    p, res = layout.params, layout.resolution
    occ = layout.occupied
    edt = ndimage.distance_transform_edt(np.pad(~occ, 1, constant_values=False))[1:-1, 1:-1]
    clear = (edt - 0.5) * res
    cells = {
        name: (
            math.floor((y - layout.origin[1]) / res),
            math.floor((x - layout.origin[0]) / res),
        )
        for name, (x, y) in layout.places.items()
    }
    for name, (i, j) in cells.items():
        if not (0 <= i < occ.shape[0] and 0 <= j < occ.shape[1]) or clear[i, j] < p.place_clearance:
            raise RuntimeError(f"{layout.name}: place {name!r} is closer than clearance to a wall")
    labels, _ = ndimage.label(clear > p.robot_radius)
    ids = {name: int(labels[i, j]) for name, (i, j) in cells.items()}
    if len(set(ids.values())) != 1:
        first = next(iter(ids.values()))
        cut = sorted(n for n, v in ids.items() if v != first)
        raise RuntimeError(f"{layout.name}: places not reachable from the others: {cut[:8]}")
