"""The reference: the user's own path on the plate (a CSV of points or an SVG drawing),
time-parametrised once at construction, with its contact frame.

Notation (SI units), as in ``lissajous_reference``: ``W`` the world, ``P`` the plate
(its x-y plane the surface, z the normal), ``C`` the contact frame on the path (origin
``p_WC``, x = the path's tangent, z = the plate normal, y = z x x).

The path, in P:

  * **CSV**: rows ``x, y`` (the file's units; a header line and ``#`` comments are
    allowed); consecutive points are joined by cubic Hermite arcs whose tangent at an
    inner point is the bisector of the two chords (a densely sampled smooth curve stays
    smooth), or by straight lines at corners.
  * **SVG**: every shape (paths with lines, arcs and Bezier curves, rectangles, circles,
    ellipses, polylines, polygons) of the document, or of the element whose id is
    ``element``, in document order, with its transforms applied (svgelements). The
    coordinates are the SVG's user units (those of the root ``viewBox``, as an editor
    writes them: millimetres for an Inkscape document in mm); the SVG's y axis points
    down, so y is flipped: seen from above the plate (from +z_P) the drawing reads as
    drawn. Text must be converted to paths first (Inkscape: Path > Object to Path).

Then ``p_P = R_z(rotation) (scale p_file - c) + offset``, with ``c`` the centre of the
bounding box when ``center`` is set, else 0. Subpaths (strokes) are joined by straight
lines on the plate, in file order; a closed path goes back to its first point.

The time law (``PathTimeLaw``), computed once:

  * The path is sampled every ``resolution`` metres at most (ten samples over a ramp
    from rest to ``speed`` when it is shorter, down to ``resolution / 100``), with exact
    points and unit tangents; arc lengths by Gauss-Legendre
    quadrature. Between samples the path is the cubic Hermite arc through the two
    samples and their tangents, so p_PC(s) and its tangent are continuous.
  * A *corner* is a join where the tangent turns by more than ``corner_angle``: the tool
    stops there (v = 0), so v_WC stays continuous. A smaller turn is rounded over one
    sample spacing and slowed down like any bend.
  * The speed v(s) is the largest within ``speed`` with ``|dv/dt| <= max_acceleration``
    (along the path) and ``v^2 kappa <= max_acceleration`` (across it, kappa the
    curvature): it ramps up from rest at the start, down to rest at the end and at every
    corner, and slows in bends to the speed the bend allows (forward and backward
    passes over the samples; v^2 is linear in s between samples, i.e. the acceleration
    along the path is constant there, and s(t) is exact).

In W, for a plate that may move: ``p_WC = p_WP + R_WP p_PC``, ``R_WC = R_WP R_PC`` and
``v_WC = v_WP + w_WP x (R_WP p_PC) + R_WP v_PC``. Before t = 0 the reference stands at
the first point; after the last lap (``duration``) at the last one.
"""

import bisect
import copy
import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import svgelements
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import BasicVector, Context

from redres.systems.checks import (
    check_finite,
    check_positive,
    check_range,
    check_vector,
)
from redres.systems.plate_motion import ZERO_3, PlateFollower, write_contact_reference
from redres.systems.task_state import REFERENCE_SIZE, ContactReference

__all__ = [
    "PathParameters",
    "PathReference",
    "PathTimeLaw",
    "path_point",
    "read_path_file",
    "resolve_path_file",
]

# At most this many samples in a traversal (all laps): beyond, raise the resolution.
MAX_SAMPLES = 2_000_000


