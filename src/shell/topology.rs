//! From a [`RawShell`] to a [`Shell`]: local frame, welding, degenerate faces, T-junctions,
//! triangles merged back into polygons (`shell::merge`), back-to-back copies (`shell::sides`),
//! edges, incidence and adjacency. Pure: no I/O.
//!
//! Numbering (stable as long as the input does not change):
//! - vertices: welded representatives in the order of their first input index;
//! - faces: the kept faces in input order;
//! - edges: in order of first appearance walking the faces by id, each face's outer ring then its
//!   holes, each ring from its first vertex; wire edges (OBJ `l`) after all face edges, in file order.

use rustc_hash::FxHashMap;

use glam::DVec3;

use super::{DroppedFace, Edge, Face, RawShell, Shell, limits};
use crate::error::LoadErrorKind;
use crate::geom;

/// Corners of triangles merged into one polygon lie within this many weld tolerances of the
/// first triangle's plane.
const MERGE_PLANE_RELATIVE: f64 = 10.0;

/// Build the welded, numbered shell. `weld_relative` × the bounding-box diagonal is the distance
/// under which two vertices become one.
pub fn build_shell(raw: RawShell, weld_relative: f64) -> Result<Shell, LoadErrorKind> {
    if raw.faces.len() > limits::MAX_FACES {
        return Err(LoadErrorKind::TooLarge {
            what: "faces in one shell",
            value: raw.faces.len(),
            limit: limits::MAX_FACES,
        });
    }
    let n_pos = raw.positions.len();
    let mut used = vec![false; n_pos];
    for ring in raw.faces.iter().flat_map(|f| f.rings.iter()).chain(raw.wires.iter()) {
        if ring.len() > limits::MAX_RING_VERTICES {
            return Err(LoadErrorKind::TooLarge {
                what: "vertices in one face",
                value: ring.len(),
                limit: limits::MAX_RING_VERTICES,
            });
        }
        for &i in ring {
            let Some(u) = used.get_mut(i as usize) else {
                return Err(LoadErrorKind::IndexOutOfRange { index: i as i64, count: n_pos, what: "vertices" });
            };
            *u = true;
        }
    }
    if raw.faces.is_empty() && raw.wires.is_empty() {
        return Err(LoadErrorKind::NoFaces(String::new()));
    }

    let origin = local_origin(&raw, &used);
    let local: Vec<DVec3> = raw.positions.iter().map(|p| *p - origin).collect();
    let (lo, hi) = super::bounds(local.iter().zip(&used).filter(|(_, u)| **u).map(|(p, _)| *p));
    let size = (hi - lo).length();
    let tol = (weld_relative * size).max(raw.precision.unwrap_or(0.0)).max(1e-9);

    // Weld: map every used input vertex to a representative input vertex.
    let rep = weld(&local, &used, tol);

    // Faces: map rings to representatives, clean, drop degenerate ones.
    let mut faces: Vec<(Vec<Vec<u32>>, usize, super::FaceSource)> = Vec::new();
    let mut dropped = Vec::new();
    for (input_index, f) in raw.faces.into_iter().enumerate() {
        let mut rings = Vec::with_capacity(f.rings.len());
        let mut reason = None;
        for (k, ring) in f.rings.iter().enumerate() {
            let r = clean_ring(ring.iter().map(|&i| rep[i as usize]));
            if r.len() < 3 {
                if k == 0 {
                    reason = Some("fewer than 3 distinct vertices".to_string());
                    break;
                }
                tracing::warn!("face {input_index}: hole {k} has fewer than 3 distinct vertices, dropped");
                continue;
            }
            rings.push(r);
        }
        if reason.is_none() && !has_area(&rings, &local, tol) {
            reason = Some("zero area".to_string());
        }
        match reason {
            Some(reason) => dropped.push(DroppedFace { input_index, reason, source: f.source, merged: Vec::new() }),
            None => faces.push((rings, input_index, f.source)),
        }
    }
    let mut wires: Vec<Vec<u32>> = raw
        .wires
        .iter()
        .map(|w| {
            let mut out: Vec<u32> = Vec::with_capacity(w.len());
            for &i in w {
                let r = rep[i as usize];
                if out.last() != Some(&r) {
                    out.push(r);
                }
            }
            out
        })
        .filter(|w| w.len() >= 2)
        .collect();
    if faces.is_empty() && wires.is_empty() {
        return Err(LoadErrorKind::NoFaces(format!(" left after dropping {} degenerate face(s)", dropped.len())));
    }

    // T-junctions: insert vertices lying on a ring segment into that segment.
    let mut in_use = vec![false; n_pos];
    for i in faces.iter().flat_map(|f| f.0.iter().flatten()).chain(wires.iter().flatten()) {
        in_use[*i as usize] = true;
    }
    let mut rings: Vec<&mut Vec<u32>> = faces.iter_mut().flat_map(|f| f.0.iter_mut()).collect();
    let splits = split_tjunctions(&local, &in_use, &mut rings, &mut wires, tol);

    // A face left without area once its T-junctions are split (a collinear triangle whose middle
    // vertex went into its long side) only repeats its neighbours' edges: it goes. So does a
    // needle no wider than the weld tolerance (a triangulation's sliver along its polygon's
    // side, its middle vertex off the line by a rounding; `shell::merge` counts no corner on it
    // either): it lies on its neighbours' edges.
    let mut kept = Vec::with_capacity(faces.len());
    for (rings, input_index, source) in faces {
        if has_area(&rings, &local, tol) && wider_than(&rings[0], &local, tol) {
            kept.push((rings, input_index, source));
        } else {
            let reason = "no area once its T-junctions are split".into();
            dropped.push(DroppedFace { input_index, reason, source, merged: Vec::new() });
        }
    }

    // Triangles back to the planar polygons they were cut from (`shell::merge`).
    let faces = super::merge::merge_triangles(kept, &local, tol, MERGE_PLANE_RELATIVE * tol);

    // A double-sided mesh's back-to-back copies: the one facing out stays (`shell::sides`).
    let verdict = super::sides::copies(&faces, &local);
    let input_of: Vec<usize> = faces.iter().map(|f| f.1).collect();
    let mut faces_kept = Vec::with_capacity(faces.len());
    for (f, v) in faces.into_iter().zip(verdict) {
        match v {
            None => faces_kept.push(f),
            Some((other, reversed)) => dropped.push(DroppedFace {
                input_index: f.1,
                reason: if reversed {
                    format!("back-to-back copy of input face {}, which faces out", input_of[other])
                } else {
                    format!("repeats input face {}", input_of[other])
                },
                source: f.2,
                merged: f.3,
            }),
        }
    }
    dropped.sort_by_key(|d| d.input_index);
    let faces = faces_kept;
    if faces.is_empty() && wires.is_empty() {
        return Err(LoadErrorKind::NoFaces(format!(" left after dropping {} degenerate face(s)", dropped.len())));
    }
    let mut in_use = vec![false; n_pos];
    for i in faces.iter().flat_map(|f| f.0.iter().flatten()).chain(wires.iter().flatten()) {
        in_use[*i as usize] = true;
    }

    // Compact vertex numbering in input order.
    let mut new_id = vec![u32::MAX; n_pos];
    let mut vertices = Vec::new();
    let mut input_vertex = Vec::new();
    for i in 0..n_pos {
        if in_use[i] {
            new_id[i] = vertices.len() as u32;
            vertices.push(local[i]);
            input_vertex.push(i as u32);
        }
    }
    let renum = |r: &mut Vec<u32>| r.iter_mut().for_each(|i| *i = new_id[*i as usize]);

    // Edges, in the documented order.
    let mut edge_of: FxHashMap<[u32; 2], u32> = FxHashMap::default();
    let mut edges: Vec<Edge> = Vec::new();
    let mut out_faces = Vec::with_capacity(faces.len());
    let mut incidence = Vec::new();
    for (fid, (mut rings, input_index, source, merged)) in faces.into_iter().enumerate() {
        rings.iter_mut().for_each(renum);
        let mut fedges: Vec<u32> = Vec::new();
        for ring in &rings {
            for k in 0..ring.len() {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                let key = [a.min(b), a.max(b)];
                let e = *edge_of.entry(key).or_insert_with(|| {
                    edges.push(Edge { v: key, faces: Vec::new() });
                    (edges.len() - 1) as u32
                });
                let fid = fid as u32;
                if edges[e as usize].faces.last() != Some(&fid) {
                    edges[e as usize].faces.push(fid);
                    fedges.push(e);
                    incidence.push([fid, e]);
                }
            }
        }
        out_faces.push(Face { rings, edges: fedges, input_index, source, merged });
    }
    for mut w in wires {
        renum(&mut w);
        for pair in w.windows(2) {
            let key = [pair[0].min(pair[1]), pair[0].max(pair[1])];
            edge_of.entry(key).or_insert_with(|| {
                edges.push(Edge { v: key, faces: Vec::new() });
                (edges.len() - 1) as u32
            });
        }
    }
    let mut adjacency = Vec::new();
    for e in &edges {
        for (i, &a) in e.faces.iter().enumerate() {
            for &b in &e.faces[i + 1..] {
                adjacency.push([a.min(b), a.max(b)]);
            }
        }
    }
    adjacency.sort_unstable();
    adjacency.dedup();

    Ok(Shell {
        object: raw.object,
        origin,
        vertices,
        input_vertex,
        faces: out_faces,
        edges,
        incidence,
        adjacency,
        dropped,
        weld_tolerance: tol,
        tjunction_splits: splits,
        up: raw.up,
        provenance: raw.provenance,
    })
}

