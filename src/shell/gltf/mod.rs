//! glTF 2.0 (`.gltf` with its buffers, or `.glb`) through the `gltf` crate. Node transforms are
//! applied and the file turned Z up: glTF says Y is up, but city and GIS exports often draw
//! their content Z up regardless, so `up auto` asks the shape as for OBJ, and `up y|z` says
//! (`units::orient`). Every triangle is one raw face with its node's name and its material;
//! `topology::build_shell` merges coplanar triangles back into polygons (`shell::merge`), as for
//! every format.
//!
//! Objects: the scene's top-level nodes (below single wrapper nodes) are its objects, each with
//! its descendants. A city exported as one glTF (a node per building) reads as one shell per
//! node, as CityJSON objects do, even where terraced houses touch; a building exported as parts
//! (a walls node, a roof node, a windows node) is one shell: a node that is not a whole building
//! by itself joins the one it touches (`units::group_units`), and the reader logs which joined
//! which. `--object` keeps the triangles of the nodes of one name.
//!
//! Buffers are read here, not by the crate, so their URIs can be confined: `data:` URIs, and
//! relative paths that stay inside the allowed folder (the recipe's workspace, or the shell's
//! own folder) and nothing else, since a shell from a repository is untrusted.

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};

mod units;

use super::{FaceSource, LoadOptions, RawFace, RawShell, check_finite, limits};
use crate::error::{LoadError, LoadErrorKind, Location};
use units::{group_units, log_joined, orient};

fn malformed(message: impl Into<String>) -> LoadErrorKind {
    LoadErrorKind::Malformed { format: "glTF", message: message.into() }
}

/// Triangles in world coordinates (the file's axes, then Z up), each with the name of the node
/// it came from.
#[derive(Default)]
struct Soup {
    positions: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    node_of: Vec<u32>,
    node_names: Vec<String>,
    /// Per triangle: its primitive's material name (or `material N`), if it has one.
    material_of: Vec<Option<u32>>,
    material_names: Vec<String>,
    /// Per triangle: the top-level object (unit) it belongs to.
    unit_of: Vec<u32>,
    unit_names: Vec<String>,
}

