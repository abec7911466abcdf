//! The geometric rule baseline: roles from normals, heights and adjacency alone, no learning,
//! so the network's gain is visible. Faces: facing down → floor; up within 5° → flat roof (or
//! floor when low and small, a slab); sloped up → sloped roof; vertical → wall, or window when
//! it is a small rectangle surrounded by coplanar walls, or opening when such a rectangle stands
//! on the ground. Edges: wires standing up → pillar; the free edges of a raised flat slab →
//! railing; else null.

use glam::DVec3;

use crate::graph::Graph;
use crate::roles::RoleTable;
use crate::shell::Shell;

/// Role indices of faces and edges by rules (indices into the role table, by name).
pub fn predict(shell: &Shell, g: &Graph, roles: &RoleTable) -> (Vec<usize>, Vec<usize>) {
    let idx = |n: &str| roles.face_index(n).unwrap_or(0);
    let eidx = |n: &str| roles.edge_index(n).or(roles.null_edge()).unwrap_or(0);
    let (zmin, zmax) = (g.bbox_min.z, g.bbox_max.z);
    let mut faces = Vec::with_capacity(g.faces.len());
    for (i, f) in g.faces.iter().enumerate() {
        let n = f.normal;
        let role = if n.z < -0.9 {
            "floor"
        } else if n.z > 5f64.to_radians().cos() {
            if f.centre.z - zmin < 0.25 * (zmax - zmin) && f.area < 20.0 { "floor" } else { "flat_roof" }
        } else if n.z > 10f64.to_radians().sin() {
            "sloped_roof"
        } else {
            let small = f.area < 6.0 && f.width_u < 3.5 && f.height_v < 3.0;
            let rect = (f.area - f.width_u * f.height_v).abs() < 1e-3 * f.area.max(1.0);
            let coplanar_neighbours = shell.faces[i]
                .edges
                .iter()
                .flat_map(|&e| shell.edges[e as usize].faces.iter())
                .filter(|&&o| o as usize != i)
                .all(|&o| g.faces[o as usize].normal.dot(n) > 0.999);
            if small && rect && coplanar_neighbours {
                let bottom = f.origin.z;
                if bottom - zmin < 0.05 { "opening" } else { "window" }
            } else {
                "empty_wall"
            }
        };
        faces.push(idx(role));
    }
    let floor = idx("floor");
    let edges = shell
        .edges
        .iter()
        .zip(&g.edges)
        .map(|(e, m)| {
            if e.is_wire() && m.direction.dot(DVec3::Z) > 0.9 {
                eidx("pillar")
            } else if e.faces.len() == 1 && faces[e.faces[0] as usize] == floor && m.a.z.min(m.b.z) - zmin > 1.0 {
                eidx("railing")
            } else {
                eidx("null")
            }
        })
        .collect();
    (faces, edges)
}

/// Scores of the baseline on labelled samples.
pub fn evaluate(samples: &[super::data::Sample], roles: &RoleTable) -> super::eval::Scores {
    let (mut pf, mut pe, mut yf, mut ye) = (vec![], vec![], vec![], vec![]);
    for s in samples {
        let (f, e) = predict(&s.shell, &s.graph, roles);
        pf.extend(f);
        pe.extend(e);
        yf.extend(s.y_f.iter().map(|&y| y as usize));
        ye.extend(s.y_e.iter().map(|&y| y as usize));
    }
    super::eval::evaluate(&yf, &pf, &ye, &pe, roles)
}