/// Whether a face's rings (indices into `points`) enclose more than `tol²`.
/// Whether a ring is wider than `tol` across: twice its area over its length (its bounding box's
/// diagonal; for a sliver triangle, about its least height).
fn wider_than(ring: &[u32], points: &[DVec3], tol: f64) -> bool {
    let pts: Vec<DVec3> = ring.iter().map(|&i| points[i as usize]).collect();
    let (lo, hi) = super::bounds(pts.iter().copied());
    geom::ring_area_vector2(&pts).length() > tol * lo.distance(hi)
}

fn has_area(rings: &[Vec<u32>], points: &[DVec3], tol: f64) -> bool {
    let pts: Vec<Vec<DVec3>> = rings.iter().map(|r| r.iter().map(|&i| points[i as usize]).collect()).collect();
    geom::polygon_props(&pts).is_some_and(|(_, area, _)| area > tol * tol)
}

/// The building-local origin: the area-weighted centroid of the downward-facing faces (the
/// footprint) in XY, else of the upward-facing ones, else the XY bounding-box centre; Z at the
/// lowest vertex. Computed relative to a used vertex so georeferenced coordinates keep precision.
fn local_origin(raw: &RawShell, used: &[bool]) -> DVec3 {
    let Some(anchor) = raw.positions.iter().zip(used).find(|(_, u)| **u).map(|(p, _)| *p) else {
        return DVec3::ZERO;
    };
    let (lo, hi) = super::bounds(raw.positions.iter().zip(used).filter(|(_, u)| **u).map(|(p, _)| *p - anchor));
    let mut down = (0.0, DVec3::ZERO);
    let mut up = (0.0, DVec3::ZERO);
    for f in &raw.faces {
        let rings: Vec<Vec<DVec3>> = f
            .rings
            .iter()
            .map(|r| r.iter().filter_map(|&i| raw.positions.get(i as usize)).map(|p| *p - anchor).collect())
            .collect();
        if let Some((n, a, c)) = geom::polygon_props(&rings) {
            let projected = a * n.z.abs();
            if n.z < -0.5 {
                down.0 += projected;
                down.1 += projected * c;
            } else if n.z > 0.5 {
                up.0 += projected;
                up.1 += projected * c;
            }
        }
    }
    let c = if down.0 > 0.0 {
        down.1 / down.0
    } else if up.0 > 0.0 {
        up.1 / up.0
    } else {
        (lo + hi) * 0.5
    };
    anchor + DVec3::new(c.x, c.y, lo.z)
}

