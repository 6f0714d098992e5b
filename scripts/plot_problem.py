#!/usr/bin/python3
"""Plot one ATRS problem (corridors, front-end path, map, optional trajectory) to a PNG.

Two panels: a top view (x-y) and a side view (z against the horizontal distance along the
front-end knot path, i.e. the vertical "curtain" through the knots unrolled flat).

  * map: occupied voxel centres (binary PLY) as a column-count image (light = free);
    the side view shows voxels within one voxel of the knot path horizontally;
  * corridors: top view = slice of each H-polytope at the mean z of its two knots;
    side view = the polytope's section by the vertical curtain through its knot pair;
  * front-end knots (dashed), trajectory coloured by segment density 1/(piece arc length).

Formats: docs/FORMATS.md (atrs-problems/1, atrs-trajectory/1). Needs numpy and matplotlib
(Debian: python3-numpy, python3-matplotlib; run with /usr/bin/python3 if another python3
comes first on PATH).

Usage:
  scripts/plot_problem.py --problems data/examples/chains.json --out runs/p0.png
  scripts/plot_problem.py --problems set.json --index 3 --map map.ply \\
      --trajectory runs/traj.json --out runs/p3.png --title "forest, 40 m" --margin 5 --dpi 200
"""
import argparse
import json
import sys

try:
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon
except ImportError as e:  # pragma: no cover
    print(f"plot_problem.py: error: {e} (need python3-numpy and python3-matplotlib; try /usr/bin/python3)",
          file=sys.stderr)
    sys.exit(2)

PROG = "plot_problem.py"
TOL = 1e-7
COLOURS = ("tab:blue", "tab:orange")


def fail(msg):
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    sys.exit(2)


def load_json(path, fmt):
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        fail(f"{path}: cannot read ({e.strerror})")
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        fail(f"{path}: invalid JSON ({e})")
    if not isinstance(data, dict) or data.get("format") != fmt:
        fail(f"{path}: not an {fmt} file (format field is {data.get('format')!r})"
             if isinstance(data, dict) else f"{path}: top level must be an object")
    return data


def arr(value, shape_tail, what):
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.ndim != len(shape_tail) + 1 or any(t and a.shape[k + 1] != t for k, t in enumerate(shape_tail)) \
            or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected finite numbers of shape (n, {', '.join(map(str, shape_tail))})")
    return a


def load_problem(path, index):
    probs = load_json(path, "atrs-problems/1").get("problems")
    if not isinstance(probs, list) or not probs:
        fail(f"{path}: 'problems' must be a non-empty list")
    if not -len(probs) <= index < len(probs):
        fail(f"{path}: --index {index} out of range (set has {len(probs)} problems)")
    p, where = probs[index], f"{path}: problems[{index}]"
    try:
        knots = arr(p["knots"], (3,), "knots")
        corridors = [arr(s["corridor"], (4,), f"segments[{i}].corridor") for i, s in enumerate(p["segments"])]
        start = arr([p["start"]["p"]], (3,), "start.p")[0]
        goal = arr([p["goal"]["p"]], (3,), "goal.p")[0]
        if len(knots) != len(corridors) + 1 or not corridors:
            raise ValueError(f"{len(knots)} knots for {len(corridors)} segments (need N >= 1, N+1 knots)")
    except (KeyError, TypeError, ValueError, IndexError) as e:
        fail(f"{where}: {e if not isinstance(e, KeyError) else f'missing field {e}'}")
    meta = p.get("meta") if isinstance(p.get("meta"), dict) else {}
    return knots, corridors, start, goal, meta


