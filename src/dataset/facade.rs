//! The facade partitioner: a planar polygon in its own 2D frame (u along the base, v up) is cut
//! into storey bands and bays at an architectural scale, and inside full cells window or door
//! rectangles are cut out, surrounded by strips of the fill role. Every piece is a polygon
//! without holes; neighbours meet at shared vertices once the shell is assembled (the assembler
//! splits T-junctions). Used by the generator for walls and roof slopes. Pure.

use crate::num::Clamp;
use geo::{Area, BooleanOps, Coord, LineString, Polygon};
use glam::DVec2;

/// What to cut into a full cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Insert {
    /// Nothing: the cell stays the fill role.
    Blank,
    /// A window: width as a fraction of the cell, sill and height in metres.
    Window { width: f64, sill: f64, height: f64 },
    /// A door-like opening from the cell's bottom: width in metres, height in metres.
    Door { width: f64, height: f64 },
    /// A hole (the caller closes it, e.g. with a dormer): placed like a window, no piece inside.
    Hole { width: f64, sill: f64, height: f64 },
    /// An opening leaving piers of `pier` metres at both sides, `height` from the bottom.
    Arch { pier: f64, height: f64 },
}

/// A piece of the partition.
#[derive(Debug, Clone)]
pub struct Piece {
    pub ring: Vec<DVec2>,
    pub role: &'static str,
    pub storey: usize,
    pub bay: usize,
}

/// The partition of one polygon: its pieces and the grid it used.
#[derive(Debug, Clone)]
pub struct Partition {
    pub pieces: Vec<Piece>,
    /// Bay lines (u), first 0 and last the width.
    pub us: Vec<f64>,
    /// Storey lines (v), first the bottom and last the top.
    pub vs: Vec<f64>,
    /// Rectangles of the inserts: (storey, bay, u0, v0, u1, v1, role).
    pub inserts: Vec<(usize, usize, [f64; 4], &'static str)>,
}

/// Grid levels strictly inside (lo, hi) at multiples of `step` from `origin`, dropping any within
/// `keep_off` of the ends or of one of `avoid` (polygon corners), so no sliver bands appear.
pub fn levels(lo: f64, hi: f64, origin: f64, step: f64, keep_off: f64, avoid: &[f64]) -> Vec<f64> {
    let mut out = vec![lo];
    if step > 0.0 {
        let mut k = ((lo - origin) / step).floor() + 1.0;
        loop {
            let x = origin + k * step;
            if x >= hi - keep_off {
                break;
            }
            if x > lo + keep_off && avoid.iter().all(|a| (a - x).abs() > keep_off) {
                out.push(x);
            }
            k += 1.0;
        }
    }
    out.push(hi);
    out
}

/// Add the bounding-box sides of each hole to sorted grid lines `us` / `vs`.
pub fn hole_lines(us: &mut Vec<f64>, vs: &mut Vec<f64>, holes: &[Vec<DVec2>]) {
    for h in holes {
        let (lo, hi) = h
            .iter()
            .fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(l, u), p| (l.min(*p), u.max(*p)));
        us.extend([lo.x, hi.x]);
        vs.extend([lo.y, hi.y]);
    }
    for l in [us, vs] {
        l.sort_by(f64::total_cmp);
        l.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    }
}

fn rect(u0: f64, v0: f64, u1: f64, v1: f64) -> Vec<DVec2> {
    vec![DVec2::new(u0, v0), DVec2::new(u1, v0), DVec2::new(u1, v1), DVec2::new(u0, v1)]
}

fn to_geo(ring: &[DVec2]) -> Polygon<f64> {
    Polygon::new(LineString::from(ring.iter().map(|p| Coord { x: p.x, y: p.y }).collect::<Vec<_>>()), vec![])
}

/// How far outside a convex wall a rectangle's corner may lie and still count as inside (m):
/// the tolerance the area comparison of the general test allows a 1 m² cell.
const INSIDE_EPS: f64 = 1e-7;

