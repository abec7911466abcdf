//! The heterogeneous face–edge graph the encoder reads (paper §3.2): per face the normalised
//! features `x_f` and the metric `q_i` (unnormalised, for placing assets later), per edge `x_e`
//! and its metric, plus the face–edge incidence and face–face adjacency of the shell. Pure.
//!
//! Normalisation: lengths are divided by the building scale `s` (the largest extent of the local
//! bounding box), areas by `s²` under a square root, heights are relative (0 at the lowest
//! vertex, 1 at the highest). A few sizes are also given in metres on a log scale (a door is
//! 2.2 m tall in any building). The feature layout is listed in `FACE_FEATURES` / `EDGE_FEATURES`.

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::geom;
use crate::num::Clamp;
use crate::shell::Shell;

/// Names of the face features, in order.
pub const FACE_FEATURES: [&str; 21] = [
    "centre_x",
    "centre_y",
    "centre_z",
    "normal_x",
    "normal_y",
    "normal_z",
    "sqrt_area",
    "rel_height",
    "rel_height_min",
    "rel_height_max",
    "planarity",
    "perimeter",
    "aspect",
    "boundary_edge_share",
    "log_edge_count",
    "width_u",
    "height_v",
    "has_holes",
    "log_width_m",
    "log_height_m",
    "log_z_min_m",
];
/// Names of the edge features, in order.
pub const EDGE_FEATURES: [&str; 17] = [
    "length",
    "dir_x",
    "dir_y",
    "dir_z",
    "verticality",
    "dihedral",
    "convexity",
    "boundary",
    "non_manifold",
    "wire",
    "rel_height",
    "rel_height_min",
    "face_count",
    "mid_x",
    "mid_y",
    "log_length_m",
    "log_z_min_m",
];
pub const FACE_DIM: usize = FACE_FEATURES.len();
pub const EDGE_DIM: usize = EDGE_FEATURES.len();

/// The measured geometry of a face slot, in metres in the building-local frame.
#[derive(Debug, Clone, Serialize)]
pub struct FaceMetric {
    pub centre: DVec3,
    pub normal: DVec3,
    pub area: f64,
    pub perimeter: f64,
    /// Largest distance of a vertex from the face's plane.
    pub planarity: f64,
    /// The slot's 2D frame: `origin + x·u + y·v`; `u` horizontal, `v` up the plane (for horizontal
    /// faces `u` follows the longest edge). The polygon's bounding box starts at (0, 0).
    pub origin: DVec3,
    pub u: DVec3,
    pub v: DVec3,
    pub width_u: f64,
    pub height_v: f64,
    /// Rings in the slot frame, outer first.
    pub polygon: Vec<Vec<DVec2>>,
}

/// The measured geometry of an edge slot.
#[derive(Debug, Clone, Serialize)]
pub struct EdgeMetric {
    pub a: DVec3,
    pub b: DVec3,
    pub length: f64,
    /// Unit direction, sign fixed so that z ≥ 0 (then y ≥ 0, then x ≥ 0).
    pub direction: DVec3,
    /// Largest angle between the normals of its faces, radians (0: coplanar); `None` with < 2 faces.
    pub dihedral: Option<f64>,
    /// With exactly two faces: whether the shell is convex there (a ridge or an outer corner).
    pub convex: Option<bool>,
}

/// The graph of one shell.
#[derive(Debug, Clone)]
pub struct Graph {
    pub scale: f64,
    pub bbox_min: DVec3,
    pub bbox_max: DVec3,
    pub faces: Vec<FaceMetric>,
    pub edges: Vec<EdgeMetric>,
    pub x_f: Vec<[f32; FACE_DIM]>,
    pub x_e: Vec<[f32; EDGE_DIM]>,
    pub incidence: Vec<[u32; 2]>,
    pub adjacency: Vec<[u32; 2]>,
}

impl Graph {
    /// The faces that may line an opening, a reveal, among the `candidate` ones: each shares an
    /// edge with a face `opening` marks (other than itself) and lies within `depth` metres of that
    /// edge, every corner of its outer ring. A recessed window's sill and soffit, its splayed
    /// sides, the slivers of a round window; not a roof whose hole holds a roof window (it reaches
    /// metres from it).
    pub fn reveals(&self, opening: &[bool], candidate: &[bool], depth: f64) -> Vec<bool> {
        let mut out = vec![false; self.faces.len()];
        let marked = |m: &[bool], f: usize| m.get(f).copied().unwrap_or(false);
        // How many opening faces each edge bounds.
        let mut openings_on = vec![0u32; self.edges.len()];
        for &[f, e] in &self.incidence {
            if let Some(n) = openings_on.get_mut(e as usize).filter(|_| marked(opening, f as usize)) {
                *n += 1;
            }
        }
        for &[f, e] in &self.incidence {
            let (f, e) = (f as usize, e as usize);
            let beside = openings_on.get(e).is_some_and(|&n| n > u32::from(marked(opening, f)));
            if out[f] || !beside || !marked(candidate, f) {
                continue;
            }
            let (m, fm) = (&self.edges[e], &self.faces[f]);
            let dir = (m.b - m.a).normalize_or_zero();
            out[f] = fm.polygon.first().is_some_and(|ring| {
                ring.iter().all(|c| (fm.origin + fm.u * c.x + fm.v * c.y - m.a).cross(dir).length() <= depth)
            });
        }
        out
    }
}

