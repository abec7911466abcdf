#!/usr/bin/env python3
"""Write a CityJSON file with every surface triangulated, keeping each triangle's semantics.

    tools/triangulate_cityjson.py IN.city.json OUT.city.json [--fan] [--tjunctions] [--double]

Used to measure how the encoder holds on triangulated real shells (issue 15): the triangles keep
their surface's semantic type, so `proxybuild eval --data OUT.city.json` scores them like the
polygons. `--fan` fans from the first vertex (what many exporters do with convex polygons;
non-convex rings are ear-clipped anyway), otherwise ear clipping from a rotating start, which
gives the slivers of a real triangulation. `--tjunctions` puts an extra vertex on the middle of
every third boundary edge of a surface, in that surface only (its neighbour keeps the long edge:
a T-junction). `--double` adds every triangle a second time, back to back. Holes are bridged into
the outer ring before clipping. Pure Python, no dependencies.
"""

import json
import sys


def newell(pts):
    nx = ny = nz = 0.0
    for i, a in enumerate(pts):
        b = pts[(i + 1) % len(pts)]
        nx += (a[1] - b[1]) * (a[2] + b[2])
        ny += (a[2] - b[2]) * (a[0] + b[0])
        nz += (a[0] - b[0]) * (a[1] + b[1])
    return nx, ny, nz


def project(pts, n):
    ax = max(range(3), key=lambda i: abs(n[i]))
    keep = [i for i in range(3) if i != ax]
    flip = n[ax] < 0
    out = []
    for p in pts:
        u, v = p[keep[0]], p[keep[1]]
        out.append((v, u) if flip else (u, v))
    return out


def cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def inside(p, a, b, c):
    return cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0


def earclip(idx, xy, start):
    """Triangles (index triples into idx) of a simple ring given counter-clockwise in xy."""
    ring = list(range(len(idx)))
    ring = ring[start % len(ring):] + ring[: start % len(ring)]
    tris = []
    guard = 0
    while len(ring) > 3 and guard < 10000:
        guard += 1
        n = len(ring)
        for k in range(n):
            i0, i1, i2 = ring[(k - 1) % n], ring[k], ring[(k + 1) % n]
            a, b, c = xy[i0], xy[i1], xy[i2]
            if cross(a, b, c) <= 1e-12:
                continue
            if any(inside(xy[j], a, b, c) for j in ring if j not in (i0, i1, i2) and xy[j] not in (a, b, c)):
                continue
            tris.append((idx[i0], idx[i1], idx[i2]))
            ring.pop(k)
            break
        else:
            break  # no ear: degenerate ring; fan the rest
    for k in range(1, len(ring) - 1):
        tris.append((idx[ring[0]], idx[ring[k]], idx[ring[k + 1]]))
    return tris


def bridge(rings, verts):
    """One ring: each hole joined to the outer ring at the nearest vertex pair."""
    outer = list(rings[0])
    for hole in rings[1:]:
        best = None
        for i, a in enumerate(outer):
            for j, b in enumerate(hole):
                d = sum((verts[a][k] - verts[b][k]) ** 2 for k in range(3))
                if best is None or d < best[0]:
                    best = (d, i, j)
        _, i, j = best
        h = hole[j:] + hole[:j]
        outer = outer[: i + 1] + h + [h[0], outer[i]] + outer[i + 1:]
    return outer


def triangulate_surface(rings, verts, fan, counter):
    ring = bridge(rings, verts) if len(rings) > 1 else list(rings[0])
    pts = [verts[i] for i in ring]
    n = newell(pts)
    if n == (0.0, 0.0, 0.0):
        return []
    xy = project(pts, n)
    area = sum(cross((0, 0), xy[i], xy[(i + 1) % len(xy)]) for i in range(len(xy)))
    if area < 0:
        ring, xy = ring[::-1], xy[::-1]
    convex = all(cross(xy[i - 1], xy[i], xy[(i + 1) % len(xy)]) >= -1e-9 for i in range(len(xy)))
    if fan and convex and len(rings) == 1:
        tris = [(ring[0], ring[k], ring[k + 1]) for k in range(1, len(ring) - 1)]
    else:
        tris = earclip(ring, xy, counter)
    if area < 0:
        tris = [(a, c, b) for a, b, c in tris]
    return tris


def add_tjunctions(rings, verts, transform):
    out = []
    for r in rings:
        nr = []
        for k, a in enumerate(r):
            nr.append(a)
            if k % 3 == 1:
                b = r[(k + 1) % len(r)]
                m = [(verts[a][i] + verts[b][i]) / 2 for i in range(3)]
                verts.append(m)
                nr.append(len(verts) - 1)
        out.append(nr)
    return out


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    fan = "--fan" in sys.argv
    tj = "--tjunctions" in sys.argv
    double = "--double" in sys.argv
    if len(args) != 2:
        sys.exit(__doc__)
    cj = json.load(open(args[0]))
    tr = cj.get("transform")
    raw = cj["vertices"]
    if tr:
        s, t = tr["scale"], tr["translate"]
        verts = [[v[i] * s[i] + t[i] for i in range(3)] for v in raw]
    else:
        verts = [list(map(float, v)) for v in raw]
    counter = 0
    for obj in cj["CityObjects"].values():
        for g in obj.get("geometry", []):
            t = g["type"]
            if t not in ("MultiSurface", "CompositeSurface", "Solid"):
                continue
            shells = g["boundaries"] if t == "Solid" else [g["boundaries"]]
            sem = g.get("semantics")
            values = sem["values"] if sem else None
            values = values if t == "Solid" else ([values] if values is not None else None)
            new_shells, new_values = [], []
            for si, shell in enumerate(shells):
                ns, nv = [], []
                for fi, rings in enumerate(shell):
                    if tj:
                        rings = add_tjunctions(rings, verts, tr)
                    counter += 1
                    tris = triangulate_surface(rings, verts, fan, counter)
                    val = values[si][fi] if values is not None and values[si] is not None else None
                    for tri in tris:
                        ns.append([list(tri)])
                        nv.append(val)
                        if double:
                            ns.append([[tri[0], tri[2], tri[1]]])
                            nv.append(val)
                new_shells.append(ns)
                new_values.append(nv)
            g["boundaries"] = new_shells if t == "Solid" else new_shells[0]
            if t != "Solid" and g["type"] == "CompositeSurface":
                g["type"] = "MultiSurface"
            if sem:
                sem["values"] = new_values if t == "Solid" else new_values[0]
    lo = [min(v[i] for v in verts) for i in range(3)]
    cj["transform"] = {"scale": [0.001] * 3, "translate": lo}
    cj["vertices"] = [[round((v[i] - lo[i]) / 0.001) for i in range(3)] for v in verts]
    json.dump(cj, open(args[1], "w"))


if __name__ == "__main__":
    main()