/// Map each used vertex to the first earlier used vertex within `tol` (grid hashing over the 27
/// neighbouring cells), else to itself. Deterministic: representatives are visited in input order.
pub(crate) fn weld(points: &[DVec3], used: &[bool], tol: f64) -> Vec<u32> {
    let mut rep: Vec<u32> = (0..points.len() as u32).collect();
    let cell = |p: DVec3| -> [i64; 3] {
        let q = (p / tol).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    let mut grid: FxHashMap<[i64; 3], Vec<u32>> = FxHashMap::default();
    let tol2 = tol * tol;
    for (i, p) in points.iter().enumerate() {
        if !used[i] {
            continue;
        }
        let c = cell(*p);
        let mut found = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        for &j in list {
                            if points[j as usize].distance_squared(*p) <= tol2 && found.is_none_or(|f| j < f) {
                                found = Some(j);
                            }
                        }
                    }
                }
            }
        }
        match found {
            Some(j) => rep[i] = j,
            None => grid.entry(c).or_default().push(i as u32),
        }
    }
    rep
}

/// Drop consecutive repeats (cyclically) from a ring.
fn clean_ring(ring: impl Iterator<Item = u32>) -> Vec<u32> {
    let mut out: Vec<u32> = Vec::new();
    for i in ring {
        if out.last() != Some(&i) {
            out.push(i);
        }
    }
    while out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    out
}