pub fn build(shell: &Shell) -> Graph {
    let (lo, hi) = shell.bounds();
    let ext = hi - lo;
    let scale = ext.max_element().max(1e-9);
    let zspan = ext.z.max(1e-9);
    let relh = |z: f64| (z - lo.z) / zspan;
    let vp = |i: u32| shell.vertices[i as usize];

    let faces: Vec<FaceMetric> = shell.faces.iter().map(|f| face_metric(f, &vp)).collect();
    let edges: Vec<EdgeMetric> = shell.edges.iter().map(|e| edge_metric(e, &faces, &vp)).collect();

    let x_f = shell
        .faces
        .iter()
        .zip(&faces)
        .map(|(f, m)| {
            let zs: Vec<f64> = f.rings[0].iter().map(|&i| vp(i).z).collect();
            let zmin = zs.iter().copied().fold(f64::INFINITY, f64::min);
            let zmax = zs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let n_edges = f.edges.len().max(1);
            let boundary = f.edges.iter().filter(|&&e| shell.edges[e as usize].faces.len() != 2).count();
            let (w, h) = (m.width_u, m.height_v);
            let x = [
                m.centre.x / scale,
                m.centre.y / scale,
                m.centre.z / scale,
                m.normal.x,
                m.normal.y,
                m.normal.z,
                m.area.sqrt() / scale,
                relh(m.centre.z),
                relh(zmin),
                relh(zmax),
                m.planarity / m.area.sqrt().max(1e-9),
                m.perimeter / scale,
                if w.max(h) > 0.0 { w.min(h) / w.max(h) } else { 0.0 },
                boundary as f64 / n_edges as f64,
                (1.0 + n_edges as f64).ln() / 64f64.ln(),
                w / scale,
                h / scale,
                f64::from(u8::from(f.rings.len() > 1)),
                log_metres(w),
                log_metres(h),
                log_metres(zmin - lo.z),
            ];
            x.map(|v| v as f32)
        })
        .collect();
    let x_e = shell
        .edges
        .iter()
        .zip(&edges)
        .map(|(e, m)| {
            let mid = (m.a + m.b) * 0.5;
            let x = [
                m.length / scale,
                m.direction.x,
                m.direction.y,
                m.direction.z,
                m.direction.z.abs(),
                m.dihedral.unwrap_or(0.0) / std::f64::consts::PI,
                match m.convex {
                    Some(true) => 1.0,
                    Some(false) => -1.0,
                    None => 0.0,
                },
                f64::from(u8::from(e.is_boundary())),
                f64::from(u8::from(e.is_non_manifold())),
                f64::from(u8::from(e.is_wire())),
                relh(mid.z),
                relh(m.a.z.min(m.b.z)),
                e.faces.len() as f64 / 4.0,
                mid.x / scale,
                mid.y / scale,
                log_metres(m.length),
                log_metres(m.a.z.min(m.b.z) - lo.z),
            ];
            x.map(|v| v as f32)
        })
        .collect();
    Graph {
        scale,
        bbox_min: lo,
        bbox_max: hi,
        faces,
        edges,
        x_f,
        x_e,
        incidence: shell.incidence.clone(),
        adjacency: shell.adjacency.clone(),
    }
}

/// A size in metres on a log scale (0 at 0 m, 1 at 63 m): doors, storeys and bays have
/// absolute sizes that the scale-normalised features lose.
fn log_metres(x: f64) -> f64 {
    (1.0 + x.max(0.0)).ln() / 64f64.ln()
}

