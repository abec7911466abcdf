//! Triangulated shells back to their planar polygons, for every format: the step of
//! [`super::topology::build_shell`] after welding and T-junction splitting.
//!
//! Meshes from modelling tools, game engines and photogrammetry come as triangles, and the
//! encoder's features (area, extent, edge count, the face graph itself) are those of the
//! polygons a building is made of. So in a triangulated shell — at least [`TRIANGULATED_SHARE`]
//! of its faces triangles; a polygon shell's own triangles (a gable top, a timber frame's braced
//! panels, whose edges are beams) are its real faces — triangles that are connected, coplanar
//! and from the same source are merged into one polygon, with holes where the region has them:
//! - only faces with three corners take part (a T-junction vertex on a side is not a corner), so
//!   the real polygons of a mixed mesh (an LoD3 window quad in its wall) are never merged;
//! - a region grows from a seed triangle (the largest first, so its plane is the best measured)
//!   across shared edges (manifold or not) to triangles whose normal lies within
//!   [`MERGE_ANGLE_DEG`] of the seed's — more for a small triangle, whose corners rounded to the
//!   file's precision blur its normal by about the plane distance over its height, up to
//!   [`MERGE_ANGLE_MAX_DEG`] — facing the same way (a back-to-back copy of a double-sided mesh
//!   grows its own region), and whose corners lie within the plane distance of the seed's plane —
//!   fixed, so a curved surface does not drift into one face. A triangle facing the other way
//!   joins too when it runs the shared edge the other way round and is no copy of a member: a
//!   fan over a concave polygon (as simple exporters triangulate) has such inverted triangles,
//!   and the signed sum of the fan is the polygon, so its boundary is the polygon's ring.
//!   A sliver (lower than the plane distance: collinear corners of a real triangulation) has no
//!   normal to trust, so for it the plane distance alone decides, and it never seeds a region;
//! - triangles of another object, semantic surface or material are not merged (a triangulated
//!   LoD3 window keeps its own semantics);
//! - the region's boundary is the directed edges whose reverse is not in the region; a region
//!   whose boundary pinches (a vertex with two ways out), or has no single outer loop, stays as
//!   its triangles.
//!
//! Written here because the mesh crates simplify (changing the shape) or need manifold half-edge
//! meshes, and real shells have non-manifold edges.

use std::collections::HashMap;

use glam::DVec3;

use super::FaceSource;
use crate::geom;
use crate::num::Clamp;

/// Largest angle between the normals of two triangles merged into one polygon, degrees.
pub const MERGE_ANGLE_DEG: f64 = 1.0;
/// Largest angle allowed for a small triangle whose normal its rounded corners blur, degrees.
pub const MERGE_ANGLE_MAX_DEG: f64 = 10.0;
/// Share of a shell's faces that must be triangles for it to count as triangulated.
pub const TRIANGULATED_SHARE: f64 = 0.8;

/// A face on its way through `build_shell`: rings, input index, source.
pub(crate) type Rings = (Vec<Vec<u32>>, usize, FaceSource);

/// A face after merging: rings, the input index of its first triangle, source, and the input
/// indices of the other triangles merged into it.
pub(crate) type MergedFace = (Vec<Vec<u32>>, usize, FaceSource, Vec<usize>);

/// A triangle that may merge: its unit normal, whether it is a sliver (no normal to trust), the
/// cosine of the angle its normal may make with a seed's, and its twice-area.
struct Triangle {
    normal: DVec3,
    thin: bool,
    cos_tol: f64,
    area2: f64,
}

/// A merged region: its rings and the input indices of the triangles after its first.
type Region = (Vec<Vec<u32>>, Vec<usize>);