pub fn parse(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let err = |k| LoadError::new(path, None, k);
    let doc = read_document(bytes).map_err(|e| err(malformed(e)))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let root = opts.root.clone().unwrap_or_else(|| base.clone());
    let buffers = load_buffers(&doc, path, &base, &root)?;
    let mut soup = Soup::default();
    let scene = doc.document.default_scene().or_else(|| doc.document.scenes().next());
    let Some(scene) = scene else { return Err(err(LoadErrorKind::NoFaces(": the file has no scene".into()))) };
    // The objects: the top-level nodes, below wrappers (a single root without a mesh). Positions
    // are gathered in the file's axes, then turned Z up (`orient`).
    let mut units: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let [(only, m)] = units.as_slice()
        && only.mesh().is_none()
        && only.children().len() > 0
    {
        let local = DMat4::from_cols_array_2d(&only.transform().matrix().map(|c| c.map(f64::from)));
        let world = *m * local;
        units = only.children().map(|c| (c, world)).collect();
    }
    let mut walk = Walk { path, buffers: &buffers, opts, soup: &mut soup, unit: 0 };
    for (k, (node, m)) in units.iter().enumerate() {
        walk.unit = k as u32;
        walk.soup.unit_names.push(node_name(node));
        visit(&mut walk, node, *m, 0)?;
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
    let up = orient(&mut soup, opts.up);
    let (groups, leaders) = if opts.object.is_some() {
        (vec![0; soup.unit_names.len()], vec![0])
    } else {
        let g = group_units(&soup);
        log_joined(path, &soup, &g);
        (g.group, g.leader)
    };
    let count = groups.iter().copied().max().map_or(1, |g| g + 1);
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    let mut shells: Vec<RawShell> = (0..count)
        .map(|g| {
            let name = if count == 1 {
                opts.object.clone().or(stem.clone())
            } else {
                leaders.get(g).map(|&u| soup.unit_names[u].clone())
            };
            RawShell { object: name, up, ..Default::default() }
        })
        .collect();
    // Each group's vertices renumbered in first-use order.
    let mut local: Vec<u32> = vec![u32::MAX; soup.positions.len()];
    for (k, t) in soup.triangles.iter().enumerate() {
        let g = groups[soup.unit_of[k] as usize];
        let shell = &mut shells[g];
        let ring = t
            .iter()
            .map(|&i| {
                if local[i as usize] == u32::MAX {
                    local[i as usize] = shell.positions.len() as u32;
                    shell.positions.push(soup.positions[i as usize]);
                }
                local[i as usize]
            })
            .collect();
        shell.faces.push(RawFace {
            rings: vec![ring],
            source: FaceSource {
                object: Some(soup.node_names[soup.node_of[k] as usize].clone()),
                surface: Some(shell.faces.len()),
                label: None,
                line: None,
                material: soup.material_of[k].map(|m| soup.material_names[m as usize].clone()),
                opening: None,
            },
        });
    }
    for s in &shells {
        if s.faces.len() > limits::MAX_FACES {
            return Err(LoadError::new(
                path,
                s.object.clone().map(Location::Object),
                LoadErrorKind::TooLarge {
                    what: "triangles in one shell",
                    value: s.faces.len(),
                    limit: limits::MAX_FACES,
                },
            ));
        }
    }
    shells.retain(|s| !s.faces.is_empty());
    Ok(shells)
}

fn node_name(node: &gltf::Node) -> String {
    node.name().map(str::to_string).unwrap_or_else(|| format!("node{}", node.index()))
}

/// The file's buffers: the GLB's binary chunk, `data:` URIs, and files by relative URIs that stay
/// inside `root`. Image URIs are checked the same way (they are never read).
fn load_buffers(doc: &gltf::Gltf, path: &Path, base: &Path, root: &Path) -> Result<Vec<gltf::buffer::Data>, LoadError> {
    let err = |k| LoadError::new(path, None, k);
    let mut blob = doc.blob.clone();
    let mut out = Vec::new();
    for b in doc.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                err(malformed(format!("buffer {} names the GLB binary chunk, which is missing", b.index())))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                read_uri(uri, base, root).map_err(|m| err(malformed(format!("buffer {}: {m}", b.index()))))?
            }
        };
        if data.len() < b.length() {
            return Err(err(malformed(format!(
                "buffer {} has {} bytes, fewer than its byteLength {}",
                b.index(),
                data.len(),
                b.length()
            ))));
        }
        out.push(gltf::buffer::Data(data));
    }
    for im in doc.document.images() {
        if let gltf::image::Source::Uri { uri, .. } = im.source()
            && !uri.starts_with("data:")
        {
            confined(uri, base, root).map_err(|m| err(malformed(format!("image {}: {m}", im.index()))))?;
        }
    }
    Ok(out)
}

/// The bytes a buffer URI names.
fn read_uri(uri: &str, base: &Path, root: &Path) -> Result<Vec<u8>, String> {
    use base64::Engine as _;
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest.split_once(";base64,").ok_or("a data: URI that is not base64")?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload.trim())
            .map_err(|e| format!("bad base64: {e}"));
    }
    let file = confined(uri, base, root)?;
    let len = std::fs::metadata(&file).map_err(|e| format!("{}: {e}", file.display()))?.len();
    if len > limits::MAX_FILE_BYTES {
        return Err(format!("{} is {len} bytes, over the {} byte limit", file.display(), limits::MAX_FILE_BYTES));
    }
    std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))
}

/// The file a relative URI names, if it lies inside `root` (by real paths, so a link cannot lead
/// out); an absolute path or a scheme other than `data:` is refused.
fn confined(uri: &str, base: &Path, root: &Path) -> Result<PathBuf, String> {
    let decoded = percent_decode(uri);
    let scheme = decoded.split_once(':').is_some_and(|(s, _)| !s.contains('/') && !s.is_empty());
    if scheme || decoded.starts_with('/') || decoded.starts_with('\\') || Path::new(&decoded).is_absolute() {
        return Err(format!("URI '{uri}' is absolute or has a scheme; only data: URIs and relative paths are read"));
    }
    let file = base.join(&decoded);
    let real = std::fs::canonicalize(&file).map_err(|e| format!("URI '{uri}': {}: {e}", file.display()))?;
    let real_root = std::fs::canonicalize(root).unwrap_or_else(|_| root.to_path_buf());
    if !real.starts_with(&real_root) {
        return Err(format!("URI '{uri}' leads outside {}; refused", real_root.display()));
    }
    Ok(real)
}