fn face_metric(f: &crate::shell::Face, vp: &dyn Fn(u32) -> DVec3) -> FaceMetric {
    let rings: Vec<Vec<DVec3>> = f.rings.iter().map(|r| r.iter().map(|&i| vp(i)).collect()).collect();
    // The shell builder only keeps faces with a positive area, so props exist.
    let (normal, area, centre) = geom::polygon_props(&rings).unwrap_or((DVec3::Z, 0.0, geom::mean(&rings[0])));
    let mut perimeter = 0.0;
    let mut longest = (0.0, None);
    for ring in &rings {
        for k in 0..ring.len() {
            let d = ring[(k + 1) % ring.len()] - ring[k];
            perimeter += d.length();
            if d.length() > longest.0 {
                longest = (d.length(), Some(d));
            }
        }
    }
    let planarity = rings.iter().flatten().map(|p| (*p - centre).dot(normal).abs()).fold(0.0, f64::max);
    let (u, v) = geom::plane_frame(normal, longest.1);
    let flat: Vec<Vec<DVec2>> =
        rings.iter().map(|r| r.iter().map(|p| geom::to_2d(*p, centre, u, v)).collect()).collect();
    let mut min = DVec2::splat(f64::INFINITY);
    let mut max = DVec2::splat(f64::NEG_INFINITY);
    for q in flat.iter().flatten() {
        min = min.min(*q);
        max = max.max(*q);
    }
    let origin = centre + u * min.x + v * min.y;
    let polygon = flat.into_iter().map(|r| r.into_iter().map(|q| q - min).collect()).collect();
    FaceMetric {
        centre,
        normal,
        area,
        perimeter,
        planarity,
        origin,
        u,
        v,
        width_u: max.x - min.x,
        height_v: max.y - min.y,
        polygon,
    }
}