@dataclass
class PathParameters:
    """The user's path on the plate's x-y plane and how fast it is traced."""

    # A CSV (x, y per row) or SVG file; a bare name not found as given is looked up in
    # the shipped redres.models paths/ folder.
    file: str = ""
    scale: float = 1.0  # [m per file unit] (an SVG in mm: 0.001)
    speed: float = 0.01  # [m/s] tool speed along the path (cruise)
    max_acceleration: float = 0.05  # [m/s^2] along the path, and across it in bends
    closed: bool = False  # back to the first point at the end (a straight line if needed)
    # SVG only: the id of the element (a path, a shape or a group/layer) to trace; empty:
    # every shape of the document.
    element: str = ""
    # [m] (x, y) in P of the file's origin (of the bounding box's centre with center).
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0])
    rotation: float = 0.0  # [rad] about z_P, applied before the offset
    center: bool = False  # centre the path's bounding box on the offset
    laps: int = 1  # times round a closed path (without stopping where it closes smoothly)
    # [rad] a join turning by more than this is a corner: the tool stops there.
    corner_angle: float = 0.35
    resolution: float = 0.0005  # [m] the longest distance between two samples

    def validate(self, prefix: str = "path") -> None:
        """Raises ValueError naming the first field out of range (the file is read by
        ``PathTimeLaw``)."""
        if not isinstance(self.file, str) or not self.file:
            raise ValueError(f"{prefix}.file is empty: give a CSV or SVG file")
        check_positive(self.scale, f"{prefix}.scale")
        check_positive(self.speed, f"{prefix}.speed")
        check_positive(self.max_acceleration, f"{prefix}.max_acceleration")
        check_vector(self.offset, 2, f"{prefix}.offset")
        check_finite(self.rotation, f"{prefix}.rotation")
        if isinstance(self.laps, bool) or not isinstance(self.laps, int) or self.laps < 1:
            raise ValueError(f"{prefix}.laps = {self.laps!r}: must be an integer >= 1")
        if self.laps > 1 and not self.closed:
            raise ValueError(
                f"{prefix}.laps = {self.laps}: an open path is traced once "
                f"(set {prefix}.closed: true for several laps)"
            )
        check_range(self.corner_angle, f"{prefix}.corner_angle", 0.0, math.pi, low_open=True)
        check_positive(self.resolution, f"{prefix}.resolution")
        suffix = Path(self.file).suffix.lower()
        if suffix not in (".csv", ".svg"):
            raise ValueError(f"{prefix}.file = {self.file!r}: must be a .csv or .svg file")
        if self.element and suffix != ".svg":
            raise ValueError(f"{prefix}.element = {self.element!r}: only an SVG file has elements")


def resolve_path_file(file: str) -> Path:
    """``file`` as given if it exists, else the file of that name shipped in
    ``redres.models``'s ``paths/`` folder (if there is one), else ``file`` as given."""
    path = Path(file).expanduser()
    if path.exists() or path.is_absolute():
        return path
    from importlib import resources

    shipped = resources.files("redres.models").joinpath("paths", file)
    return Path(str(shipped)) if shipped.is_file() else path


# ------------------------------------------------------------------ the file
# A stroke is a list of segments; a segment is a function u (n,) in [0, 1] -> (n, 2).


def _line(p0: np.ndarray, p1: np.ndarray):
    d = p1 - p0
    return lambda u: p0 + np.outer(u, d)


def _hermite(p0: np.ndarray, p1: np.ndarray, m0: np.ndarray, m1: np.ndarray):
    def f(u):
        u = np.asarray(u, float)[:, None]
        u2, u3 = u * u, u * u * u
        return (
            (2 * u3 - 3 * u2 + 1) * p0
            + (u3 - 2 * u2 + u) * m0
            + (-2 * u3 + 3 * u2) * p1
            + (u3 - u2) * m1
        )

    return f


def _svg_segment(seg):
    """The segment's points as numpy (svgelements' own vectorised ``npoint``)."""
    return lambda u: np.asarray(seg.npoint(np.asarray(u, float)), float).reshape(-1, 2)


def _read_svg(path: Path, element: str, name: str) -> list[list]:
    try:
        svg = svgelements.SVG.parse(str(path))
    except Exception as e:  # svgelements raises ElementTree's ParseError, OSError, ...
        raise ValueError(f"{name} = '{path}': not a readable SVG file ({e})") from None
    if element:
        root = svg.get_element_by_id(element)
        if root is None:
            raise ValueError(f"{name}: the SVG {path} has no element with id '{element}'")
        nodes = [root] + (list(root.select()) if isinstance(root, svgelements.Group) else [])
    else:
        nodes = list(svg.elements())
    # Back to the root viewBox's user units: undo the viewport's transform.
    viewport = svgelements.Matrix(svg.viewbox_transform) if svg.viewbox else None
    inverse = ~viewport if viewport is not None else None
    strokes: list[list] = []
    for node in nodes:
        if not isinstance(node, svgelements.Shape):
            continue
        shape = node * inverse if inverse is not None else node
        for seg in shape.segments(transformed=True):
            if isinstance(seg, svgelements.Move):
                strokes.append([])
                continue
            if seg.start is None or seg.end is None:
                continue
            if not strokes:
                strokes.append([])
            strokes[-1].append(_svg_segment(seg))
    strokes = [s for s in strokes if s]
    if not strokes:
        where = f"element '{element}' of " if element else ""
        raise ValueError(
            f"{name} = '{path}': the {where}SVG has no path or shape to trace "
            "(text must be converted to paths)"
        )
    return strokes