def load_trajectory(path):
    segs = load_json(path, "atrs-trajectory/1").get("segments")
    pieces = []
    try:
        for i, s in enumerate(segs):
            T, c = float(s["duration"]), arr(s["coeffs"], (0,), f"segments[{i}].coeffs")
            if not (np.isfinite(T) and T > 0) or c.shape[0] != 3:
                raise ValueError(f"segments[{i}]: need duration > 0 and 3 coefficient rows")
            pieces.append((T, c))
    except (KeyError, TypeError, ValueError) as e:
        fail(f"{path}: {e if not isinstance(e, KeyError) else f'missing field {e}'}")
    if not pieces:
        fail(f"{path}: trajectory has no segments")
    return pieces


PLY_TYPES = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "uchar": "u1", "uint8": "u1",
             "char": "i1", "int8": "i1", "ushort": "u2", "uint16": "u2", "short": "i2", "int16": "i2",
             "uint": "u4", "uint32": "u4", "int": "i4", "int32": "i4"}


def load_ply(path):
    """Occupied voxel centres (n, 3) from a binary little-endian PLY vertex list."""
    try:
        with open(path, "rb") as f:
            if f.readline().strip() != b"ply":
                fail(f"{path}: not a PLY file")
            n, props, element = None, [], None
            while True:
                line = f.readline()
                if not line:
                    fail(f"{path}: PLY header has no end_header")
                w = line.decode("ascii", "replace").split()
                if not w or w[0] in ("comment", "obj_info"):
                    continue
                if w[0] == "end_header":
                    break
                if w[0] == "format" and w[1:2] != ["binary_little_endian"]:
                    fail(f"{path}: unsupported PLY format {' '.join(w[1:])!r} (need binary_little_endian)")
                if w[0] == "element":
                    if n is None and w[1] != "vertex" and int(w[2]) > 0:
                        fail(f"{path}: PLY element {w[1]!r} precedes the vertex element (unsupported)")
                    element = w[1]
                    if element == "vertex":
                        n = int(w[2])
                elif w[0] == "property" and element == "vertex":
                    if w[1] == "list" or w[1] not in PLY_TYPES:
                        fail(f"{path}: unsupported vertex property {' '.join(w[1:])!r}")
                    props.append((w[2], "<" + PLY_TYPES[w[1]]))
            raw = f.read()
    except OSError as e:
        fail(f"{path}: cannot read ({e.strerror})")
    except (ValueError, IndexError):
        fail(f"{path}: malformed PLY header")
    names = [p[0] for p in props]
    if n is None or not {"x", "y", "z"} <= set(names):
        fail(f"{path}: PLY has no vertex element with x, y, z properties")
    dt = np.dtype(props)
    if len(raw) < n * dt.itemsize:
        fail(f"{path}: truncated PLY ({len(raw)} bytes of data for {n} vertices of {dt.itemsize} bytes)")
    v = np.frombuffer(raw, dtype=dt, count=n)
    return np.stack([v["x"], v["y"], v["z"]], axis=1).astype(float)


def slice_polygon(rows, z, box):
    """Vertices (m, 2), ordered, of {(x, y): rows·(x, y, z) <= b} clipped to box, or None."""
    a, b = rows[:, :2], rows[:, 3] - rows[:, 2] * z
    n = np.linalg.norm(a, axis=1)
    flat = n < 1e-12
    if np.any(b[flat] < -TOL):
        return None
    xmin, xmax, ymin, ymax = box
    a = np.vstack([a[~flat] / n[~flat, None], [[1, 0], [-1, 0], [0, 1], [0, -1]]])
    b = np.concatenate([b[~flat] / n[~flat], [xmax, -xmin, ymax, -ymin]])
    i, j = np.triu_indices(len(b), 1)
    det = a[i, 0] * a[j, 1] - a[i, 1] * a[j, 0]
    ok = np.abs(det) > 1e-10
    i, j, det = i[ok], j[ok], det[ok]
    pts = np.stack([(b[i] * a[j, 1] - b[j] * a[i, 1]) / det, (a[i, 0] * b[j] - a[j, 0] * b[i]) / det], axis=1)
    pts = pts[np.all(pts @ a.T - b <= TOL * np.maximum(1.0, np.abs(b)), axis=1)]
    if len(pts) < 3:
        return None
    pts = np.unique(np.round(pts, 9), axis=0)
    c = pts.mean(axis=0)
    pts = pts[np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))]
    return pts if len(pts) >= 3 else None