/// The polygon being cut, with a fast test for the rectangles the cut asks about where it is
/// convex and has no holes (most walls: rectangles, gables, a hipped roof's trapezoids). There a
/// rectangle lies inside when its four corners do, and outside when one edge's line has all four
/// beyond it; every other case goes to `geo`'s intersection, as all of them did before (a cell
/// took about seven polygon intersections, most of a facade cut's time).
struct Wall {
    g: Polygon<f64>,
    /// The convex ring, counter-clockwise, where it is convex without holes.
    convex: Option<Vec<DVec2>>,
}

/// Where a rectangle lies against the wall.
#[derive(PartialEq)]
enum Lies {
    Inside,
    Outside,
    /// Across the boundary, or the wall is not convex: ask `geo`.
    Unknown,
}

impl Wall {
    fn new(poly: &[DVec2], g: Polygon<f64>, holes: bool) -> Wall {
        let convex = (!holes).then(|| convex_ccw(poly)).flatten();
        Wall { g, convex }
    }

    fn lies(&self, r: &[DVec2]) -> Lies {
        let Some(ring) = &self.convex else { return Lies::Unknown };
        let n = ring.len();
        let mut all_in = true;
        for k in 0..n {
            let (a, b) = (ring[k], ring[(k + 1) % n]);
            let e = b - a;
            let len = e.length();
            // Signed distances of the corners from this edge's line, positive inside.
            let side = |p: &DVec2| e.perp_dot(*p - a) / len;
            if r.iter().all(|p| side(p) < -INSIDE_EPS) {
                return Lies::Outside;
            }
            all_in &= r.iter().all(|p| side(p) >= -INSIDE_EPS);
        }
        if all_in { Lies::Inside } else { Lies::Unknown }
    }

    /// The area of rectangle `r` (as [`rect`] makes it) inside the wall. Across a convex wall's
    /// boundary, the wall clipped to the rectangle's four sides (a convex polygon clipped by a
    /// box is one convex polygon: Sutherland–Hodgman is exact there), a tenth of `geo`'s general
    /// intersection, which every other wall still takes.
    fn covered(&self, r: &[DVec2]) -> f64 {
        match (self.lies(r), &self.convex) {
            (Lies::Inside, _) => (r[2].x - r[0].x) * (r[2].y - r[0].y),
            (Lies::Outside, _) => 0.0,
            (Lies::Unknown, Some(ring)) => clipped_area(ring, r[0], r[2]),
            (Lies::Unknown, None) => self.g.intersection(&to_geo(r)).unsigned_area(),
        }
    }
}

/// The area of convex counter-clockwise `ring` inside the box from `lo` to `hi`.
fn clipped_area(ring: &[DVec2], lo: DVec2, hi: DVec2) -> f64 {
    let mut poly = ring.to_vec();
    let mut next = Vec::with_capacity(ring.len() + 4);
    // Each side of the box: the signed distance inside it, and the coordinate where an edge
    // crosses it.
    let sides: [(usize, f64, f64); 4] = [(0, lo.x, 1.0), (0, hi.x, -1.0), (1, lo.y, 1.0), (1, hi.y, -1.0)];
    for (axis, at, sign) in sides {
        let inside = |p: DVec2| sign * (p[axis] - at) >= 0.0;
        next.clear();
        for k in 0..poly.len() {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            if inside(a) {
                next.push(a);
            }
            if inside(a) != inside(b) {
                let t = (at - a[axis]) / (b[axis] - a[axis]);
                let mut x = a + (b - a) * t;
                x[axis] = at;
                next.push(x);
            }
        }
        std::mem::swap(&mut poly, &mut next);
        if poly.len() < 3 {
            return 0.0;
        }
    }
    let twice: f64 = (0..poly.len()).map(|k| poly[k].perp_dot(poly[(k + 1) % poly.len()])).sum();
    (twice / 2.0).max(0.0)
}