def _read_csv(path: Path, name: str) -> np.ndarray:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{name} = '{path}': cannot read it ({e})") from None
    rows = []
    for number, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        try:
            values = [float(v) for v in row[:2]]
        except ValueError:
            if rows:  # only the first row may be a header
                raise ValueError(
                    f"{name} = '{path}': line {number} is not two numbers x, y: {row}"
                ) from None
            continue
        if len(values) < 2:
            raise ValueError(f"{name} = '{path}': line {number} has one column, x and y needed")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{name} = '{path}': line {number} has a value that is not finite")
        rows.append(values)
    return np.asarray(rows, float).reshape(-1, 2)


def _csv_strokes(points: np.ndarray, closed: bool, corner_angle: float) -> list[list]:
    """The CSV points as one stroke of Hermite arcs (straight lines at corners)."""
    n = len(points)
    chords = np.diff(points, axis=0)
    if closed and np.linalg.norm(points[-1] - points[0]) > 0:
        chords = np.vstack([chords, points[0] - points[-1]])
    lengths = np.linalg.norm(chords, axis=1)
    dirs = chords / lengths[:, None]
    m = len(chords)
    tangent_in = dirs.copy()  # the tangent at the end of chord k
    tangent_out = dirs.copy()  # the tangent at the start of chord k
    for k in range(m):
        nxt = k + 1
        if nxt == m:
            if not closed:
                continue
            nxt = 0
        a, b = dirs[k], dirs[nxt]
        if _turn(a, b) <= corner_angle:
            bis = a + b
            bis /= np.linalg.norm(bis)
            tangent_in[k] = bis
            tangent_out[nxt] = bis
    pts = np.vstack([points, points[:1]]) if m == n else points
    return [
        [
            _hermite(pts[k], pts[k + 1], lengths[k] * tangent_out[k], lengths[k] * tangent_in[k])
            for k in range(m)
        ]
    ]


def read_path_file(params: PathParameters, prefix: str = "path") -> list[list]:
    """The file's strokes in file units (SVG y not yet flipped), each a list of segment
    functions ``u -> (n, 2)``. Raises ValueError naming ``{prefix}.file``."""
    name = f"{prefix}.file"
    path = resolve_path_file(params.file)
    if not path.is_file():
        raise ValueError(f"{name} = '{params.file}': file not found")
    if path.suffix.lower() == ".svg":
        return _read_svg(path, params.element, name)
    points = _read_csv(path, name)
    if len(points):
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 0])
        points = points[keep]
    if len(points) < 2:
        raise ValueError(
            f"{name} = '{path}': {len(points)} distinct point(s), at least 2 are needed"
        )
    # Corners are decided on the plate; a uniform scale and a rotation keep the angles.
    return _csv_strokes(points, params.closed, params.corner_angle)


def _turn(a: np.ndarray, b: np.ndarray) -> float:
    """The angle [rad] in [0, pi] between two unit vectors."""
    return abs(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))


# ------------------------------------------------------------- sampling
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)
_H = 1e-6  # step in u of the central differences of a segment's points


def _derivative(f, u: np.ndarray) -> np.ndarray:
    return (f(u + _H) - f(u - _H)) / (2 * _H)