def z_interval(rows, xy):
    """Allowed z range [lo, hi] of the polytope on each vertical line through xy (m, 2)."""
    c = rows[:, 3][None, :] - xy @ rows[:, :2].T
    az = rows[:, 2][None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = c / az
    hi = np.min(np.where(az > 1e-12, r, np.inf), axis=1)
    lo = np.max(np.where(az < -1e-12, r, -np.inf), axis=1)
    empty = np.any((np.abs(az) <= 1e-12) & (c < -TOL), axis=1)
    return np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)


def project_on_path(pts_xy, knots_xy, cum):
    """(arc-length coordinate, horizontal distance) of points projected onto the knot polyline."""
    best_d, best_s = np.full(len(pts_xy), np.inf), np.zeros(len(pts_xy))
    for k in range(len(knots_xy) - 1):
        p0, d = knots_xy[k], knots_xy[k + 1] - knots_xy[k]
        u = np.clip((pts_xy - p0) @ d / max(d @ d, 1e-12), 0.0, 1.0)
        dist = np.linalg.norm(pts_xy - (p0 + u[:, None] * d), axis=1)
        better = dist < best_d
        best_d[better], best_s[better] = dist[better], cum[k] + u[better] * np.sqrt(d @ d)
    return best_s, best_d


def main():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    ap.add_argument("--problems", required=True, metavar="FILE.json", help="atrs-problems/1 problem set")
    ap.add_argument("--index", type=int, default=0, help="problem index in the set (default 0)")
    ap.add_argument("--map", metavar="FILE.ply", help="occupied voxel centres (binary little-endian PLY)")
    ap.add_argument("--trajectory", metavar="TRAJ.json", help="atrs-trajectory/1 solution to overlay")
    ap.add_argument("--out", required=True, metavar="FILE.png", help="output PNG")
    ap.add_argument("--title", help="figure title (default: built from the problem's meta)")
    ap.add_argument("--margin", type=float, default=8.0, help="metres shown around the path (default 8)")
    ap.add_argument("--dpi", type=int, default=150, help="output resolution (default 150)")
    args = ap.parse_args()
    if not (np.isfinite(args.margin) and args.margin >= 0) or args.dpi <= 0:
        ap.error("--margin must be >= 0 and --dpi > 0")

    knots, corridors, start, goal, meta = load_problem(args.problems, args.index)
    mmeta = meta.get("map") if isinstance(meta.get("map"), dict) else {}
    pieces = load_trajectory(args.trajectory) if args.trajectory else []
    cloud = load_ply(args.map) if args.map else None
    res = mmeta.get("resolution")
    res = float(res) if isinstance(res, (int, float)) and res > 0 else 0.25

    # trajectory samples and per-piece density (1 / arc length)
    traj, dens, bounds = [], [], []
    for T, c in pieces:
        t = np.linspace(0.0, T, 50)
        p = np.stack([np.polynomial.polynomial.polyval(t, row) for row in c], axis=1)
        fine = np.stack([np.polynomial.polynomial.polyval(np.linspace(0, T, 400), row) for row in c], axis=1)
        traj.append(p)
        dens.append(1.0 / max(np.sum(np.linalg.norm(np.diff(fine, axis=0), axis=1)), 1e-9))
        bounds.append(p[0])
    if pieces:
        bounds.append(traj[-1][-1])
    allpts = np.vstack([knots, start, goal] + traj)
    lo, hi = allpts.min(axis=0) - args.margin, allpts.max(axis=0) + args.margin
    box = (lo[0], hi[0], lo[1], hi[1])

    # side-view geometry: horizontal arc length along the knot path
    kxy = knots[:, :2]
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(kxy, axis=0), axis=1))])
    zlo, zhi = allpts[:, 2].min() - args.margin / 2, allpts[:, 2].max() + args.margin / 2
    if cloud is not None:
        cloud = cloud[(cloud[:, 0] >= lo[0]) & (cloud[:, 0] <= hi[0]) & (cloud[:, 1] >= lo[1]) & (cloud[:, 1] <= hi[1])]
        if len(cloud):
            zlo, zhi = max(zlo, cloud[:, 2].min() - res), min(zhi, cloud[:, 2].max() + res)
            zlo, zhi = min(zlo, allpts[:, 2].min() - 0.5), max(zhi, allpts[:, 2].max() + 0.5)

    wx, wy = hi[0] - lo[0], hi[1] - lo[1]
    fig = plt.figure(figsize=(10, float(np.clip(8.5 * wy / wx, 3.5, 11)) + 3.2), layout="constrained")
    top, side = fig.subplots(2, 1, gridspec_kw={"height_ratios": [float(np.clip(8.5 * wy / wx, 3.5, 11)), 3.0]})

    if cloud is not None and len(cloud):
        nx, ny = max(1, int(np.ceil(wx / res))), max(1, int(np.ceil(wy / res)))
        h, _, _ = np.histogram2d(cloud[:, 0], cloud[:, 1], bins=[nx, ny],
                                 range=[[lo[0], lo[0] + nx * res], [lo[1], lo[1] + ny * res]])
        top.imshow(h.T, origin="lower", cmap="Greys", vmin=0, vmax=max(h.max(), 1), interpolation="nearest",
                   extent=(lo[0], lo[0] + nx * res, lo[1], lo[1] + ny * res), alpha=0.8, zorder=0)
        s, d = project_on_path(cloud[:, :2], kxy, cum)
        band = cloud[d <= res]
        if len(band):
            ns, nz = max(1, int(np.ceil(cum[-1] / res)) + 1), max(1, int(np.ceil((zhi - zlo) / res)))
            hs, _, _ = np.histogram2d(s[d <= res], band[:, 2], bins=[ns, nz],
                                      range=[[0, ns * res], [zlo, zlo + nz * res]])
            side.imshow((hs.T > 0) * 0.55, origin="lower", cmap="Greys", vmin=0, vmax=1, aspect="auto",
                        interpolation="nearest", extent=(0, ns * res, zlo, zlo + nz * res), alpha=0.8, zorder=0)

    for i, rows in enumerate(corridors):
        col = matplotlib.colors.to_rgb(COLOURS[i % 2])
        zc = 0.5 * (knots[i, 2] + knots[i + 1, 2])
        poly = slice_polygon(rows, zc, box)
        if poly is None:
            print(f"{PROG}: warning: segment {i}: corridor slice at z = {zc:.3f} m is empty", file=sys.stderr)
        else:
            top.add_patch(Polygon(poly, closed=True, facecolor=col + (0.15,), edgecolor=col + (0.7,), lw=0.8, zorder=1))
        u = np.linspace(0.0, 1.0, 80)
        zl, zh = z_interval(rows, kxy[i] + u[:, None] * (kxy[i + 1] - kxy[i]))
        zl, zh = np.clip(zl, zlo, zhi), np.clip(zh, zlo, zhi)
        ok = np.isfinite(zl) & (zh >= zl)
        sv = cum[i] + u * (cum[i + 1] - cum[i])
        side.fill_between(sv, zl, zh, where=ok, facecolor=col + (0.15,), edgecolor=col + (0.7,), lw=0.8, zorder=1)

    ks = dict(color="black", ls="--", lw=1.0, marker="o", ms=3, zorder=3, label="front-end knots")
    top.plot(knots[:, 0], knots[:, 1], **ks)
    side.plot(cum, knots[:, 2], **ks)

    if pieces:
        norm = matplotlib.colors.Normalize(min(dens) * 0.999, max(dens) * 1.001)
        segs_top, segs_side, vals = [], [], []
        for p, dv in zip(traj, dens):
            sp, _ = project_on_path(p[:, :2], kxy, cum)
            segs_top.append(np.stack([p[:-1, :2], p[1:, :2]], axis=1))
            ps = np.stack([sp, p[:, 2]], axis=1)
            segs_side.append(np.stack([ps[:-1], ps[1:]], axis=1))
            vals.append(np.full(len(p) - 1, dv))
        vals = np.concatenate(vals)
        for ax, segs in ((top, segs_top), (side, segs_side)):
            lc = LineCollection(np.concatenate(segs), cmap="plasma", norm=norm, lw=2.2, zorder=4,
                                capstyle="round", joinstyle="round")
            lc.set_array(vals)
            ax.add_collection(lc)
        bp = np.array(bounds)
        bs, _ = project_on_path(bp[:, :2], kxy, cum)
        kw = dict(s=12, c="white", edgecolors="black", linewidths=0.7, zorder=5, label="trajectory knots")
        top.scatter(bp[:, 0], bp[:, 1], **kw)
        side.scatter(bs, bp[:, 2], **kw)
        fig.colorbar(lc, ax=[top, side], shrink=0.6, pad=0.01, label="segment density (1/m)")

    ss, _ = project_on_path(np.array([start[:2], goal[:2]]), kxy, cum)
    for ax, xs, ys in ((top, [start[0], goal[0]], [start[1], goal[1]]), (side, ss, [start[2], goal[2]])):
        ax.scatter(xs[:1], ys[:1], s=70, c="limegreen", edgecolors="black", marker="o", zorder=6, label="start")
        ax.scatter(xs[1:], ys[1:], s=110, c="red", edgecolors="black", marker="*", zorder=6, label="goal")

    top.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x (m)", ylabel="y (m)", aspect="equal")
    top.set_title("top view (corridors sliced at the mean z of their knots)", fontsize=9)
    side.set(xlim=(-min(args.margin, 1.0), cum[-1] + min(args.margin, 1.0)), ylim=(zlo, zhi),
             xlabel="horizontal distance along front-end path (m)", ylabel="z (m)")
    side.set_title("side view (vertical section along the front-end path"
                   + (f"; map voxels within {res:g} m of it)" if cloud is not None else ")"), fontsize=9)
    handles, labels = top.get_legend_handles_labels()
    if pieces:
        handles.insert(1, Line2D([], [], color=plt.get_cmap("plasma")(0.5), lw=2.2))
        labels.insert(1, "trajectory (colour: density)")
    handles += [Patch(facecolor=matplotlib.colors.to_rgb(c) + (0.15,), edgecolor=c) for c in COLOURS]
    labels += ["corridors (alternating)", ""]
    top.legend(handles[:-1], labels[:-1], loc="upper right", fontsize=7, framealpha=0.85)

    if args.title is not None:
        title = args.title
    else:
        parts = [str(mmeta.get("kind", "problem"))]
        if "density" in mmeta:
            parts.append(f"density {float(mmeta['density']):.3g}")
        if "length_class" in meta or "length_m" in meta:
            lm = meta.get("length_m")
            parts.append(" ".join(x for x in (str(meta.get("length_class", "")),
                                              f"({lm:.0f} m)" if isinstance(lm, (int, float)) else "") if x))
        parts.append(f"N = {len(corridors)} segments" + (f", {len(pieces)} pieces" if pieces else ""))
        title = f"problem {args.index}: " + ", ".join(parts)
    fig.suptitle(title, fontsize=11)
    try:
        fig.savefig(args.out, dpi=args.dpi)
    except OSError as e:
        fail(f"{args.out}: cannot write ({e.strerror})")
    print(f"{PROG}: wrote {args.out}")


if __name__ == "__main__":
    main()
