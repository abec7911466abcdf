//! The facade partitioner: a planar polygon in its own 2D frame (u along the base, v up) is cut
//! into storey bands and bays at an architectural scale, and inside full cells window or door
//! rectangles are cut out, surrounded by strips of the fill role. Every piece is a polygon
//! without holes; neighbours meet at shared vertices once the shell is assembled (the assembler
//! splits T-junctions). Used by the generator for walls and roof slopes. Pure.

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
    mut insert: impl FnMut(usize, usize, [f64; 4]) -> Insert,
) -> Partition {
    let mut g = to_geo(poly);
    for h in holes {
        g.interiors_push(LineString::from(h.iter().map(|p| Coord { x: p.x, y: p.y }).collect::<Vec<_>>()));
    }
    let total = g.unsigned_area();
    let mut pieces = Vec::new();
    let mut inserts = Vec::new();
    // Pieces of `ring ∩ poly` with the fill role (or `role`), skipping empty slivers.
    let clip = |ring: Vec<DVec2>, role: &'static str, j: usize, i: usize, out: &mut Vec<Piece>| {
        let area = (ring[2].x - ring[0].x) * (ring[2].y - ring[0].y);
        if area <= 1e-9 {
            return;
        }
        let inter = g.intersection(&to_geo(&ring));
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
            let got = g.intersection(&to_geo(&cell)).unsigned_area();
            if got < 1e-9 * total.max(1.0) {
                continue;
            }
            let w = u1 - u0;
            let what = if w < 0.9 { Insert::Blank } else { insert(j, i, [u0, v0, u1, v1]) };
            let planned = match what {
                Insert::Blank => None,
                Insert::Window { width, sill, height } => {
                    let ww = (w * width).clamp(0.4, w - 0.5);
                    let a = u0 + (w - ww) / 2.0;
                    Some((a, a + ww, v0 + sill, (v0 + sill + height).min(v1 - 0.25), "window"))
                }
                Insert::Hole { width, sill, height } => {
                    let ww = (w * width).clamp(0.4, w - 0.5);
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
            let fits = planned.filter(|&(a, b, c, d, _)| {
                let margin = rect(a, c, b, d + 0.2);
                b - a >= 0.3 && d - c >= 0.3 && a - u0 >= 0.2 && u1 - b >= 0.2 && {
                    let m = g.intersection(&to_geo(&margin)).unsigned_area();
                    (m - (b - a) * (d + 0.2 - c)).abs() <= 1e-7 * m.max(1.0)
                }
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

    fn area(r: &[DVec2]) -> f64 {
        let mut a = 0.0;
        for k in 0..r.len() {
            a += r[k].perp_dot(r[(k + 1) % r.len()]);
        }
        a / 2.0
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
