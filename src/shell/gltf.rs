//! glTF 2.0 (`.gltf` with its buffers, or `.glb`) through the `gltf` crate. Node transforms are
//! applied, Y-up is turned Z-up, and triangles are merged back into planar polygons: connected
//! triangles (across edges shared by exactly two of them) whose normals lie within an angle of
//! the region's first triangle and whose corners lie within a distance of its plane. Each
//! region's boundary loops become one face: the largest the outer ring, the others holes.
//! One file is one shell; `--object` keeps the triangles of one node name.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use glam::{DMat4, DVec3};

use super::{FaceSource, LoadOptions, RawFace, RawShell, check_finite, limits, topology::weld};
use crate::error::{LoadError, LoadErrorKind};
use crate::geom;

fn malformed(message: impl Into<String>) -> LoadErrorKind {
    LoadErrorKind::Malformed { format: "glTF", message: message.into() }
}

/// Triangles in world coordinates (Z up), each with the name of the node it came from.
struct Soup {
    positions: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    node_of: Vec<u32>,
    node_names: Vec<String>,
}

pub fn parse(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let err = |k| LoadError::new(path, None, k);
    let doc = gltf::Gltf::from_slice(bytes).map_err(|e| err(malformed(e.to_string())))?;
    let base = path.parent();
    let buffers = gltf::import_buffers(&doc.document, base, doc.blob.clone())
        .map_err(|e| err(malformed(format!("buffers: {e}"))))?;
    let mut soup = Soup { positions: Vec::new(), triangles: Vec::new(), node_of: Vec::new(), node_names: Vec::new() };
    let scene = doc.document.default_scene().or_else(|| doc.document.scenes().next());
    let Some(scene) = scene else { return Err(err(LoadErrorKind::NoFaces(": the file has no scene".into()))) };
    // glTF is Y-up; proxybuild is Z-up: (x, y, z) → (x, −z, y).
    let y_to_z =
        DMat4::from_cols_array(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let mut walk = Walk { path, buffers: &buffers, opts, soup: &mut soup };
    for node in scene.nodes() {
        visit(&mut walk, &node, y_to_z, 0)?;
    }
    if let Some(w) = &opts.object
        && soup.triangles.is_empty()
    {
        let names: Vec<&str> = doc.document.nodes().filter_map(|n| n.name()).collect();
        return Err(err(LoadErrorKind::UnknownObject { wanted: w.clone(), hint: super::object_hint(w, &names) }));
    }
    if soup.triangles.is_empty() {
        return Err(err(LoadErrorKind::NoFaces(": the scene has no triangles".into())));
    }
    let faces = merge_coplanar(&soup, opts.weld_relative, opts.merge_angle_deg);
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    Ok(vec![RawShell { object: opts.object.clone().or(stem), positions: soup.positions, faces, wires: Vec::new() }])
}

/// A walk over a scene's node tree, gathering every kept node's triangles into `soup`.
struct Walk<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    opts: &'a LoadOptions,
    soup: &'a mut Soup,
}