/// `poly` counter-clockwise without repeated or collinear corners, if it is convex.
fn convex_ccw(poly: &[DVec2]) -> Option<Vec<DVec2>> {
    let mut ring: Vec<DVec2> = Vec::with_capacity(poly.len());
    for &p in poly {
        if ring.last().is_none_or(|q: &DVec2| q.distance(p) > 1e-9) {
            ring.push(p);
        }
    }
    while ring.len() > 1 && ring[0].distance(ring[ring.len() - 1]) <= 1e-9 {
        ring.pop();
    }
    let area: f64 = (0..ring.len()).map(|k| ring[k].perp_dot(ring[(k + 1) % ring.len()])).sum();
    if ring.len() < 3 || area.abs() <= 1e-12 {
        return None;
    }
    if area < 0.0 {
        ring.reverse();
    }
    let n = ring.len();
    let turns: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b, c) = (ring[(k + n - 1) % n], ring[k], ring[(k + 1) % n]);
            (b - a).normalize_or_zero().perp_dot((c - b).normalize_or_zero())
        })
        .collect();
    if turns.iter().any(|&t| t < -1e-9) {
        return None;
    }
    // Collinear corners (a turn of zero) carry no edge of their own.
    let kept: Vec<DVec2> = ring.iter().zip(&turns).filter(|(_, t)| **t > 1e-9).map(|(p, _)| *p).collect();
    (kept.len() >= 3).then_some(kept)
}

/// Cut `poly` (counter-clockwise, in u/v) by bay lines `us` and storey lines `vs`, filling each
/// full cell by `insert(storey, bay, cell)`.
pub fn partition(
    poly: &[DVec2],
    us: Vec<f64>,
    vs: Vec<f64>,
    fill: &'static str,
    insert: impl FnMut(usize, usize, [f64; 4]) -> Insert,
) -> Partition {
    partition_holed(poly, &[], us, vs, fill, insert)
}

/// [`partition`] of a polygon with holes. Grid lines should include each hole's bounding box
/// (see [`hole_lines`]) so that no cell holds a hole inside it: then every piece is hole-free.
pub fn partition_holed(
    poly: &[DVec2],
    holes: &[Vec<DVec2>],
    us: Vec<f64>,
    vs: Vec<f64>,
    fill: &'static str,
    insert: impl FnMut(usize, usize, [f64; 4]) -> Insert,
) -> Partition {
    partition_fitting(poly, holes, (us, vs), fill, Fit::Exact, insert)
}

/// How a window or hole that does not fit its cell as planned is treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fit {
    /// Left out: the cell stays the fill role (the generator's facades).
    Exact,
    /// Made lower, narrower and slid sideways until it fits, down to 0.5 × 0.6 m: a gable's or a
    /// clipped top cell's window beside a sloping edge (real shells' walls, `partition`).
    Shrink,
}

/// The window or hole rectangles tried in a cell `[u0, u1] × [v0, v1]` in place of the planned
/// one `(a, b, c, d)` (its sill `c − v0`, its wished height `want`): the sill as planned, 0.3 m
/// lower, at 0.3 m, and low enough for a 1.1 m window (down to 0.2 m); at each, the top as wished
/// (under the cell's 0.25 m lintel), then 3/4 and 1/2 of it and 0.6 m, then narrower down to
/// 0.5 m, each slid from the cell's middle out to its margins. Last, windows of 1.1 and 0.9 m
/// hung from the cell's lintel: where the wall is only a short band at the top of its cell (an L
/// wall whose upper arm is a knee wall above a lower roof), the only place a window fits.
fn shrunk(cell: [f64; 4], (a, b, c, _): (f64, f64, f64, f64), want: f64) -> Vec<(f64, f64, f64, f64)> {
    let [u0, v0, u1, v1] = cell;
    let w0 = b - a;
    let mut out = Vec::new();
    let sill = c - v0;
    // The planned sill, 0.3 m lower, 0.3 m, and the sill that leaves a 1.1 m window under the
    // lintel of a band too low for the others (a short band under the eaves), at least 0.2 m.
    let low = (v1 - v0 - 0.25 - 1.1).clamped(0.2_f64.min(sill), sill);
    let mut sills: Vec<f64> = Vec::with_capacity(4);
    let hung = |h: f64| v1 - v0 - 0.25 - h;
    for s in [sill, (sill - 0.3).max(0.3), 0.3_f64.min(sill), low, hung(1.1), hung(0.9)] {
        if s < 0.2_f64.min(sill) {
            continue;
        }
        if !sills.iter().any(|t| (t - s).abs() < 1e-9) {
            sills.push(s);
        }
    }
    for s in sills {
        let c = v0 + s;
        let h0 = want.min(v1 - 0.25 - c);
        if h0 < 0.6 {
            continue;
        }
        for h in [h0, 0.75 * h0, 0.5 * h0, 0.6].into_iter().filter(|h| *h >= 0.6) {
            for w in [w0, 0.75 * w0, 0.5 * w0, 0.5].into_iter().filter(|w| *w >= 0.5) {
                let (lo, hi) = (u0 + 0.2, u1 - 0.2 - w);
                if hi < lo {
                    continue;
                }
                let mid = (lo + hi) / 2.0;
                // The middle, then steps out to both sides in turn.
                out.push((mid, mid + w, c, c + h));
                for k in 1..=4 {
                    for x in [mid - (mid - lo) * f64::from(k) / 4.0, mid + (hi - mid) * f64::from(k) / 4.0] {
                        out.push((x, x + w, c, c + h));
                    }
                }
            }
        }
    }
    out
}

