//! glTF 2.0 (`.gltf` with its buffers, or `.glb`) through the `gltf` crate. Node transforms are
//! applied and Y-up is turned Z-up. Every triangle is one raw face with its node's name and its
//! material; `topology::build_shell` merges coplanar triangles back into polygons
//! (`shell::merge`), as for every format. One file is one shell; `--object` keeps the triangles
//! of one node name.

use std::path::Path;

use glam::{DMat4, DVec3};

use super::{FaceSource, LoadOptions, RawFace, RawShell, check_finite, limits};
use crate::error::{LoadError, LoadErrorKind};

fn malformed(message: impl Into<String>) -> LoadErrorKind {
    LoadErrorKind::Malformed { format: "glTF", message: message.into() }
}

/// Triangles in world coordinates (Z up), each with the name of the node it came from.
struct Soup {
    positions: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    node_of: Vec<u32>,
    node_names: Vec<String>,
    /// Per triangle: its primitive's material name (or `material N`), if it has one.
    material_of: Vec<Option<u32>>,
    material_names: Vec<String>,
}

pub fn parse(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let err = |k| LoadError::new(path, None, k);
    let doc = gltf::Gltf::from_slice(bytes).map_err(|e| err(malformed(e.to_string())))?;
    let base = path.parent();
    let buffers = gltf::import_buffers(&doc.document, base, doc.blob.clone())
        .map_err(|e| err(malformed(format!("buffers: {e}"))))?;
    let mut soup = Soup {
        positions: Vec::new(),
        triangles: Vec::new(),
        node_of: Vec::new(),
        node_names: Vec::new(),
        material_of: Vec::new(),
        material_names: Vec::new(),
    };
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
    let faces = soup
        .triangles
        .iter()
        .enumerate()
        .map(|(k, t)| RawFace {
            rings: vec![t.to_vec()],
            source: FaceSource {
                object: Some(soup.node_names[soup.node_of[k] as usize].clone()),
                surface: Some(k),
                label: None,
                line: None,
                material: soup.material_of[k].map(|m| soup.material_names[m as usize].clone()),
            },
        })
        .collect();
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    Ok(vec![RawShell {
        object: opts.object.clone().or(stem),
        positions: soup.positions,
        faces,
        wires: Vec::new(),
        up: None,
    }])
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
            let material = prim.material().index().map(|m| {
                let name = prim.material().name().map(str::to_string).unwrap_or_else(|| format!("material {m}"));
                match soup.material_names.iter().position(|n| *n == name) {
                    Some(i) => i as u32,
                    None => {
                        soup.material_names.push(name);
                        soup.material_names.len() as u32 - 1
                    }
                }
            });
            // A mirroring transform flips winding; keep normals outward.
            let flip = world.determinant() < 0.0;
            for t in tris {
                let t = if flip { [t[0], t[2], t[1]] } else { t };
                soup.triangles.push(t.map(|i| i + base));
                soup.node_of.push(node_id);
                soup.material_of.push(material);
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
