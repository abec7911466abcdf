//! Double-sided meshes: a face given twice, back to back (game and BuildingNet-style meshes draw
//! every surface from both sides), is one surface of the building. The step of
//! [`super::topology::build_shell`] after merging: of two faces on the same vertices the one
//! facing out is kept and the other is dropped ("back-to-back copy of face N"); an exact repeat
//! (same vertices, same way round) is dropped too.
//!
//! Which copy faces out: a ray from a point inside the face along its normal crosses the
//! building's other surfaces (one copy of each) an even number of times when it leaves the
//! building (in a U-shaped plan the courtyard wall's ray crosses the opposite wing twice, the
//! inward copy's ray its own wing once). Brute force over the triangles, so only up to
//! [`RAY_BUDGET`] ray–triangle tests; beyond that, or where a ray is ambiguous, the copy facing
//! away from the shell's centre is kept. Written here: parry3d's ray casts stop at the first hit,
//! and the parity needs all of them.

use std::collections::HashMap;

use glam::DVec3;

use super::merge::MergedFace;
use crate::geom;

/// Most ray–triangle tests spent on deciding which copies face out.
pub const RAY_BUDGET: usize = 50_000_000;

/// What to do with each face: `None` keep, `Some((other, reversed))` drop as a copy of face
/// `other` (by position in `faces`), back to back when `reversed`.
pub(crate) fn copies(faces: &[MergedFace], points: &[DVec3]) -> Vec<Option<(usize, bool)>> {
    let mut out = vec![None; faces.len()];
    let key = |f: &MergedFace| {
        let mut k: Vec<u32> = f.0.iter().flatten().copied().collect();
        k.sort_unstable();
        k.dedup();
        k
    };
    let normal = |f: &MergedFace| geom::polygon_props(&rings_at(f, points)).map(|(n, _, c)| (n, c));
    let mut first: HashMap<Vec<u32>, usize> = HashMap::new();
    let mut pairs = Vec::new();
    for (k, f) in faces.iter().enumerate() {
        match first.get(&key(f)) {
            None => {
                first.insert(key(f), k);
            }
            Some(&j) => {
                let (Some((nj, _)), Some((nk, _))) = (normal(&faces[j]), normal(f)) else { continue };
                if nj.dot(nk) > 0.0 {
                    out[k] = Some((j, false));
                } else {
                    pairs.push((j, k));
                }
            }
        }
    }
    if pairs.is_empty() {
        return out;
    }
    // One copy of every surface, as triangles, for the rays.
    let twin: HashMap<usize, usize> = pairs.iter().flat_map(|&(a, b)| [(a, b), (b, a)]).collect();
    let mut tris: Vec<([DVec3; 3], usize)> = Vec::new();
    for (k, f) in faces.iter().enumerate() {
        if out[k].is_some() || twin.get(&k).is_some_and(|&j| j < k) {
            continue;
        }
        let pts = rings_at(f, points);
        let Some((n, _, _)) = geom::polygon_props(&pts) else { continue };
        let all: Vec<DVec3> = pts.iter().flatten().copied().collect();
        for t in geom::triangulate(&pts, n) {
            tris.push(([all[t[0]], all[t[1]], all[t[2]]], k));
        }
    }
    let (mut wsum, mut centre) = (0.0, DVec3::ZERO);
    for f in faces {
        if let Some((_, a, c)) = geom::polygon_props(&rings_at(f, points)) {
            wsum += a;
            centre += c * a;
        }
    }
    let centre = centre / wsum.max(f64::MIN_POSITIVE);
    let rays = pairs.len().saturating_mul(tris.len()) <= RAY_BUDGET;
    for (a, b) in pairs {
        let Some((na, ca)) = normal(&faces[a]) else { continue };
        let by_centre = (ca - centre).dot(na) >= 0.0;
        let a_out = if rays {
            let from = inner_point(&faces[a], points).unwrap_or(ca);
            let skip = |k: usize| k == a || k == b;
            match crossings(from, na, &tris, &skip) {
                Some(n) => n % 2 == 0,
                None => by_centre,
            }
        } else {
            by_centre
        };
        if a_out {
            out[b] = Some((a, true));
        } else {
            out[a] = Some((b, true));
        }
    }
    out
}