def _lengths(f, u: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Arc lengths (in P) between consecutive parameters ``u`` (Gauss-Legendre, 5 nodes)."""
    a, b = u[:-1], u[1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X[None, :]
    d = _derivative(f, nodes.ravel()) @ transform.T
    speed = np.linalg.norm(d, axis=1).reshape(nodes.shape)
    return half * (speed @ _GL_W)


def _sample_segment(f, transform: np.ndarray, ds: float):
    """Points (n+1, 2), unit tangents (n+1, 2) (in P, before the offset) and interval
    lengths (n,) [m] of a segment, sampled every ``ds`` of arc length at most (n >= 2).
    None for a segment of zero length."""
    u = np.linspace(0.0, 1.0, 65)
    lengths = _lengths(f, u, transform)
    total = float(lengths.sum())
    if not total > 1e-12:  # [m]
        return None
    n = max(2, math.ceil(total / ds))
    if n > 64 or lengths.max() > 2 * lengths.min():
        # Equal arc-length spacing from the fine table, then exact lengths again.
        fine = np.linspace(0.0, 1.0, max(65, 4 * n + 1))
        cumulative = np.concatenate([[0.0], np.cumsum(_lengths(f, fine, transform))])
        u = np.interp(np.linspace(0.0, cumulative[-1], n + 1), cumulative, fine)
    else:
        u = np.linspace(0.0, 1.0, n + 1)
    u[0], u[-1] = 0.0, 1.0
    points = f(u) @ transform.T
    d = _derivative(f, u) @ transform.T
    norms = np.linalg.norm(d, axis=1)
    chords = np.diff(points, axis=0)
    for i in np.flatnonzero(norms <= 1e-9 * total):
        # A vanishing derivative (a Bezier with a control point on its end): the chord.
        c = chords[min(i, len(chords) - 1)]
        d[i], norms[i] = c, np.linalg.norm(c)
    return points, d / norms[:, None], _lengths(f, u, transform)


@dataclass
class _Samples:
    s: np.ndarray  # (N,) [m] arc length from the start
    p: np.ndarray  # (N, 2) [m] in P
    t: np.ndarray  # (N, 2) unit tangents in P
    corner: np.ndarray  # (N,) bool: the tool stops here (a corner, or an end)


class PathTimeLaw:
    """The path on the plate and its time law, computed once (module docstring).

    ``length`` [m] of one lap, ``duration`` [s] of the traversal (all laps), ``corners``
    the number of corners the tool stops at (the two ends not counted), ``start_P`` /
    ``end_P`` (2,) [m], ``points_P`` (N, 2) [m] the samples in P, and ``evaluate(t)`` ->
    ``(p_PC, v_PC, x_C)`` in P.
    """

    def __init__(self, params: PathParameters, prefix: str = "path") -> None:
        params.validate(prefix)
        self._params = copy.deepcopy(params)
        strokes = read_path_file(params, prefix)
        svg = Path(params.file).suffix.lower() == ".svg"
        c, s_ = math.cos(params.rotation), math.sin(params.rotation)
        flip = np.diag([1.0, -1.0]) if svg else np.eye(2)
        transform = params.scale * np.array([[c, -s_], [s_, c]]) @ flip
        ramp = params.speed**2 / (2 * params.max_acceleration)  # [m] from rest to speed
        # Ten samples over the shortest ramp, down to a hundredth of the resolution.
        ds = min(params.resolution, max(ramp / 10, params.resolution / 100))
        pieces = self._sample(strokes, transform, ds, params, prefix)
        lap = self._join(pieces, params.corner_angle, params.closed)
        origin = np.asarray(params.offset, float)
        if params.center:
            lo, hi = lap.p.min(axis=0), lap.p.max(axis=0)
            origin = origin - 0.5 * (lo + hi)
        lap.p = lap.p + origin
        self.length = float(lap.s[-1])
        samples = self._repeat(lap, params.laps, params.corner_angle)
        if len(samples.s) > MAX_SAMPLES:
            raise ValueError(
                f"{prefix}: {len(samples.s)} samples (more than {MAX_SAMPLES}): "
                f"raise {prefix}.resolution or {prefix}.max_acceleration"
            )
        self._profile(samples, params.speed, params.max_acceleration)
        self.corners = int(np.count_nonzero(np.diff(samples.s) == 0.0))
        self.points_P = samples.p
        self.start_P = samples.p[0].copy()
        self.end_P = samples.p[-1].copy()

    @property
    def params(self) -> PathParameters:
        """A copy of the parameters the law was built from."""
        return copy.deepcopy(self._params)

    # ------------------------------------------------------------ building
    @staticmethod
    def _sample(strokes, transform, ds, params, prefix) -> list[list]:
        """Each stroke's segments sampled, joined by straight lines between strokes (and
        back to the start when closed). Returns the list of sampled segments."""
        sampled = []
        for stroke in strokes:
            for f in stroke:
                r = _sample_segment(f, transform, ds)
                if r is not None:
                    sampled.append(r)
        if not sampled:
            raise ValueError(
                f"{prefix}.file = '{params.file}': the path has no length "
                "(fewer than 2 distinct points)"
            )
        out = [sampled[0]]
        eye = np.eye(2)
        for r in sampled[1:]:
            gap = r[0][0] - out[-1][0][-1]
            if np.linalg.norm(gap) > 1e-9:  # [m]
                travel = _sample_segment(_line(out[-1][0][-1], r[0][0]), eye, ds)
                if travel is not None:
                    out.append(travel)
            out.append(r)
        if params.closed:
            if np.linalg.norm(out[-1][0][-1] - out[0][0][0]) > 1e-9:  # [m]
                back = _sample_segment(_line(out[-1][0][-1], out[0][0][0]), eye, ds)
                if back is not None:
                    out.append(back)
        return out

    @staticmethod
    def _join(pieces, corner_angle: float, closed: bool) -> _Samples:
        """One lap's samples: a join turning by more than corner_angle kept as two samples
        at one arc length (a corner), a gentler one merged with the bisector tangent."""
        ps, ts, ls, corners = [], [], [], []
        for k, (p, t, lengths) in enumerate(pieces):
            if k == 0:
                ps.append(p), ts.append(t), ls.append(lengths)
                corners.append(np.zeros(len(p), bool))
                corners[-1][0] = True
                continue
            a, b = ts[-1][-1], t[0]
            if _turn(a, b) > corner_angle:
                corners[-1][-1] = True
                ps.append(p), ts.append(t), ls.append(np.concatenate([[0.0], lengths]))
                corners.append(np.zeros(len(p), bool))
                corners[-1][0] = True
            else:
                bis = (a + b) / np.linalg.norm(a + b)
                ts[-1] = ts[-1].copy()
                ts[-1][-1] = bis
                ps.append(p[1:]), ts.append(t[1:]), ls.append(lengths)
                corners.append(np.zeros(len(p) - 1, bool))
        p, t = np.vstack(ps), np.vstack(ts)
        corner = np.concatenate(corners)
        corner[-1] = True
        s = np.concatenate([[0.0], np.cumsum(np.concatenate(ls))])
        return _Samples(s, p, t, corner)

    @staticmethod
    def _repeat(lap: _Samples, laps: int, corner_angle: float) -> _Samples:
        if laps == 1:
            return lap
        smooth = _turn(lap.t[-1], lap.t[0]) <= corner_angle
        t_lap = lap.t.copy()
        inner = lap.corner.copy()
        if smooth:
            bis = lap.t[-1] + lap.t[0]
            bis /= np.linalg.norm(bis)
            t_lap[0] = t_lap[-1] = bis
            inner[0] = inner[-1] = False
        ps, ts, ss, cs = [], [], [], []
        for k in range(laps):
            first = 1 if (smooth and k > 0) else 0
            ps.append(lap.p[first:]), ts.append(t_lap[first:])
            ss.append(lap.s[first:] + k * lap.s[-1]), cs.append(inner[first:])
        t = np.vstack(ts)
        t[0], t[-1] = lap.t[0], lap.t[-1]
        corner = np.concatenate(cs)
        corner[0] = corner[-1] = True
        return _Samples(np.concatenate(ss), np.vstack(ps), t, corner)

    def _profile(self, sm: _Samples, speed: float, a_max: float) -> None:
        s, p, t = sm.s, sm.p, sm.t
        ds = np.diff(s)
        # The curvature of each Hermite interval, at 5 points; a sample's limit is the
        # larger of its two intervals'.
        kappa = np.zeros(len(ds))
        live = ds > 0
        for u in (0.0, 0.25, 0.5, 0.75, 1.0):
            d1, d2 = _hermite_derivatives(p[:-1], p[1:], t[:-1], t[1:], ds, u)
            cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
            norm = np.linalg.norm(d1, axis=1)
            k = np.where(live, cross / np.maximum(norm, 1e-300) ** 3, 0.0)
            kappa = np.maximum(kappa, k)
        k_sample = np.zeros(len(s))
        k_sample[:-1] = kappa
        k_sample[1:] = np.maximum(k_sample[1:], kappa)
        with np.errstate(divide="ignore"):
            v_lim = np.minimum(speed, np.sqrt(a_max / np.maximum(k_sample, 1e-300)))
        v_lim[sm.corner] = 0.0
        v = v_lim.tolist()
        dsl = ds.tolist()
        for i in range(len(dsl)):  # forward: accelerate at most a_max
            cap = math.sqrt(v[i] * v[i] + 2 * a_max * dsl[i])
            if v[i + 1] > cap:
                v[i + 1] = cap
        for i in range(len(dsl) - 1, -1, -1):  # backward: brake at most a_max
            cap = math.sqrt(v[i + 1] * v[i + 1] + 2 * a_max * dsl[i])
            if v[i] > cap:
                v[i] = cap
        v = np.asarray(v)
        vsum = v[:-1] + v[1:]
        dt = np.where(ds > 0, 2 * ds / np.where(vsum > 0, vsum, 1.0), 0.0)
        if np.any((ds > 0) & (vsum <= 0)):
            raise ValueError("path: the speed vanishes along an interval (a degenerate path)")
        times = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration = float(times[-1])
        self.s, self.v, self.times = s, v, times
        self._acc = np.where(dt > 0, (v[1:] - v[:-1]) / np.where(dt > 0, dt, 1.0), 0.0)
        # Scalars as lists: evaluate() runs every tick.
        self._t_list = times.tolist()
        self._rows = [
            (
                float(ds[i]),
                float(v[i]),
                float(self._acc[i]),
                *p[i].tolist(),
                *p[i + 1].tolist(),
                *t[i].tolist(),
                *t[i + 1].tolist(),
            )
            for i in range(len(ds))
        ]
        self._end = (*p[-1].tolist(), *t[-1].tolist())
        self._start = (*p[0].tolist(), *t[0].tolist())
        self.tangents_P = t

    # --------------------------------------------------------------- queries
    def speed_at(self, t: float) -> float:
        """v [m/s] along the path at time t [s]."""
        return self._locate(t)[2]

    def _locate(self, t: float):
        """(row index, distance along the row [m], speed [m/s]); index -1: before the
        start, len: after the end."""
        if t <= 0.0:
            return -1, 0.0, 0.0
        if t >= self.duration:
            return len(self._rows), 0.0, 0.0
        i = bisect.bisect_right(self._t_list, t) - 1
        i = min(max(i, 0), len(self._rows) - 1)
        tau = t - self._t_list[i]
        _, v0, acc = self._rows[i][:3]
        return i, v0 * tau + 0.5 * acc * tau * tau, max(v0 + acc * tau, 0.0)

    def evaluate(self, t: float) -> tuple[float, float, float, float, float, float]:
        """``(x, y)`` of p_PC [m], ``(vx, vy)`` of v_PC [m/s] and ``(tx, ty)`` of x_C, in P,
        at time t [s]."""
        i, d, sdot = self._locate(t)
        if i < 0:
            x, y, tx, ty = self._start
            return x, y, 0.0, 0.0, tx, ty
        if i >= len(self._rows):
            x, y, tx, ty = self._end
            return x, y, 0.0, 0.0, tx, ty
        L, _, _, x0, y0, x1, y1, ax, ay, bx, by = self._rows[i]
        u = min(max(d / L, 0.0), 1.0)
        u2, u3 = u * u, u * u * u
        h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
        g00, g10, g01, g11 = 6 * u2 - 6 * u, 3 * u2 - 4 * u + 1, -6 * u2 + 6 * u, 3 * u2 - 2 * u
        x = h00 * x0 + h01 * x1 + L * (h10 * ax + h11 * bx)
        y = h00 * y0 + h01 * y1 + L * (h10 * ay + h11 * by)
        # dp/ds = (dp/du) / L
        dx = (g00 * x0 + g01 * x1) / L + g10 * ax + g11 * bx
        dy = (g00 * y0 + g01 * y1) / L + g10 * ay + g11 * by
        n = math.hypot(dx, dy)
        return x, y, dx * sdot, dy * sdot, dx / n, dy / n

    def check_within(self, half_x: float, half_y: float, name: str = "path", why: str = "") -> None:
        """Raises ValueError naming the first sample outside ``|x| <= half_x``, ``|y| <=
        half_y`` [m] in P (``why``: where the bounds come from, for the message)."""
        excess = np.maximum(
            np.abs(self.points_P[:, 0]) - half_x, np.abs(self.points_P[:, 1]) - half_y
        )
        if np.any(excess > 0):
            i = int(np.argmax(excess))  # the farthest out
            x, y = self.points_P[i]
            raise ValueError(
                f"{name}: the point ({x:.4f}, {y:.4f}) m in plate coordinates, "
                f"{self.s[i]:.4f} m along the path, is outside the plate "
                f"(|x| <= {half_x:g}, |y| <= {half_y:g} m{': ' + why if why else ''})"
            )


def _hermite_derivatives(p0, p1, t0, t1, L, u):
    """d/ds and d^2/ds^2 of the Hermite arcs (rows) at parameter u (arc length ~ L u)."""
    g00, g10, g01, g11 = (
        6 * u * u - 6 * u,
        3 * u * u - 4 * u + 1,
        -6 * u * u + 6 * u,
        3 * u * u - 2 * u,
    )
    k00, k10, k01, k11 = 12 * u - 6, 6 * u - 4, -12 * u + 6, 6 * u - 2
    Lc = np.where(L > 0, L, 1.0)[:, None]
    d1 = (g00 * p0 + g01 * p1) / Lc + g10 * t0 + g11 * t1
    d2 = ((k00 * p0 + k01 * p1) / Lc + k10 * t0 + k11 * t1) / Lc
    return d1, d2


# ------------------------------------------------------------------ in W
_ZERO = ZERO_3  # the plate at rest (PlateFollower)


def _path_vector(
    law: PathTimeLaw,
    t: float,
    R_WP: np.ndarray,
    p_WP: np.ndarray,
    w_WP: np.ndarray,
    v_WP: np.ndarray,
    out: np.ndarray,
) -> None:
    """Writes ``[p_WC, v_WC, x_C, y_C, z_C]`` into ``out`` (15,) (as the Lissajous
    reference does, for the path's point, velocity and tangent in P)."""
    x, y, vx, vy, tx, ty = law.evaluate(t)
    write_contact_reference(R_WP, p_WP, w_WP, v_WP, (x, y), (vx, vy), (tx, ty), out)


def path_point(
    t: float,
    law: PathTimeLaw,
    X_WP: RigidTransform,
    V_WP: SpatialVelocity | None = None,
) -> ContactReference:
    """The reference (``p_WC`` [m], ``v_WC`` [m/s], ``R_WC``) at time ``t`` [s] on a plate
    at ``X_WP`` moving with ``V_WP`` (None: at rest)."""
    out = np.empty(REFERENCE_SIZE)
    w, v = (_ZERO, _ZERO) if V_WP is None else (V_WP.rotational(), V_WP.translational())
    _path_vector(law, t, X_WP.rotation().matrix(), np.asarray(X_WP.translation()), w, v, out)
    return ContactReference.from_vector(out)


class PathReference(PlateFollower):
    """The user's path as the contact reference, a Drake system (no state).

    .. pydrake_system::

        name: PathReference
        input_ports:
        - X_WP (optional)
        - V_WP (optional)
        output_ports:
        - reference

    The same ports as ``LissajousReference``: ``X_WP`` (RigidTransform) and ``V_WP``
    (SpatialVelocity, in W) of the plate, left unconnected: the plate stands still at the
    ``X_WP`` given here; ``reference`` (15): ``p_WC`` [m], ``v_WC`` [m/s] (the total
    derivative) and the columns x_C, y_C, z_C of ``R_WC``, all in W. The time law is
    computed here (``PathTimeLaw``: the file is read, the speed profile solved); the
    parameters are copied.

    Raises:
      ValueError: a parameter out of range or a file that cannot be traced (the message
        names the field).
    """

    def __init__(
        self,
        params: PathParameters,
        X_WP: RigidTransform,
        prefix: str = "path",
        law: PathTimeLaw | None = None,
    ) -> None:
        """``law``: the time law already computed for ``params`` (not computed again; it
        must have been built from equal parameters)."""
        super().__init__(X_WP)
        if law is None:
            law = PathTimeLaw(params, prefix)
        elif law.params != params:
            raise ValueError(f"{prefix}: the time law given was built from other parameters")
        self._law = law
        self.DeclareVectorOutputPort("reference", REFERENCE_SIZE, self._calc_reference)

    @property
    def params(self) -> PathParameters:
        """A copy of the parameters."""
        return self._law.params

    @property
    def law(self) -> PathTimeLaw:
        """The path and its time law (``length``, ``duration``, ``corners``, ...)."""
        return self._law

    def _calc_reference(self, context: Context, output: BasicVector) -> None:
        R_WP, p_WP, w_WP, v_WP = self._plate(context)
        _path_vector(
            self._law, context.get_time(), R_WP, p_WP, w_WP, v_WP, output.get_mutable_value()
        )