/// The used vertices in an R-tree (rstar, geo's own): a segment's box grown by `tol` holds the
/// few that can lie on it, whatever its direction. (Lists sorted along each axis, as before,
/// scanned every vertex in a slab across the whole building along the segment's main axis: the
/// 14,000 segments of a partitioned block took 40 ms.)
struct PointIndex {
    tree: rstar::RTree<rstar::primitives::GeomWithData<[f64; 3], u32>>,
}

impl PointIndex {
    fn new(points: &[DVec3], in_use: &[bool]) -> Self {
        let items = points
            .iter()
            .enumerate()
            .filter(|(i, _)| in_use[*i])
            .map(|(i, p)| rstar::primitives::GeomWithData::new(p.to_array(), i as u32))
            .collect();
        PointIndex { tree: rstar::RTree::bulk_load(items) }
    }

    /// Used vertices strictly inside segment a–b (farther than `tol` from both ends, within `tol`
    /// of the line), sorted from a to b.
    fn on_segment(&self, points: &[DVec3], a: u32, b: u32, tol: f64) -> Vec<u32> {
        let (pa, pb) = (points[a as usize], points[b as usize]);
        let d = pb - pa;
        let len2 = d.length_squared();
        if len2 <= 4.0 * tol * tol {
            return Vec::new();
        }
        let len = len2.sqrt();
        let (lo, hi) = (pa.min(pb) - DVec3::splat(tol), pa.max(pb) + DVec3::splat(tol));
        let mut hits: Vec<(f64, u32)> = Vec::new();
        for item in self.tree.locate_in_envelope(rstar::AABB::from_corners(lo.to_array(), hi.to_array())) {
            let (pc, c) = (DVec3::from_array(*item.geom()), item.data);
            if c == a || c == b {
                continue;
            }
            let t = (pc - pa).dot(d) / len2;
            if t * len <= tol || (1.0 - t) * len <= tol {
                continue;
            }
            if (pa + d * t).distance_squared(pc) <= tol * tol {
                hits.push((t, c));
            }
        }
        hits.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        hits.dedup_by_key(|h| h.1);
        hits.into_iter().map(|h| h.1).collect()
    }
}

/// Insert every vertex of `in_use` that lies on a segment of a closed ring or an open polyline
/// (farther than `tol` from its ends, within `tol` of it) into that segment, in order along it.
/// Returns the number of insertions.
pub fn split_tjunctions(
    points: &[DVec3],
    in_use: &[bool],
    rings: &mut [&mut Vec<u32>],
    lines: &mut [Vec<u32>],
    tol: f64,
) -> usize {
    let index = PointIndex::new(points, in_use);
    let mut splits = 0;
    for ring in rings.iter_mut() {
        splits += split_ring(ring, points, &index, tol, true);
    }
    for line in lines.iter_mut() {
        splits += split_ring(line, points, &index, tol, false);
    }
    splits
}