/// [`partition_holed`], with a choice of what a window that does not fit its cell becomes.
/// `grid` holds the bay lines (u) and the storey lines (v).
pub fn partition_fitting(
    poly: &[DVec2],
    holes: &[Vec<DVec2>],
    (us, vs): (Vec<f64>, Vec<f64>),
    fill: &'static str,
    fit: Fit,
    mut insert: impl FnMut(usize, usize, [f64; 4]) -> Insert,
) -> Partition {
    let mut g = to_geo(poly);
    for h in holes {
        g.interiors_push(LineString::from(h.iter().map(|p| Coord { x: p.x, y: p.y }).collect::<Vec<_>>()));
    }
    let total = g.unsigned_area();
    let wall = Wall::new(poly, g, !holes.is_empty());
    let mut pieces = Vec::new();
    let mut inserts = Vec::new();
    // Pieces of `ring ∩ poly` with the fill role (or `role`), skipping empty slivers.
    let clip = |ring: Vec<DVec2>, role: &'static str, j: usize, i: usize, out: &mut Vec<Piece>| {
        let area = (ring[2].x - ring[0].x) * (ring[2].y - ring[0].y);
        if area <= 1e-9 {
            return;
        }
        match wall.lies(&ring) {
            Lies::Inside => return out.push(Piece { ring, role, storey: j, bay: i }),
            Lies::Outside => return,
            Lies::Unknown => {}
        }
        let inter = wall.g.intersection(&to_geo(&ring));
        if (inter.unsigned_area() - area).abs() <= 1e-7 * area.max(1.0) {
            out.push(Piece { ring, role, storey: j, bay: i });
            return;
        }
        for p in inter.0 {
            if p.unsigned_area() > 1e-6 {
                let mut r: Vec<DVec2> = p.exterior().coords().map(|c| DVec2::new(c.x, c.y)).collect();
                r.pop();
                out.push(Piece { ring: r, role, storey: j, bay: i });
            }
        }
    };
    for j in 0..vs.len() - 1 {
        for i in 0..us.len() - 1 {
            let (u0, u1, v0, v1) = (us[i], us[i + 1], vs[j], vs[j + 1]);
            let cell = rect(u0, v0, u1, v1);
            let got = wall.covered(&cell);
            if got < 1e-9 * total.max(1.0) {
                continue;
            }
            let w = u1 - u0;
            let what = if w < 0.9 { Insert::Blank } else { insert(j, i, [u0, v0, u1, v1]) };
            let planned = match what {
                Insert::Blank => None,
                Insert::Window { width, sill, height } => {
                    let ww = (w * width).clamped(0.4, w - 0.5);
                    let a = u0 + (w - ww) / 2.0;
                    Some((a, a + ww, v0 + sill, (v0 + sill + height).min(v1 - 0.25), "window"))
                }
                Insert::Hole { width, sill, height } => {
                    let ww = (w * width).clamped(0.4, w - 0.5);
                    let a = u0 + (w - ww) / 2.0;
                    Some((a, a + ww, v0 + sill, (v0 + sill + height).min(v1 - 0.25), "hole"))
                }
                Insert::Door { width, height } => {
                    let a = u0 + (w - width.min(w - 0.5)) / 2.0;
                    Some((a, u1 - (a - u0), v0, (v0 + height).min(v1 - 0.25), "opening"))
                }
                Insert::Arch { pier, height } => {
                    Some((u0 + pier, u1 - pier, v0, (v0 + height).min(v1 - 0.25), "opening"))
                }
            };
            // An insert must fit: sizes, margins, and wholly inside the polygon with 0.2 m to spare
            // above (a clipped top cell under a sloping roof line can still take a window).
            let fit_in = |&(a, b, c, d): &(f64, f64, f64, f64)| {
                let margin = rect(a, c, b, d + 0.2);
                b - a >= 0.3 && d - c >= 0.3 && a - u0 >= 0.2 && u1 - b >= 0.2 && d <= v1 - 0.25 + 1e-9 && {
                    let m = wall.covered(&margin);
                    (m - (b - a) * (d + 0.2 - c)).abs() <= 1e-7 * m.max(1.0)
                }
            };
            let want = match what {
                Insert::Window { height, .. } | Insert::Hole { height, .. } => height,
                _ => 0.0,
            };
            let fits = planned.and_then(|(a, b, c, d, role)| {
                let planned_fits = fit_in(&(a, b, c, d));
                // Shrinking looks further where the planned window does not fit, or fits only
                // squeezed under the cell's top to less than it asked (and less than 1.1 m).
                let short = d - c < want.min(1.1) - 1e-9;
                if fit == Fit::Exact || !matches!(role, "window" | "hole") || (planned_fits && !short) {
                    return planned_fits.then_some((a, b, c, d, role));
                }
                // The first candidate tall enough that fits, else the tallest that fits (the
                // planned one where none is taller: a window squeezed to a slit under a low
                // band's top is not kept where a lower sill gives a real one); each candidate is
                // checked at most once, and only where it is taller than the best so far.
                let mut best = planned_fits.then_some((a, b, c, d));
                for r in shrunk([u0, v0, u1, v1], (a, b, c, d), want) {
                    let tall = r.3 - r.2 >= want.min(1.1) - 1e-9;
                    let taller = best.is_none_or(|q| r.3 - r.2 > q.3 - q.2 + 1e-9);
                    if (tall || taller) && fit_in(&r) {
                        best = Some(r);
                        if tall {
                            break;
                        }
                    }
                }
                best.map(|(a, b, c, d)| (a, b, c, d, role))
            });
            let Some((a, b, c, d, role)) = fits else {
                clip(cell, fill, j, i, &mut pieces);
                continue;
            };
            if role != "hole" {
                pieces.push(Piece { ring: rect(a, c, b, d), role, storey: j, bay: i });
            }
            clip(rect(u0, v0, a, v1), fill, j, i, &mut pieces);
            clip(rect(b, v0, u1, v1), fill, j, i, &mut pieces);
            clip(rect(a, v0, b, c), fill, j, i, &mut pieces);
            clip(rect(a, d, b, v1), fill, j, i, &mut pieces);
            inserts.push((j, i, [a, c, b, d], role));
        }
    }
    Partition { pieces, us, vs, inserts }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_convex_walls_clipped_area_is_geos() {
        // A gable (pentagon), a hipped roof's trapezoid and a triangle, against boxes across,
        // inside, outside and around them.
        let walls = [
            vec![
                DVec2::new(0.0, 0.0),
                DVec2::new(8.0, 0.0),
                DVec2::new(8.0, 5.0),
                DVec2::new(4.0, 8.3),
                DVec2::new(0.0, 5.0),
            ],
            vec![DVec2::new(0.0, 0.0), DVec2::new(12.0, 0.0), DVec2::new(9.5, 3.0), DVec2::new(2.5, 3.0)],
            vec![DVec2::new(0.0, 0.0), DVec2::new(6.0, 0.0), DVec2::new(3.0, 4.0)],
        ];
        for poly in &walls {
            let wall = Wall::new(poly, to_geo(poly), false);
            let ring = wall.convex.clone().expect("convex");
            for (u0, v0, u1, v1) in [
                (1.0, 1.0, 2.0, 2.0),
                (3.0, 4.0, 5.5, 9.0),
                (-1.0, -1.0, 20.0, 20.0),
                (7.5, 2.0, 9.0, 6.0),
                (20.0, 0.0, 21.0, 1.0),
                (2.0, 2.5, 4.0, 3.5),
            ] {
                let r = rect(u0, v0, u1, v1);
                let geo_area = wall.g.intersection(&to_geo(&r)).unsigned_area();
                let clipped = clipped_area(&ring, r[0], r[2]);
                // geo's overlay snaps to an integer grid (about 1e-9 m² off here); the cut's
                // comparisons allow 1e-7 of a cell.
                assert!(
                    (clipped - geo_area).abs() <= 1e-8 * geo_area.max(1.0),
                    "{poly:?} ∩ {r:?}: {clipped} vs {geo_area}"
                );
                assert!((wall.covered(&r) - geo_area).abs() <= 1e-8 * geo_area.max(1.0));
            }
        }
    }

    fn area(r: &[DVec2]) -> f64 {
        let mut a = 0.0;
        for k in 0..r.len() {
            a += r[k].perp_dot(r[(k + 1) % r.len()]);
        }
        a / 2.0
    }

    /// The windows a partition cut, as (u0, v0, u1, v1).
    fn windows(p: &Partition) -> Vec<[f64; 4]> {
        p.inserts.iter().filter(|x| x.3 == "window").map(|x| x.2).collect()
    }

    #[test]
    fn a_gable_split_at_its_apex_gets_shrunk_windows_beside_its_slopes() {
        // A 4 × 2.5 m gable triangle, its two bays meeting under the apex.
        let poly = vec![DVec2::new(0.0, 0.0), DVec2::new(4.0, 0.0), DVec2::new(2.0, 2.5)];
        let win = |_: usize, _: usize, _: [f64; 4]| Insert::Window { width: 0.45, sill: 0.9, height: 1.5 };
        let cut = |fit| partition_fitting(&poly, &[], (vec![0.0, 2.0, 4.0], vec![0.0, 2.5]), "empty_wall", fit, win);
        assert!(windows(&cut(Fit::Exact)).is_empty(), "the planned windows cross the slopes");
        let p = cut(Fit::Shrink);
        let w = windows(&p);
        assert_eq!(w.len(), 2, "one per bay: {w:?}");
        let inside = |u: f64, v: f64| v >= 0.0 && v <= 2.5 * (1.0 - (u - 2.0).abs() / 2.0) + 1e-9;
        for [a, c, b, d] in w {
            assert!(b - a >= 0.5 - 1e-9 && d - c >= 0.6 - 1e-9, "at least 0.5 × 0.6 m: {a} {c} {b} {d}");
            assert!(inside(a, d + 0.2) && inside(b, d + 0.2), "under the slope with 0.2 m to spare: {a} {b} {d}");
        }
        let total: f64 = p.pieces.iter().map(|x| area(&x.ring)).sum();
        assert!((total - 5.0).abs() < 1e-6, "the pieces tile the gable: {total}");
    }

    /// The window a `w` × `h` band gets, cut exactly and shrunk, for a 1.5 m window planned on a
    /// 0.9 m sill.
    fn band_window(w: f64, h: f64) -> [[f64; 4]; 2] {
        let poly = vec![DVec2::new(0.0, 0.0), DVec2::new(w, 0.0), DVec2::new(w, h), DVec2::new(0.0, h)];
        let win = |_: usize, _: usize, _: [f64; 4]| Insert::Window { width: 0.45, sill: 0.9, height: 1.5 };
        [Fit::Exact, Fit::Shrink]
            .map(|fit| windows(&partition_fitting(&poly, &[], (vec![0.0, w], vec![0.0, h]), "empty_wall", fit, win))[0])
    }

    #[test]
    fn a_window_squeezed_under_a_low_band_is_lowered_rather_than_cut_short() {
        // A 3 × 1.9 m band (a storey line through a top wall): as planned the window would be
        // 0.75 m tall under the 0.25 m lintel strip.
        let [exact, [_, c, _, d]] = band_window(3.0, 1.9);
        assert!((exact[3] - exact[1] - 0.75).abs() < 1e-9, "{exact:?}");
        assert!(d - c >= 1.1 - 1e-9 && c >= 0.3 - 1e-9 && d <= 1.65 + 1e-9, "sill {c}, top {d}");
    }

    /// A band too low for a 1.1 m window on a 0.3 m sill (1.56 m, under a 3D BAG eave): the
    /// window goes down to the sill that leaves it 1.1 m, not squeezed to a 0.41 m slit as planned.
    #[test]
    fn a_window_in_a_band_under_the_eaves_sits_low_rather_than_a_slit() {
        let [exact, [_, c, _, d]] = band_window(2.9, 1.56);
        assert!((exact[3] - exact[1] - 0.41).abs() < 1e-9, "as planned, a slit: {exact:?}");
        assert!((d - c - 1.1).abs() < 1e-9 && (c - 0.21).abs() < 1e-9, "sill {c}, top {d}");
    }

    #[test]
    fn a_gable_wall_keeps_its_area_and_gets_windows() {
        // 8 m wide, eaves at 6 m, apex at 9 m.
        let poly = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(8.0, 0.0),
            DVec2::new(8.0, 6.0),
            DVec2::new(4.0, 9.0),
            DVec2::new(0.0, 6.0),
        ];
        let vs = levels(0.0, 9.0, 0.0, 3.0, 0.4, &[6.0, 9.0]);
        assert_eq!(vs, vec![0.0, 3.0, 9.0], "the 6 m level sits on the eaves and is dropped");
        let us = levels(0.0, 8.0, 0.0, 8.0 / 3.0, 0.4, &[4.0]);
        let p = partition(&poly, us, vs, "empty_wall", |_, _, _| Insert::Window { width: 0.5, sill: 0.9, height: 1.4 });
        let total: f64 = p.pieces.iter().map(|x| area(&x.ring)).sum();
        assert!((total - (48.0 + 12.0)).abs() < 1e-6, "{total}");
        assert!(p.pieces.iter().all(|x| area(&x.ring) > 0.0), "all counter-clockwise, none degenerate");
        let windows = p.pieces.iter().filter(|x| x.role == "window").count();
        assert_eq!(
            windows, 6,
            "one per bay and storey: the upper band is clipped by the gable, but its windows fit under it"
        );
        // A cell too low for its window under the roof line stays whole.
        let low = vec![DVec2::new(0.0, 0.0), DVec2::new(3.0, 0.0), DVec2::new(3.0, 1.5), DVec2::new(0.0, 2.5)];
        let p = partition(&low, vec![0.0, 3.0], vec![0.0, 2.5], "empty_wall", |_, _, _| Insert::Window {
            width: 0.5,
            sill: 0.9,
            height: 1.4,
        });
        assert_eq!(p.pieces.len(), 1);
        assert!(p.inserts.is_empty());
    }

    #[test]
    fn doors_start_at_the_bottom_and_arches_leave_piers() {
        let poly = rect(0.0, 0.0, 3.0, 3.0);
        let p = partition(&poly, vec![0.0, 3.0], vec![0.0, 3.0], "empty_wall", |_, _, _| Insert::Door {
            width: 1.0,
            height: 2.2,
        });
        let door = p.pieces.iter().find(|x| x.role == "opening").unwrap();
        assert_eq!(door.ring[0], DVec2::new(1.0, 0.0));
        assert_eq!(p.pieces.len(), 4, "door + left + right + top, no bottom strip");
        let p = partition(&poly, vec![0.0, 3.0], vec![0.0, 3.0], "empty_wall", |_, _, _| Insert::Arch {
            pier: 0.3,
            height: 2.5,
        });
        assert_eq!(p.inserts[0].2, [0.3, 0.0, 2.7, 2.5]);
    }
}