/// `%20` → space; malformed escapes stay as they are.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && let Some(v) = s.get(i + 1..i + 3).and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// A walk over a scene's node tree, gathering every kept node's triangles into `soup`.
struct Walk<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    opts: &'a LoadOptions,
    soup: &'a mut Soup,
    /// The top-level object being walked.
    unit: u32,
}

/// The document, validated. The `gltf` crate panics on some malformed files (found by the
/// `shell` fuzz target; regression tests in `tests/bad_input.rs`), so these are checked here
/// first, then the crate validates the rest:
/// - a GLB header whose length is shorter than the header (the crate subtracts unchecked);
/// - a primitive attribute naming an accessor the file lacks (its validation indexes `POSITION`
///   unchecked);
/// - the accessors we read: `POSITION` must be float VEC3 and the indices unsigned integer
///   scalars, at least one element, a byte stride no smaller than an element, not sparse (its
///   reader slices elements by the stride and asserts their size).
fn read_document(bytes: &[u8]) -> Result<gltf::Gltf, String> {
    use gltf::json::accessor::{ComponentType, GenericComponentType, Type};
    use gltf::json::validation::Checked;
    if bytes.starts_with(b"glTF")
        && let Some(len) = bytes.get(8..12)
    {
        let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]);
        if len < 12 {
            return Err(format!("GLB header says {len} bytes, shorter than the 12-byte header"));
        }
    }
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| e.to_string())?;
    let json = document.into_json();
    let n = json.accessors.len();
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let at = || format!("meshes[{m}].primitives[{p}]");
            for (semantic, a) in &prim.attributes {
                if a.value() >= n {
                    let name = match semantic {
                        Checked::Valid(s) => s.to_string(),
                        Checked::Invalid => "(unknown)".into(),
                    };
                    return Err(format!("{}: attribute {name} names accessor {} of {n}", at(), a.value()));
                }
            }
            // The accessors the reader reads, with the element type it reads them as.
            let position = prim.attributes.get(&Checked::Valid(gltf::Semantic::Positions));
            let read = position
                .map(|a| (a.value(), "POSITION", "float VEC3"))
                .into_iter()
                .chain(prim.indices.map(|i| (i.value(), "indices", "unsigned integer scalars")));
            for (i, what, want) in read {
                let Some(acc) = json.accessors.get(i) else {
                    return Err(format!("{}: {what} names accessor {i} of {n}", at()));
                };
                let size = match (what, acc.component_type, acc.type_) {
                    (
                        "POSITION",
                        Checked::Valid(GenericComponentType(ComponentType::F32)),
                        Checked::Valid(Type::Vec3),
                    ) => 12,
                    ("indices", Checked::Valid(GenericComponentType(c)), Checked::Valid(Type::Scalar)) => match c {
                        ComponentType::U8 => 1,
                        ComponentType::U16 => 2,
                        ComponentType::U32 => 4,
                        _ => 0,
                    },
                    _ => 0,
                };
                if size == 0 {
                    return Err(format!("{}: {what} accessor {i} is not of {want}", at()));
                }
                if acc.count.0 == 0 {
                    return Err(format!("{}: {what} accessor {i} has no elements", at()));
                }
                if acc.sparse.is_some() {
                    return Err(format!("{}: {what} accessor {i} is sparse, which is not read", at()));
                }
                let view = acc.buffer_view.and_then(|v| json.buffer_views.get(v.value()));
                if let Some(stride) = view.and_then(|v| v.byte_stride)
                    && stride.0 < size
                {
                    return Err(format!(
                        "{}: {what} accessor {i}'s buffer view has a byte stride of {} < {size}",
                        at(),
                        stride.0
                    ));
                }
            }
        }
    }
    let document = gltf::Document::from_json(json).map_err(|e| e.to_string())?;
    Ok(gltf::Gltf { document, blob })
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
    let name = node_name(node);
    let unit = walk.unit;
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
                soup.unit_of.push(unit);
            }
            if soup.triangles.len() > limits::MAX_FILE_TRIANGLES {
                return Err(at(LoadErrorKind::TooLarge {
                    what: "triangles in one file",
                    value: soup.triangles.len(),
                    limit: limits::MAX_FILE_TRIANGLES,
                }));
            }
        }
    }
    for child in node.children() {
        visit(walk, &child, world, depth + 1)?;
    }
    Ok(())
}