/// Insert T-junction vertices into every segment of a ring (closed) or polyline (open).
/// Returns the number of vertices inserted.
fn split_ring(ring: &mut Vec<u32>, points: &[DVec3], index: &PointIndex, tol: f64, closed: bool) -> usize {
    let n = ring.len();
    let segs = if closed { n } else { n.saturating_sub(1) };
    let mut out = Vec::with_capacity(n);
    let mut added = 0;
    for k in 0..n {
        out.push(ring[k]);
        if k < segs {
            let inner = index.on_segment(points, ring[k], ring[(k + 1) % n], tol);
            added += inner.len();
            out.extend(inner);
        }
    }
    *ring = out;
    added
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shell::{FaceSource, RawFace};

    fn raw(positions: Vec<[f64; 3]>, faces: Vec<Vec<u32>>) -> RawShell {
        RawShell {
            object: Some("t".into()),
            positions: positions.into_iter().map(DVec3::from).collect(),
            faces: faces.into_iter().map(|r| RawFace { rings: vec![r], source: FaceSource::default() }).collect(),
            wires: vec![],
            up: None,
            precision: None,
            ..Default::default()
        }
    }

    /// A unit cube as a polygon soup: 24 vertices, none shared; copy `k` of a corner is moved by
    /// `k × jitter` along (1, −1, 1), so copies are at least `jitter·√3` apart.
    fn cube_soup(jitter: f64) -> RawShell {
        let quads = [
            [[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 0]],
            [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
            [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]],
            [[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 0, 1]],
            [[1, 1, 0], [0, 1, 0], [0, 1, 1], [1, 1, 1]],
            [[0, 1, 0], [0, 0, 0], [0, 0, 1], [0, 1, 1]],
        ];
        let mut pos = Vec::new();
        let mut faces = Vec::new();
        for (qi, q) in quads.iter().enumerate() {
            let mut ring = Vec::new();
            for (vi, v) in q.iter().enumerate() {
                let j = jitter * (qi * 4 + vi) as f64;
                pos.push([v[0] as f64 + j, v[1] as f64 - j, v[2] as f64 + j]);
                ring.push(pos.len() as u32 - 1);
            }
            faces.push(ring);
        }
        raw(pos, faces)
    }

    #[test]
    fn welding_a_soup_gives_a_closed_cube() {
        let s = build_shell(cube_soup(1e-7), 1e-4).unwrap();
        assert_eq!(s.vertices.len(), 8);
        assert_eq!(s.faces.len(), 6);
        assert_eq!(s.edges.len(), 12);
        assert_eq!(s.incidence.len(), 24);
        assert_eq!(s.adjacency.len(), 12);
        assert!(s.edges.iter().all(|e| e.faces.len() == 2));
        // Euler characteristic of a sphere.
        assert_eq!(s.vertices.len() as i64 - s.edges.len() as i64 + s.faces.len() as i64, 2);
    }

    #[test]
    fn welding_respects_the_tolerance() {
        // Jitter larger than the tolerance: nothing welds, every edge is a boundary edge.
        let s = build_shell(cube_soup(1e-3), 1e-4).unwrap();
        assert_eq!(s.vertices.len(), 24);
        assert!(s.edges.iter().all(|e| e.is_boundary()));
        // A looser tolerance (3% of the diagonal, > the 0.04 spread of the copies) welds it again.
        let s = build_shell(cube_soup(1e-3), 3e-2).unwrap();
        assert_eq!(s.vertices.len(), 8);
    }

    #[test]
    fn local_frame_is_footprint_centroid_on_the_ground() {
        let mut r = cube_soup(0.0);
        for p in &mut r.positions {
            *p += DVec3::new(100_000.0, 400_000.0, 5.0);
        }
        let s = build_shell(r, 1e-4).unwrap();
        assert!((s.origin - DVec3::new(100_000.5, 400_000.5, 5.0)).length() < 1e-9, "{}", s.origin);
        let (lo, hi) = s.bounds();
        assert!((lo - DVec3::new(-0.5, -0.5, 0.0)).length() < 1e-9);
        assert!((hi - DVec3::new(0.5, 0.5, 1.0)).length() < 1e-9);
    }

    #[test]
    fn tjunctions_are_split_so_neighbours_share_edges() {
        // A wall 0..2 whose top edge is one segment, with two roof-ish faces above meeting at x=1.
        let pos = vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 0.0, 1.0],
            [0.0, 0.0, 1.0], // wall 0-3
            [1.0, 0.0, 1.0],
            [0.0, 0.0, 2.0],
            [1.0, 0.0, 2.0],
            [2.0, 0.0, 2.0], // 4 is on the wall's top edge
        ];
        let faces = vec![vec![0, 1, 2, 3], vec![3, 4, 6, 5], vec![4, 2, 7, 6]];
        let s = build_shell(raw(pos, faces), 1e-4).unwrap();
        assert_eq!(s.tjunction_splits, 1);
        assert_eq!(s.faces[0].rings[0].len(), 5, "the wall ring gains the T vertex");
        // Wall shares one edge with each upper face.
        assert!(s.adjacency.contains(&[0, 1]) && s.adjacency.contains(&[0, 2]) && s.adjacency.contains(&[1, 2]));
        let shared = s.edges.iter().filter(|e| e.faces.len() == 2).count();
        assert_eq!(shared, 3);
    }

    /// A triangulation's needle along a square's side (its tip off the side by a rounding, far
    /// less than the weld tolerance but with area): it goes, the square stays whole.
    #[test]
    fn a_needle_along_a_side_is_dropped() {
        let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 1.0 + 1e-5, 0.0]];
        let s = build_shell(raw(pos, vec![vec![0, 1, 2, 3], vec![3, 2, 4]]), 1e-4).unwrap();
        assert_eq!(s.faces.len(), 1);
        assert_eq!(s.dropped.iter().map(|d| d.input_index).collect::<Vec<_>>(), vec![1]);
    }

    /// The T-junction vertex of the test above rounded to a millimetre grid lies 0.7 mm off the
    /// wall's top: beyond a 3 m shell's relative tolerance, within the file's precision.
    #[test]
    fn the_weld_tolerance_is_never_below_the_files_precision() {
        let pos = vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0007],
            [0.0, 0.0, 2.0],
            [1.0, 0.0, 2.0],
            [2.0, 0.0, 2.0],
        ];
        let faces = vec![vec![0, 1, 2, 3], vec![3, 4, 6, 5], vec![4, 2, 7, 6]];
        let s = build_shell(raw(pos.clone(), faces.clone()), 1e-4).unwrap();
        assert_eq!(s.tjunction_splits, 0);
        let s = build_shell(RawShell { precision: Some(0.001), ..raw(pos, faces) }, 1e-4).unwrap();
        assert_eq!((s.tjunction_splits, s.weld_tolerance), (1, 0.001));
    }

    #[test]
    fn degenerate_faces_are_dropped_and_named() {
        let pos = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 0.0], [0.5, 0.0, 0.0]];
        let faces = vec![vec![0, 1, 2], vec![0, 1, 1], vec![0, 4, 1, 3]];
        let s = build_shell(raw(pos, faces), 1e-4).unwrap();
        assert_eq!(s.faces.len(), 1);
        assert_eq!(s.dropped.len(), 2);
        assert_eq!(s.dropped[0].input_index, 1);
        assert_eq!(s.dropped[0].reason, "fewer than 3 distinct vertices");
        assert_eq!(s.dropped[1].input_index, 2);
        assert_eq!(s.dropped[1].reason, "zero area");
    }

    #[test]
    fn edge_ids_follow_face_order() {
        let s = build_shell(cube_soup(0.0), 1e-4).unwrap();
        // The first face's outer ring gives edges 0..4, in ring order.
        assert_eq!(s.faces[0].edges, vec![0, 1, 2, 3]);
        let r = &s.faces[0].rings[0];
        for k in 0..4 {
            let (a, b) = (r[k], r[(k + 1) % 4]);
            assert_eq!(s.edges[k].v, [a.min(b), a.max(b)]);
        }
        // Building twice gives identical numbering.
        let t = build_shell(cube_soup(0.0), 1e-4).unwrap();
        assert_eq!(s.edges.iter().map(|e| e.v).collect::<Vec<_>>(), t.edges.iter().map(|e| e.v).collect::<Vec<_>>());
    }

    #[test]
    fn wires_and_non_manifold_edges_are_flagged() {
        // Three faces on one edge (0,1) plus a wire from 0 up (no two of them coplanar, so they
        // are not merged).
        let pos =
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.5], [0.0, 0.0, 1.0], [0.0, 0.0, 3.0]];
        let mut r = raw(pos, vec![vec![0, 1, 2], vec![1, 0, 3], vec![0, 1, 4]]);
        r.wires.push(vec![4, 5]);
        let s = build_shell(r, 1e-4).unwrap();
        assert_eq!(s.edges.iter().filter(|e| e.is_non_manifold()).count(), 1);
        assert_eq!(s.edges.iter().filter(|e| e.is_wire()).count(), 1);
        assert!(s.edges.last().unwrap().is_wire(), "wires are numbered after face edges");
    }

    #[test]
    fn an_out_of_range_index_is_an_error() {
        let r = raw(vec![[0.0; 3], [1.0, 0.0, 0.0]], vec![vec![0, 1, 7]]);
        assert!(matches!(build_shell(r, 1e-4), Err(LoadErrorKind::IndexOutOfRange { index: 7, .. })));
    }
}