/// A point inside the face: the centroid of its largest triangle.
fn inner_point(f: &MergedFace, points: &[DVec3]) -> Option<DVec3> {
    let pts = rings_at(f, points);
    let (n, _, _) = geom::polygon_props(&pts)?;
    let all: Vec<DVec3> = pts.iter().flatten().copied().collect();
    geom::triangulate(&pts, n)
        .into_iter()
        .map(|t| [all[t[0]], all[t[1]], all[t[2]]])
        .max_by(|x, y| area(x).total_cmp(&area(y)))
        .map(|t| (t[0] + t[1] + t[2]) / 3.0)
}

/// A face's rings as points.
fn rings_at(f: &MergedFace, points: &[DVec3]) -> Vec<Vec<DVec3>> {
    f.0.iter().map(|r| r.iter().map(|&i| points[i as usize]).collect()).collect()
}

fn area(t: &[DVec3; 3]) -> f64 {
    (t[1] - t[0]).cross(t[2] - t[0]).length()
}

/// How many triangles the ray from `from` along `dir` crosses; `None` when it passes within a
/// hair of a triangle's edge (the count would be a coin toss).
fn crossings(from: DVec3, dir: DVec3, tris: &[([DVec3; 3], usize)], skip: &dyn Fn(usize) -> bool) -> Option<usize> {
    // Tilted off the normal by a fixed small amount, so rays along a wall's plane of symmetry
    // do not run exactly through the edges of the faces they meet.
    let d = (dir + DVec3::new(0.0123, 0.0071, 0.0037)).normalize();
    let mut n = 0;
    for (t, k) in tris {
        if skip(*k) {
            continue;
        }
        let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = from - t[0];
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let dist = e2.dot(q) / det;
        if dist <= 1e-6 {
            continue;
        }
        let eps = 1e-7;
        if u < -eps || v < -eps || u + v > 1.0 + eps {
            continue;
        }
        if u < eps || v < eps || u + v > 1.0 - eps {
            return None;
        }
        n += 1;
    }
    Some(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shell::FaceSource;

    /// A U-shaped block's courtyard wall and an outer wall, each given twice: the outward copies
    /// are kept, by the ray parity (the courtyard wall faces the centre of the plan).
    #[test]
    fn of_two_copies_the_one_facing_out_stays() {
        // U plan: outer 0..9 × 0..6, courtyard 3..6 × 3..6 open to +y; height 3.
        let plan = [[0.0, 0.0], [9.0, 0.0], [9.0, 6.0], [6.0, 6.0], [6.0, 3.0], [3.0, 3.0], [3.0, 6.0], [0.0, 6.0]];
        let mut points = Vec::new();
        for h in [0.0, 3.0] {
            points.extend(plan.iter().map(|p| DVec3::new(p[0], p[1], h)));
        }
        let n = plan.len() as u32;
        let mut faces: Vec<MergedFace> = Vec::new();
        let face = |r: Vec<u32>| (vec![r], 0, FaceSource::default(), Vec::new());
        // Walls facing out (counter-clockwise plan, outward normals), ground and roof.
        for k in 0..n {
            let j = (k + 1) % n;
            faces.push(face(vec![k, j, j + n, k + n]));
        }
        faces.push(face((0..n).rev().collect()));
        faces.push(face((n..2 * n).collect()));
        // The courtyard's east wall (plan edge 3→4, at x = 6, facing −x into the courtyard) and
        // the outer south wall (0→1), each also given reversed: the reversed copy first.
        let back = faces[3].0[0].clone();
        let south = faces[0].0[0].clone();
        let mut all = vec![face(back.iter().rev().copied().collect()), face(south.iter().rev().copied().collect())];
        all.extend(faces);
        let c = copies(&all, &points);
        // `all`: 0 reversed courtyard wall, 1 reversed south wall, then walls 2..10, ground, roof.
        assert_eq!(c[0], Some((5, true)), "the courtyard wall's inward copy goes: {c:?}");
        assert_eq!(c[1], Some((2, true)), "the south wall's inward copy goes: {c:?}");
        assert!(c[2..].iter().all(Option::is_none), "{c:?}");
        // By the centre alone the courtyard wall would have gone the wrong way: it faces the
        // plan's centre.
        let ca = DVec3::new(6.0, 4.5, 1.5);
        assert!((ca - DVec3::new(4.5, 2.5, 1.5)).dot(DVec3::NEG_X) < 0.0);
    }
}