/// Merge connected coplanar triangles (see the module docs). `tol` is the weld tolerance; corners
/// lie within `plane_tol` of the seed's plane. Faces keep their input order; a merged face takes
/// its first triangle's place.
pub(crate) fn merge_triangles(faces: Vec<Rings>, points: &[DVec3], tol: f64, plane_tol: f64) -> Vec<MergedFace> {
    let p = |i: u32| points[i as usize];
    // Per face: Some((unit normal, thin)) if it is a triangle that may merge. A thin triangle
    // (a sliver, lower than the plane distance) has no normal to trust: the plane test decides.
    // Besides, the cosine of the largest angle its normal may make with the seed's: its corners
    // come rounded to the file's precision, so a small triangle's normal is only good to about
    // the plane distance over its height; never less than MERGE_ANGLE_DEG, never more than
    // MERGE_ANGLE_MAX_DEG (the plane test bounds the rest), and its twice-area (seeds go largest first).
    let tri: Vec<Option<Triangle>> = faces
        .iter()
        .map(|(rings, _, _)| {
            if rings.len() != 1 || corners(&rings[0], points, tol) != 3 {
                return None;
            }
            let pts: Vec<DVec3> = rings[0].iter().map(|&i| p(i)).collect();
            let n = geom::ring_area_vector2(&pts);
            let longest = (0..pts.len()).map(|k| pts[k].distance(pts[(k + 1) % pts.len()])).fold(0.0, f64::max);
            let thin = n.length() <= plane_tol * longest;
            let height = n.length() / longest.max(f64::MIN_POSITIVE);
            let angle = (plane_tol / height).atan().to_degrees().clamped(MERGE_ANGLE_DEG, MERGE_ANGLE_MAX_DEG);
            (n.length() > 0.0).then(|| Triangle {
                normal: n.normalize(),
                thin,
                cos_tol: angle.to_radians().cos(),
                area2: n.length(),
            })
        })
        .collect();
    let triangles = tri.iter().filter(|t| t.is_some()).count();
    if (triangles as f64) < TRIANGULATED_SHARE * faces.len() as f64 {
        return faces.into_iter().map(|(r, i, s)| (r, i, s, Vec::new())).collect();
    }
    let mut by_edge: HashMap<[u32; 2], Vec<u32>> = HashMap::new();
    for (k, (rings, _, _)) in faces.iter().enumerate() {
        if tri[k].is_none() {
            continue;
        }
        let r = &rings[0];
        for j in 0..r.len() {
            let (a, b) = (r[j], r[(j + 1) % r.len()]);
            by_edge.entry([a.min(b), a.max(b)]).or_default().push(k as u32);
        }
    }
    // Seeds go largest first, so a region's plane is that of its best-measured triangle; ties
    // in input order.
    let mut seeds: Vec<usize> = (0..faces.len()).filter(|&k| tri[k].as_ref().is_some_and(|t| !t.thin)).collect();
    seeds.sort_by(|&a, &b| {
        let area = |k: usize| tri[k].as_ref().map_or(0.0, |t| t.area2);
        area(b).total_cmp(&area(a)).then(a.cmp(&b))
    });
    // For each face: the region's rings if it is a region's first face (by input order), or None
    // when it went into an earlier face's region.
    let mut region_of = vec![u32::MAX; faces.len()];
    let mut result: Vec<Option<Region>> = vec![None; faces.len()];
    for seed in seeds {
        let Some(sn) = tri[seed].as_ref().map(|t| t.normal) else { continue };
        if region_of[seed] != u32::MAX {
            continue;
        }
        let src = &faces[seed].2;
        let sp = p(faces[seed].0[0][0]);
        region_of[seed] = seed as u32;
        // The vertex sets in the region: a sliver's back-to-back copy (a double-sided mesh) has
        // no normal to tell it apart and runs the edge it shares with its twin's neighbour the
        // right way, so it is told by its vertices.
        let corners_of = |k: usize| {
            let mut v = faces[k].0[0].clone();
            v.sort_unstable();
            v
        };
        let mut sets = std::collections::HashSet::from([corners_of(seed)]);
        let mut members = vec![seed as u32];
        let mut stack = vec![seed as u32];
        // The region's signed area vector: its side (an inverted seed faces against it).
        let mut net = tri[seed].as_ref().map_or(DVec3::ZERO, |t| t.normal * t.area2);
        while let Some(k) = stack.pop() {
            let r = &faces[k as usize].0[0];
            for j in 0..r.len() {
                let (a, b) = (r[j], r[(j + 1) % r.len()]);
                let Some(nb) = by_edge.get(&[a.min(b), a.max(b)]) else { continue };
                for &o in nb {
                    let o = o as usize;
                    let Some(t) = &tri[o] else { continue };
                    // Facing the seed's way, or against it (an inverted triangle of a fan).
                    if region_of[o] != u32::MAX
                        || (!t.thin && t.normal.dot(sn).abs() < t.cos_tol)
                        || !same_source(&faces[o].2, src)
                    {
                        continue;
                    }
                    if faces[o].0[0].iter().any(|&v| (p(v) - sp).dot(sn).abs() > plane_tol) {
                        continue;
                    }
                    // Wound the same way: it runs the shared edge the other way round (a sliver's
                    // normal says nothing, and a double-sided mesh's back copy lies on the edge too).
                    if !runs(&faces[o].0[0], b, a) || !sets.insert(corners_of(o)) {
                        continue;
                    }
                    region_of[o] = seed as u32;
                    members.push(o as u32);
                    stack.push(o as u32);
                    net += t.normal * t.area2;
                }
            }
        }
        if members.len() < 2 {
            continue;
        }
        members.sort_unstable();
        if net.dot(sn).abs() < f64::EPSILON * net.length().max(f64::MIN_POSITIVE) {
            members.iter().for_each(|&m| region_of[m as usize] = m);
            continue;
        }
        match boundary(&members, &faces, net.normalize(), points) {
            Some(rings) => {
                // The merged face takes its first triangle's place.
                let first = members[0];
                members.iter().for_each(|&m| region_of[m as usize] = first);
                let inputs = members[1..].iter().map(|&m| faces[m as usize].1).collect();
                result[first as usize] = Some((rings, inputs));
            }
            // The region cannot be one polygon: its triangles stay as they are.
            None => members.iter().for_each(|&m| region_of[m as usize] = m),
        }
    }
    let mut out = Vec::with_capacity(faces.len());
    for (k, (rings, input, source)) in faces.into_iter().enumerate() {
        if region_of[k] != u32::MAX && region_of[k] != k as u32 {
            continue; // merged into an earlier face
        }
        match result[k].take() {
            Some((merged_rings, inputs)) => out.push((merged_rings, input, source, inputs)),
            None => out.push((rings, input, source, Vec::new())),
        }
    }
    out
}