/// Adds `node` (under the transform `parent`) and its children to the walk's soup.
fn visit(walk: &mut Walk, node: &gltf::Node, parent: DMat4, depth: usize) -> Result<(), LoadError> {
    let (path, buffers, opts) = (walk.path, walk.buffers, walk.opts);
    let soup = &mut *walk.soup;
    if depth > 256 {
        return Err(LoadError::new(path, None, malformed("node hierarchy deeper than 256 (a cycle?)")));
    }
    let m = node.transform().matrix();
    let local = DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)));
    let world = parent * local;
    let name = node.name().map(str::to_string).unwrap_or_else(|| format!("node{}", node.index()));
    let keep = opts.object.as_ref().is_none_or(|w| *w == name);
    if let (Some(mesh), true) = (node.mesh(), keep) {
        let node_id = soup.node_names.len() as u32;
        soup.node_names.push(name.clone());
        for prim in mesh.primitives() {
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(pos) = reader.read_positions() else { continue };
            let base = soup.positions.len() as u32;
            let at = |k| LoadError::new(path, Some(crate::error::Location::Object(name.clone())), k);
            for p in pos {
                let q = world.transform_point3(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                soup.positions.push(check_finite(q, path, Some(crate::error::Location::Object(name.clone())))?);
            }
            let n = soup.positions.len() as u32 - base;
            if soup.positions.len() > limits::MAX_VERTICES {
                return Err(at(LoadErrorKind::TooLarge {
                    what: "vertices",
                    value: soup.positions.len(),
                    limit: limits::MAX_VERTICES,
                }));
            }
            let idx: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n).collect(),
            };
            if let Some(&bad) = idx.iter().find(|&&i| i >= n) {
                return Err(at(LoadErrorKind::IndexOutOfRange {
                    index: bad as i64,
                    count: n as usize,
                    what: "vertices in the primitive",
                }));
            }
            let tris: Vec<[u32; 3]> = match prim.mode() {
                gltf::mesh::Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
                gltf::mesh::Mode::TriangleStrip => {
                    (2..idx.len())
                        .map(|k| {
                            if k % 2 == 0 { [idx[k - 2], idx[k - 1], idx[k]] } else { [idx[k - 1], idx[k - 2], idx[k]] }
                        })
                        .collect()
                }
                gltf::mesh::Mode::TriangleFan => (2..idx.len()).map(|k| [idx[0], idx[k - 1], idx[k]]).collect(),
                other => {
                    tracing::warn!("{}: node '{name}': primitive mode {other:?} has no faces, skipped", path.display());
                    continue;
                }
            };
            // A mirroring transform flips winding; keep normals outward.
            let flip = world.determinant() < 0.0;
            for t in tris {
                let t = if flip { [t[0], t[2], t[1]] } else { t };
                soup.triangles.push(t.map(|i| i + base));
                soup.node_of.push(node_id);
            }
            if soup.triangles.len() > limits::MAX_FACES {
                return Err(at(LoadErrorKind::TooLarge {
                    what: "triangles",
                    value: soup.triangles.len(),
                    limit: limits::MAX_FACES,
                }));
            }
        }
    }
    for child in node.children() {
        visit(walk, &child, world, depth + 1)?;
    }
    Ok(())
}

/// Merge connected, coplanar triangles into polygons with holes.
fn merge_coplanar(soup: &Soup, weld_relative: f64, angle_deg: f64) -> Vec<RawFace> {
    let used = vec![true; soup.positions.len()];
    let (lo, hi) = super::bounds(soup.positions.iter().copied());
    let size = (hi - lo).length();
    let tol = (weld_relative * size).max(1e-9);
    // Weld relative to the centre so large coordinates keep precision.
    let centre = (lo + hi) * 0.5;
    let local: Vec<DVec3> = soup.positions.iter().map(|p| *p - centre).collect();
    let rep = weld(&local, &used, tol);
    let p = |i: u32| local[i as usize];

    // Non-degenerate triangles on representative vertices.
    let mut tris: Vec<([u32; 3], DVec3, u32)> = Vec::new();
    for (t, node) in soup.triangles.iter().zip(&soup.node_of) {
        let t = t.map(|i| rep[i as usize]);
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            continue;
        }
        let n = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
        if n.length() <= tol * tol {
            continue;
        }
        tris.push((t, n.normalize(), *node));
    }
    let mut by_edge: HashMap<[u32; 2], Vec<u32>> = HashMap::new();
    for (k, (t, _, _)) in tris.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            by_edge.entry([a.min(b), a.max(b)]).or_default().push(k as u32);
        }
    }
    let cos_tol = angle_deg.to_radians().cos();
    let dist_tol = tol * 10.0;
    let mut region = vec![u32::MAX; tris.len()];
    let mut faces = Vec::new();
    for seed in 0..tris.len() {
        if region[seed] != u32::MAX {
            continue;
        }
        let rid = faces.len() as u32;
        let (st, sn, snode) = tris[seed];
        let sp = p(st[0]);
        region[seed] = rid;
        let mut members = vec![seed as u32];
        let mut stack = vec![seed as u32];
        while let Some(k) = stack.pop() {
            let (t, _, _) = tris[k as usize];
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let Some(nb) = by_edge.get(&[a.min(b), a.max(b)]) else { continue };
                if nb.len() != 2 {
                    continue;
                }
                for &o in nb {
                    let (ot, on, onode) = tris[o as usize];
                    if region[o as usize] != u32::MAX || onode != snode || on.dot(sn) < cos_tol {
                        continue;
                    }
                    if ot.iter().any(|&v| (p(v) - sp).dot(sn).abs() > dist_tol) {
                        continue;
                    }
                    region[o as usize] = rid;
                    members.push(o);
                    stack.push(o);
                }
            }
        }
        members.sort_unstable();
        let rings = boundary_loops(&members, &tris, sn, &p);
        if rings.is_empty() {
            continue;
        }
        faces.push(RawFace {
            rings,
            source: FaceSource {
                object: Some(soup.node_names[snode as usize].clone()),
                surface: Some(rid as usize),
                label: None,
                line: None,
            },
        });
    }
    faces
}