fn edge_metric(e: &crate::shell::Edge, faces: &[FaceMetric], vp: &dyn Fn(u32) -> DVec3) -> EdgeMetric {
    let (a, b) = (vp(e.v[0]), vp(e.v[1]));
    let d = b - a;
    let length = d.length();
    let mut dir = if length > 0.0 { d / length } else { DVec3::X };
    let flip = dir.z < -1e-12 || (dir.z.abs() <= 1e-12 && (dir.y < -1e-12 || (dir.y.abs() <= 1e-12 && dir.x < 0.0)));
    if flip {
        dir = -dir;
    }
    let normals: Vec<DVec3> = e.faces.iter().map(|&f| faces[f as usize].normal).collect();
    let mut dihedral: Option<f64> = None;
    for i in 0..normals.len() {
        for j in i + 1..normals.len() {
            let ang = normals[i].dot(normals[j]).clamped(-1.0, 1.0).acos();
            dihedral = Some(dihedral.map_or(ang, |x: f64| x.max(ang)));
        }
    }
    let convex = (e.faces.len() == 2).then(|| {
        let (f0, f1) = (&faces[e.faces[0] as usize], &faces[e.faces[1] as usize]);
        let mid = (a + b) * 0.5;
        (f1.centre - mid).dot(f0.normal) < 1e-9 * length.max(1.0)
    });
    EdgeMetric { a, b, length, direction: dir, dihedral, convex }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::shell::{FaceSource, RawFace, RawShell, topology::build_shell};

    /// A 4 × 3 m wall with a window recessed 0.2 m behind its hole (sill, soffit and sides
    /// joining them) and a window on the ring of a second hole, in the wall's plane.
    pub(crate) fn wall_with_two_windows() -> Shell {
        let mut p = vec![[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 0.0, 3.0], [0.0, 0.0, 3.0]];
        for y in [0.0, 0.2] {
            p.extend([[1.0, y, 1.0], [2.0, y, 1.0], [2.0, y, 2.0], [1.0, y, 2.0]]); // 4..8, 8..12
        }
        p.extend([[2.5, 0.0, 1.0], [3.5, 0.0, 1.0], [3.5, 0.0, 2.0], [2.5, 0.0, 2.0]]); // 12..16
        let rings: Vec<Vec<Vec<u32>>> = vec![
            vec![vec![0, 1, 2, 3], vec![7, 6, 5, 4], vec![15, 14, 13, 12]], // the wall
            vec![vec![8, 9, 10, 11]],                                       // the recessed window
            vec![vec![4, 5, 9, 8]],                                         // sill
            vec![vec![7, 11, 10, 6]],                                       // soffit
            vec![vec![4, 8, 11, 7]],                                        // left side
            vec![vec![5, 6, 10, 9]],                                        // right side
            vec![vec![12, 13, 14, 15]],                                     // the window in the plane
        ];
        let raw = RawShell {
            positions: p.iter().map(|v| DVec3::from(*v)).collect(),
            faces: rings.into_iter().map(|rings| RawFace { rings, source: FaceSource::default() }).collect(),
            ..Default::default()
        };
        build_shell(raw, 1e-4).unwrap()
    }

    /// The faces joining a recessed window to its hole are its reveals; the wall whose hole a
    /// window fills in its own plane is not (it reaches metres from it), nor the windows.
    #[test]
    fn reveals_line_an_opening_within_their_depth() {
        let g = build(&wall_with_two_windows());
        assert_eq!(g.faces.len(), 7);
        let opening = [false, true, false, false, false, false, true];
        let all = [true; 7];
        assert_eq!(g.reveals(&opening, &all, 0.6), [false, false, true, true, true, true, false]);
        assert_eq!(g.reveals(&opening, &all, 0.1), [false; 7], "a 0.2 m reveal is deeper than 0.1 m");
        assert_eq!(g.reveals(&[false; 7], &all, 0.6), [false; 7], "no opening, no reveal");
        let sill_only = [false, false, true, false, false, false, false];
        assert_eq!(g.reveals(&opening, &sill_only, 0.6), sill_only, "only the candidates are looked at");
    }

    /// A 10 × 6 × 3 box with a gable roof: 5-sided gable walls, two roof slopes.
    pub(crate) fn gable_house() -> Shell {
        let p = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 6.0, 0.0],
            [0.0, 6.0, 0.0],
            [0.0, 0.0, 3.0],
            [10.0, 0.0, 3.0],
            [10.0, 6.0, 3.0],
            [0.0, 6.0, 3.0],
            [0.0, 3.0, 5.0],
            [10.0, 3.0, 5.0],
        ];
        let faces = vec![
            vec![0, 3, 2, 1],    // ground, facing down
            vec![0, 1, 5, 4],    // south wall
            vec![1, 2, 6, 9, 5], // east gable
            vec![2, 3, 7, 6],    // north wall
            vec![3, 0, 4, 8, 7], // west gable
            vec![4, 5, 9, 8],    // south slope
            vec![6, 7, 8, 9],    // north slope
        ];
        let raw = RawShell {
            object: None,
            positions: p.iter().map(|v| DVec3::from(*v)).collect(),
            faces: faces.into_iter().map(|r| RawFace { rings: vec![r], source: FaceSource::default() }).collect(),
            wires: vec![],
            up: None,
            precision: None,
            ..Default::default()
        };
        build_shell(raw, 1e-4).unwrap()
    }

    #[test]
    fn face_features_of_a_gable_house() {
        let s = gable_house();
        let g = build(&s);
        assert_eq!(g.x_f.len(), 7);
        assert_eq!(g.scale, 10.0);
        // South wall: normal −Y, 10 × 3, frame u along +X, v up.
        let w = &g.faces[1];
        assert!((w.normal - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12);
        assert!((w.area - 30.0).abs() < 1e-9);
        assert!((w.width_u - 10.0).abs() < 1e-9 && (w.height_v - 3.0).abs() < 1e-9);
        assert!((w.v - DVec3::Z).length() < 1e-12);
        // Its origin is the lower-left corner seen from outside (the south-west corner).
        assert!((w.origin - (DVec3::new(0.0, 0.0, 0.0) - s.origin)).length() < 1e-9, "{}", w.origin);
        // Gable: 6 wide, 5 tall, area 18 + 6.
        let gable = &g.faces[2];
        assert!((gable.area - 24.0).abs() < 1e-9);
        assert!((gable.width_u - 6.0).abs() < 1e-9 && (gable.height_v - 5.0).abs() < 1e-9);
        // Relative heights: ground 0, slopes between 3/5 and 1.
        assert_eq!(g.x_f[0][7], 0.0);
        assert!(g.x_f[5][8] > 0.59 && g.x_f[5][9] == 1.0);
        // Planar faces have zero planarity residual.
        assert!(g.faces.iter().all(|f| f.planarity < 1e-9));
    }

    #[test]
    fn edge_features_of_a_gable_house() {
        let s = gable_house();
        let g = build(&s);
        assert_eq!(g.edges.len(), 15);
        // The ridge (8–9) is convex, the angle between the slopes' normals is 2·atan(2/3).
        let ridge = s.edges.iter().position(|e| e.v == [8, 9]).unwrap();
        let m = &g.edges[ridge];
        assert_eq!(m.convex, Some(true));
        assert!((m.dihedral.unwrap() - 2.0 * (2.0f64 / 3.0).atan()).abs() < 1e-9);
        assert!((m.length - 10.0).abs() < 1e-12);
        // Wall corners are vertical and at 90°.
        let corner = s.edges.iter().position(|e| e.v == [1, 5]).unwrap();
        assert!((g.edges[corner].dihedral.unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert_eq!(g.x_e[corner][4], 1.0);
        assert!(g.x_f.iter().flatten().chain(g.x_e.iter().flatten()).all(|v| v.is_finite()));
    }
}