/// Whether the ring has the directed edge `a → b`.
fn runs(ring: &[u32], a: u32, b: u32) -> bool {
    (0..ring.len()).any(|j| ring[j] == a && ring[(j + 1) % ring.len()] == b)
}

fn same_source(a: &FaceSource, b: &FaceSource) -> bool {
    a.object == b.object && a.label == b.label && a.material == b.material
}

/// Corners of a ring: vertices farther than `2·tol` from the segment between their neighbours
/// (a T-junction vertex on a side is not one).
fn corners(ring: &[u32], points: &[DVec3], tol: f64) -> usize {
    let n = ring.len();
    (0..n)
        .filter(|&k| {
            let a = points[ring[(k + n - 1) % n] as usize];
            let b = points[ring[k] as usize];
            let c = points[ring[(k + 1) % n] as usize];
            let ac = c - a;
            let len2 = ac.length_squared();
            if len2 == 0.0 {
                return true;
            }
            let t = ((b - a).dot(ac) / len2).clamped(0.0, 1.0);
            (a + ac * t).distance(b) > 2.0 * tol
        })
        .count()
}

/// The rings of a region: its directed edges whose reverse is not in the region, chained into
/// loops; the one loop turning along `n` is the outer ring, the others (turning against it) holes.
/// `None` when the boundary pinches or there is not exactly one outer loop.
fn boundary(members: &[u32], faces: &[Rings], n: DVec3, points: &[DVec3]) -> Option<Vec<Vec<u32>>> {
    let edges = || {
        members.iter().flat_map(|&m| {
            let r = &faces[m as usize].0[0];
            (0..r.len()).map(move |j| (r[j], r[(j + 1) % r.len()]))
        })
    };
    let mut open: HashMap<(u32, u32), u32> = HashMap::new();
    for (a, b) in edges() {
        match open.get_mut(&(b, a)) {
            Some(c) if *c > 0 => *c -= 1,
            _ => *open.entry((a, b)).or_insert(0) += 1,
        }
    }
    // Boundary edges in the order the region's faces give them (deterministic).
    let mut next: HashMap<u32, u32> = HashMap::new();
    let mut order = Vec::new();
    for (a, b) in edges() {
        if let Some(c) = open.get_mut(&(a, b))
            && *c > 0
        {
            *c -= 1;
            if next.insert(a, b).is_some() {
                return None; // two ways out of `a`: the boundary pinches
            }
            order.push(a);
        }
    }
    let mut seen_in: HashMap<u32, ()> = HashMap::new();
    if next.values().any(|&b| seen_in.insert(b, ()).is_some()) {
        return None;
    }
    let mut done: HashMap<u32, ()> = HashMap::new();
    let mut outer = None;
    let mut holes = Vec::new();
    for start in order {
        if done.contains_key(&start) {
            continue;
        }
        let mut ring = vec![start];
        done.insert(start, ());
        let mut cur = start;
        loop {
            let nx = *next.get(&cur)?;
            if nx == start {
                break;
            }
            if done.insert(nx, ()).is_some() {
                return None;
            }
            ring.push(nx);
            cur = nx;
        }
        if ring.len() < 3 {
            return None;
        }
        let pts: Vec<DVec3> = ring.iter().map(|&i| points[i as usize]).collect();
        if geom::ring_area_vector2(&pts).dot(n) > 0.0 {
            if outer.replace(ring).is_some() {
                return None;
            }
        } else {
            holes.push(ring);
        }
    }
    let mut rings = vec![outer?];
    rings.extend(holes);
    Some(rings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src() -> FaceSource {
        FaceSource::default()
    }

    fn tris(list: &[[u32; 3]]) -> Vec<Rings> {
        list.iter().enumerate().map(|(k, t)| (vec![t.to_vec()], k, src())).collect()
    }

    /// A square with a square hole, triangulated as 8 triangles: one face with one hole.
    #[test]
    fn a_holed_square_merges_into_one_face_with_its_hole() {
        let pts: Vec<DVec3> =
            [[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0], [1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]
                .iter()
                .map(|q| DVec3::new(q[0], q[1], 0.0))
                .collect();
        let t = [[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]];
        let out = merge_triangles(tris(&t), &pts, 1e-6, 1e-5);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].0.len(), 2, "outer ring and hole");
        assert_eq!(out[0].0[0].len(), 4);
        assert_eq!(out[0].0[1].len(), 4);
        assert_eq!(out[0].3, (1..8).collect::<Vec<_>>(), "the other seven triangles' input indices");
    }

    /// Two triangles of a bent quad (2° apart), a back-to-back copy, another semantic surface,
    /// and a quad: nothing of these merges.
    #[test]
    fn only_coplanar_triangles_of_one_source_facing_one_way_merge() {
        let bend = 2f64.to_radians().tan();
        let pts = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, bend / 2f64.sqrt()),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
        ];
        // Vertex 3 is lifted so that (0, 5, 3) meets (0, 1, 5) at a 2° fold along 0–5.
        let folded = tris(&[[0, 1, 5], [0, 5, 3]]);
        assert_eq!(merge_triangles(folded, &pts, 1e-6, 1e-5).len(), 2, "a 2° fold stays two faces");
        let flat = tris(&[[0, 1, 5], [0, 5, 4]]);
        assert_eq!(merge_triangles(flat.clone(), &pts, 1e-6, 1e-5).len(), 1, "a flat quad merges");
        let mut doubled = flat.clone();
        doubled.extend(tris(&[[0, 5, 1], [0, 4, 5]]).into_iter().map(|(r, k, s)| (r, k + 2, s)));
        let out = merge_triangles(doubled, &pts, 1e-6, 1e-5);
        assert_eq!(out.len(), 2, "front and back each merge into their own quad");
        assert!(out.iter().all(|f| f.0[0].len() == 4));
        let mut other = flat.clone();
        other[1].2.label = Some("WindowSurface".into());
        assert_eq!(merge_triangles(other, &pts, 1e-6, 1e-5).len(), 2, "another semantic surface stays apart");
    }

    /// A strip of four unit squares in one plane: the first three triangulated, the last a quad.
    #[test]
    fn quads_never_merge_and_polygon_shells_keep_their_triangles() {
        let pts: Vec<DVec3> =
            (0..5).flat_map(|x| [DVec3::new(x as f64, 0.0, 0.0), DVec3::new(x as f64, 1.0, 0.0)]).collect();
        // Square k has corners 2k, 2k+2, 2k+3, 2k+1.
        let mut faces = tris(&[[0, 2, 3], [0, 3, 1], [2, 4, 5], [2, 5, 3], [4, 6, 7], [4, 7, 5]]);
        faces.push((vec![vec![6, 8, 9, 7]], 6, src()));
        let out = merge_triangles(faces.clone(), &pts, 1e-6, 1e-5);
        assert_eq!(out.len(), 2, "six of seven faces are triangles: they merge, the quad stays");
        assert_eq!((out[0].0[0].len(), out[0].3.len()), (8, 5), "three squares of triangles: one face");
        assert_eq!((out[1].0[0].len(), out[1].1), (4, 6));
        faces.extend((7..9).map(|k| (vec![vec![6, 8, 9, 7]], k, src())));
        assert_eq!(merge_triangles(faces, &pts, 1e-6, 1e-5).len(), 9, "with 6 of 9 faces triangles, none merge");
    }

    /// A small triangle on a square's side whose tip is lifted by half the plane distance (as
    /// rounding to a file's precision does): its normal is 1.4° off, within what its height
    /// allows, so it merges. It comes first in the input, yet the square's triangle seeds (the
    /// largest first) and the merged face takes the first triangle's place.
    #[test]
    fn a_small_triangle_blurred_by_rounding_merges_into_its_plane() {
        let plane_tol = 1e-3;
        let pts = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.5, 1.02, 0.5 * plane_tol),
        ];
        let faces = tris(&[[3, 2, 4], [0, 1, 2], [0, 2, 3]]);
        let out = merge_triangles(faces.clone(), &pts, 1e-6, plane_tol);
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!((out[0].1, out[0].0[0].len(), out[0].3.clone()), (0, 5, vec![1, 2]));
        // Lifted by three plane distances, the tip is off the plane: it stays on its own.
        let mut off = pts.clone();
        off[4].z = 3.0 * plane_tol;
        assert_eq!(merge_triangles(faces, &off, 1e-6, plane_tol).len(), 2);
    }

    /// Issue 41: an L-shaped polygon fanned from each of its corners, as simple exporters
    /// triangulate: fans from some corners have triangles that face the other way (the fan
    /// reaches outside the polygon and back), yet every fan merges back into the L.
    #[test]
    fn a_fan_over_a_concave_polygon_merges_back_into_it() {
        let l = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]];
        let pts: Vec<DVec3> = l.iter().map(|q| DVec3::new(q[0], q[1], 0.0)).collect();
        let mut inverted_fans = 0;
        for apex in 0..6u32 {
            let ring: Vec<u32> = (0..6).map(|k| (apex + k) % 6).collect();
            let fan: Vec<[u32; 3]> = (1..5).map(|k| [ring[0], ring[k], ring[k + 1]]).collect();
            let down = fan.iter().any(|t| {
                let p = t.map(|i| pts[i as usize]);
                (p[1] - p[0]).cross(p[2] - p[0]).z < 0.0
            });
            inverted_fans += usize::from(down);
            let out = merge_triangles(tris(&fan), &pts, 1e-6, 1e-5);
            assert_eq!(out.len(), 1, "fan from {apex}: {out:?}");
            let r = &out[0].0;
            assert_eq!((r.len(), r[0].len()), (1, 6), "fan from {apex}: the L's six corners: {r:?}");
            let area = geom::ring_area_vector2(&r[0].iter().map(|&i| pts[i as usize]).collect::<Vec<_>>());
            assert!((area.z - 6.0).abs() < 1e-9, "fan from {apex}: the L faces up, area 3: {area}");
        }
        assert!(inverted_fans >= 1, "some fans have inverted triangles");
    }

    /// A fan whose side carries a T-junction vertex (four vertices, three corners) still merges.
    #[test]
    fn a_triangle_with_a_t_junction_vertex_is_still_a_triangle() {
        let pts = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(2.0, 2.0, 0.0),
            DVec3::new(0.0, 2.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
        ];
        let faces = tris(&[[0, 2, 3]]).into_iter().chain([(vec![vec![0, 4, 1, 2]], 1, src())]).collect();
        let out = merge_triangles(faces, &pts, 1e-6, 1e-5);
        assert_eq!(out.len(), 1);
        let ring = &out[0].0[0];
        let at = ring.iter().position(|&v| v == 0).unwrap();
        let from0: Vec<u32> = (0..ring.len()).map(|k| ring[(at + k) % ring.len()]).collect();
        assert_eq!(from0, vec![0, 4, 1, 2, 3], "the T-junction vertex stays on the boundary");
    }
}