/// Boundary loops of a set of triangles: the undirected edges used once, chained in their
/// triangles' direction. The loop with the largest area along `n` is the outer ring, first.
fn boundary_loops(
    members: &[u32],
    tris: &[([u32; 3], DVec3, u32)],
    n: DVec3,
    p: &dyn Fn(u32) -> DVec3,
) -> Vec<Vec<u32>> {
    let mut count: HashMap<[u32; 2], (u32, [u32; 2])> = HashMap::new();
    for &k in members {
        let t = tris[k as usize].0;
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            let c = count.entry([a.min(b), a.max(b)]).or_insert((0, [a, b]));
            c.0 += 1;
        }
    }
    // Outgoing boundary edges per start vertex, in a deterministic order.
    let mut out: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for (_, (c, [a, b])) in count.iter() {
        if *c == 1 {
            out.entry(*a).or_default().push(*b);
        }
    }
    out.values_mut().for_each(|v| v.sort_unstable());
    let mut loops: Vec<Vec<u32>> = Vec::new();
    while let Some((&start, _)) = out.iter().find(|(_, v)| !v.is_empty()) {
        let mut ring = vec![start];
        let mut cur = start;
        while let Some(next) = out.get_mut(&cur).and_then(|v| if v.is_empty() { None } else { Some(v.remove(0)) }) {
            if next == start {
                break;
            }
            ring.push(next);
            cur = next;
            if ring.len() > limits::MAX_RING_VERTICES {
                break;
            }
        }
        if ring.len() >= 3 {
            loops.push(ring);
        }
    }
    let area = |r: &Vec<u32>| geom::ring_area_vector2(&r.iter().map(|&i| p(i)).collect::<Vec<_>>()).dot(n);
    loops.sort_by(|a, b| area(b).abs().total_cmp(&area(a).abs()));
    loops
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles per quad, a unit cube: 12 triangles must become 6 quads.
    #[test]
    fn triangles_merge_into_planar_polygons() {
        let c = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let quads = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]];
        let mut triangles = Vec::new();
        for q in quads {
            triangles.push([q[0], q[1], q[2]]);
            triangles.push([q[0], q[2], q[3]]);
        }
        let soup = Soup {
            positions: c.iter().map(|v| DVec3::from(*v)).collect(),
            node_of: vec![0; triangles.len()],
            triangles,
            node_names: vec!["cube".into()],
        };
        let faces = merge_coplanar(&soup, 1e-4, 1.0);
        assert_eq!(faces.len(), 6);
        assert!(faces.iter().all(|f| f.rings.len() == 1 && f.rings[0].len() == 4));
    }

    /// A square with a square hole, triangulated as 8 triangles: one face with one hole.
    #[test]
    fn holes_survive_merging() {
        let pts = [[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0], [1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]];
        let tri = [[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]];
        let soup = Soup {
            positions: pts.iter().map(|q| DVec3::new(q[0], q[1], 0.0)).collect(),
            node_of: vec![0; 8],
            triangles: tri.to_vec(),
            node_names: vec!["n".into()],
        };
        let faces = merge_coplanar(&soup, 1e-4, 1.0);
        assert_eq!(faces.len(), 1);
        assert_eq!(faces[0].rings.len(), 2);
        assert_eq!(faces[0].rings[0].len(), 4);
        assert_eq!(faces[0].rings[1].len(), 4);
    }
}
