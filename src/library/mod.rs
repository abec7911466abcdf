//! The asset library: the catalog of assets (`assets/catalog/*.toml`, compiled in, plus a user's
//! folder) and the PBR materials they use (`assets/materials.toml`). Every entry is checked when
//! it is read: roles exist, supported parameter values lie in the role's domain, materials are
//! known, sizes are positive, one default per role. Pure: a user's files are passed in as texts
//! (their glTF meshes as bytes).

pub mod mesh;
pub mod text;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::library::mesh::Mesh;
use crate::num::Clamp;
use crate::params::{ParamKind, ParamTable, ParamValue};
use crate::roles::RoleTable;

/// What an asset offers for one parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Support {
    /// One of these values (enums, bools, ints, fixed numbers).
    Values(Vec<ParamValue>),
    /// Any number in `[min, max]`.
    Range(f64, f64),
    /// Int lists: each entry within its `[min, max]`.
    ListRange(Vec<i64>, Vec<i64>),
}

impl Support {
    /// θ_{i,a}: the value closest to `want` that the asset can provide.
    pub fn closest(&self, want: &ParamValue) -> ParamValue {
        self.closest_borrowed(want).into_owned()
    }

    /// [`Support::closest`], borrowing `want` or the asset's value where it is one of them
    /// (ranking a catalog asks this of every asset for every parameter).
    pub fn closest_borrowed<'a>(&'a self, want: &'a ParamValue) -> std::borrow::Cow<'a, ParamValue> {
        use std::borrow::Cow;
        match (self, want) {
            (Support::Range(lo, hi), ParamValue::Number(x)) => Cow::Owned(ParamValue::Number(x.clamped(*lo, *hi))),
            (Support::Range(lo, hi), ParamValue::Int(x)) => {
                Cow::Owned(ParamValue::Number((*x as f64).clamped(*lo, *hi)))
            }
            (Support::ListRange(lo, hi), ParamValue::IntList(xs)) => Cow::Owned(ParamValue::IntList(
                xs.iter()
                    .enumerate()
                    .map(|(i, x)| (*x).clamped(*lo.get(i).unwrap_or(x), *hi.get(i).unwrap_or(x)))
                    .collect(),
            )),
            (Support::Values(vs), w) => {
                if vs.contains(w) {
                    return Cow::Borrowed(w);
                }
                // The nearest number among fixed values; otherwise the first one.
                let x = num(w);
                Cow::Borrowed(
                    vs.iter()
                        .min_by(|a, b| {
                            let (da, db) = (
                                x.zip(num(a)).map_or(f64::MAX, |(x, a)| (x - a).abs()),
                                x.zip(num(b)).map_or(f64::MAX, |(x, b)| (x - b).abs()),
                            );
                            da.total_cmp(&db)
                        })
                        .unwrap_or(w),
                )
            }
            (_, w) => Cow::Borrowed(w),
        }
    }
}

fn num(v: &ParamValue) -> Option<f64> {
    crate::params::num(Some(v))
}

/// How an asset's geometry is made.
#[derive(Debug, Clone)]
pub enum Geometry {
    /// A procedural generator (`surface`, `window`, `door`, `pillar`, `beam`, `pipe`, `railing`)
    /// with its options.
    Procedural { generator: String, kind: Option<String>, base: Option<String> },
    /// A user's mesh, normalised to the unit box and scaled into the slot.
    Mesh(Mesh),
}

#[derive(Debug, Clone)]
pub struct Asset {
    pub id: String,
    pub roles: Vec<String>,
    pub family: String,
    pub description: String,
    pub style_tags: Vec<String>,
    /// Part → material name.
    pub materials: BTreeMap<String, String>,
    /// d_a: width, height, depth (m).
    pub size: [f64; 3],
    pub params: BTreeMap<String, Support>,
    pub unit_length_m: Option<f64>,
    pub anchor: [f64; 3],
    pub geometry: Geometry,
    pub default: bool,
    /// Where it was read from (`file.toml`).
    pub file: String,
    /// The text it is retrieved by (m_a^text).
    pub text: String,
}

impl Asset {
    /// The material of a part, falling back on the asset's first material.
    pub fn material(&self, part: &str) -> String {
        self.materials
            .get(part)
            .or_else(|| self.materials.values().next())
            .cloned()
            .unwrap_or_else(|| "concrete".into())
    }
    pub fn is_procedural(&self) -> bool {
        matches!(self.geometry, Geometry::Procedural { .. })
    }
    pub fn generator(&self) -> &str {
        match &self.geometry {
            Geometry::Procedural { generator, .. } => generator,
            Geometry::Mesh(_) => "mesh",
        }
    }
    pub fn kind(&self) -> &str {
        match &self.geometry {
            Geometry::Procedural { kind, .. } => kind.as_deref().unwrap_or(""),
            Geometry::Mesh(_) => "",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub color: [f64; 3],
    pub alpha: f64,
    pub metallic: f64,
    pub roughness: f64,
    /// Stone, brick or concrete: a role's colour paints it only where the whole component is
    /// such (a painted door keeps its stone surround; a wall of ashlar asked white is white).
    pub masonry: bool,
    /// The procedural texture its surfaces get (`texture = "brick"`; none: flat colour).
    pub pattern: Option<Pattern>,
}

/// A procedural texture pattern (`instantiate::texture` bakes it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pattern {
    /// Running-bond brick, 215 × 65 mm with 10 mm joints.
    Brick,
    /// Dressed stone blocks 0.6 × 0.3 m.
    Ashlar,
    /// Rendered plaster.
    Plaster,
    /// Boards 0.15 m high with grain along them.
    Timber,
    /// Board-marked concrete, formwork panels 1.2 × 0.6 m.
    Concrete,
    /// Curved clay pantiles in courses.
    RoofTile,
    Slate,
    Shingle,
    /// Standing seams every 0.5 m.
    MetalSeam,
    Thatch,
    /// Gravel, planted roofs: fine speckle.
    Speckle,
}

#[derive(Debug, Clone)]
pub struct Library {
    pub assets: Vec<Asset>,
    pub materials: BTreeMap<String, Material>,
    pub text: text::TextModel,
}

#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
    #[error("{file}: asset '{id}': {message}")]
    Asset { file: String, id: String, message: String },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CatalogFile {
    #[serde(default)]
    asset: Vec<RawAsset>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAsset {
    id: String,
    roles: Vec<String>,
    #[serde(default)]
    family: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    style_tags: Vec<String>,
    #[serde(default)]
    materials: BTreeMap<String, String>,
    size: [f64; 3],
    #[serde(default)]
    params: BTreeMap<String, toml::Value>,
    unit_length_m: Option<f64>,
    anchor: Option<[f64; 3]>,
    generator: Option<String>,
    gltf: Option<String>,
    kind: Option<String>,
    base: Option<String>,
    #[serde(default)]
    default: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMaterial {
    color: [f64; 3],
    #[serde(default = "one")]
    alpha: f64,
    #[serde(default)]
    metallic: f64,
    #[serde(default = "half")]
    roughness: f64,
    #[serde(default)]
    masonry: bool,
    texture: Option<Pattern>,
}
fn one() -> f64 {
    1.0
}
fn half() -> f64 {
    0.5
}

pub const GENERATORS: &[&str] = &["surface", "window", "door", "pillar", "beam", "pipe", "railing"];

const SHIPPED: &[(&str, &str)] = &[
    ("windows.toml", include_str!("../../assets/catalog/windows.toml")),
    ("openings.toml", include_str!("../../assets/catalog/openings.toml")),
    ("supports.toml", include_str!("../../assets/catalog/supports.toml")),
    ("linear.toml", include_str!("../../assets/catalog/linear.toml")),
    ("surfaces.toml", include_str!("../../assets/catalog/surfaces.toml")),
];
const MATERIALS: &str = include_str!("../../assets/materials.toml");

/// A user's catalog file: its name, its text, and the meshes its `gltf` entries name (already
/// loaded by the caller, by the name written in the entry).
pub struct UserFile {
    pub name: String,
    pub text: String,
    pub meshes: BTreeMap<String, Mesh>,
}

impl Library {
    pub fn shipped(roles: &RoleTable, params: &ParamTable) -> Result<Library, LibraryError> {
        Library::from_files(roles, params, Vec::new())
    }

    /// The shipped catalog plus user files; a user's asset with a shipped id replaces it.
    pub fn from_files(roles: &RoleTable, params: &ParamTable, user: Vec<UserFile>) -> Result<Library, LibraryError> {
        let materials = parse_materials(MATERIALS)?;
        let mut assets: Vec<Asset> = Vec::new();
        let shipped = SHIPPED
            .iter()
            .map(|(n, t)| (true, UserFile { name: n.to_string(), text: t.to_string(), meshes: BTreeMap::new() }));
        for (is_shipped, f) in shipped.chain(user.into_iter().map(|f| (false, f))) {
            let parsed: CatalogFile = toml::from_str(&f.text)
                .map_err(|e| LibraryError::File { file: f.name.clone(), message: e.to_string() })?;
            for raw in parsed.asset {
                let a = check_asset(raw, &f, roles, params, &materials)?;
                if let Some(old) = assets.iter_mut().find(|o| o.id == a.id) {
                    if is_shipped {
                        return Err(LibraryError::Asset {
                            file: f.name.clone(),
                            id: a.id,
                            message: "duplicate id".into(),
                        });
                    }
                    *old = a;
                } else {
                    assets.push(a);
                }
            }
        }
        for r in roles.face.iter().chain(&roles.edge) {
            if r.operator == crate::roles::Operator::Skip {
                continue;
            }
            let defaults: Vec<&str> =
                assets.iter().filter(|a| a.default && a.roles.contains(&r.name)).map(|a| a.id.as_str()).collect();
            if defaults.len() != 1 {
                return Err(LibraryError::File {
                    file: "catalog".into(),
                    message: format!("role '{}' needs exactly one default asset, has {defaults:?}", r.name),
                });
            }
        }
        let text = text::TextModel::new(&assets);
        Ok(Library { assets, materials, text })
    }

    pub fn get(&self, id: &str) -> Option<&Asset> {
        self.assets.iter().find(|a| a.id == id)
    }

    pub fn for_role<'a>(&'a self, role: &'a str) -> impl Iterator<Item = (usize, &'a Asset)> + 'a {
        self.assets.iter().enumerate().filter(move |(_, a)| a.roles.iter().any(|r| r == role))
    }

    pub fn default_for(&self, role: &str) -> Option<usize> {
        self.for_role(role).find(|(_, a)| a.default).map(|(i, _)| i)
    }
}

fn parse_materials(text: &str) -> Result<BTreeMap<String, Material>, LibraryError> {
    let raw: BTreeMap<String, RawMaterial> = toml::from_str(text)
        .map_err(|e| LibraryError::File { file: "materials.toml".into(), message: e.to_string() })?;
    let mut out = BTreeMap::new();
    for (name, m) in raw {
        let ok = m.color.iter().chain([&m.alpha, &m.metallic, &m.roughness]).all(|x| (0.0..=1.0).contains(x));
        if !ok {
            return Err(LibraryError::File {
                file: "materials.toml".into(),
                message: format!("material '{name}': values must lie in 0..1"),
            });
        }
        out.insert(
            name,
            Material {
                color: m.color,
                alpha: m.alpha,
                metallic: m.metallic,
                roughness: m.roughness,
                masonry: m.masonry,
                pattern: m.texture,
            },
        );
    }
    Ok(out)
}

fn check_asset(
    raw: RawAsset,
    f: &UserFile,
    roles: &RoleTable,
    params: &ParamTable,
    materials: &BTreeMap<String, Material>,
) -> Result<Asset, LibraryError> {
    let err = |message: String| LibraryError::Asset { file: f.name.clone(), id: raw.id.clone(), message };
    if raw.roles.is_empty() {
        return Err(err("lists no role".into()));
    }
    for r in &raw.roles {
        if roles.face_index(r).is_none() && roles.edge_index(r).is_none() {
            return Err(err(format!("unknown role '{r}'")));
        }
    }
    if !raw.size.iter().all(|x| x.is_finite() && *x > 0.0) {
        return Err(err("size must be three positive lengths".into()));
    }
    for (part, m) in &raw.materials {
        if !materials.contains_key(m) {
            return Err(err(format!("part '{part}': unknown material '{m}'")));
        }
    }
    let geometry = match (&raw.generator, &raw.gltf) {
        (Some(g), None) if GENERATORS.contains(&g.as_str()) => {
            Geometry::Procedural { generator: g.clone(), kind: raw.kind.clone(), base: raw.base.clone() }
        }
        (Some(g), None) => return Err(err(format!("unknown generator '{g}' (one of {})", GENERATORS.join(", ")))),
        (None, Some(path)) => match f.meshes.get(path) {
            Some(m) => Geometry::Mesh(m.clone()),
            None => return Err(err(format!("glTF file '{path}' was not loaded"))),
        },
        _ => return Err(err("needs exactly one of `generator` or `gltf`".into())),
    };
    let mut support = BTreeMap::new();
    for (name, v) in &raw.params {
        let param = raw
            .roles
            .iter()
            .find_map(|r| params.get(r, name))
            .ok_or_else(|| err(format!("no role of it has a parameter '{name}'")))?;
        let s = parse_support(param, v).ok_or_else(|| {
            err(format!("parameter '{name}': {v} is not a value, list or range of {}", param.describe()))
        })?;
        support.insert(name.clone(), s);
    }
    if raw.roles.iter().any(|r| r == "railing") && raw.unit_length_m.is_none_or(|u| u.is_nan() || u <= 0.05) {
        return Err(err("a railing needs `unit_length_m` > 0.05".into()));
    }
    let text = [
        raw.family.as_str(),
        raw.description.as_str(),
        &raw.style_tags.join(" "),
        &raw.materials.values().cloned().collect::<Vec<_>>().join(" ").replace('_', " "),
    ]
    .join(" ");
    Ok(Asset {
        id: raw.id.clone(),
        roles: raw.roles,
        family: raw.family,
        description: raw.description,
        style_tags: raw.style_tags,
        materials: raw.materials,
        size: raw.size,
        params: support,
        unit_length_m: raw.unit_length_m,
        anchor: raw.anchor.unwrap_or([0.0; 3]),
        geometry,
        default: raw.default,
        file: f.name.clone(),
        text,
    })
}

/// A catalog value as what the asset supports, checked against the parameter's domain.
fn parse_support(param: &crate::params::Param, v: &toml::Value) -> Option<Support> {
    let check = |x: &toml::Value| crate::params::toml_to_value(x).and_then(|val| param.check(&val).ok());
    match (&param.kind, v) {
        (ParamKind::Number { min, max }, toml::Value::Array(a)) if a.len() == 2 => {
            let lo = a[0].as_float().or(a[0].as_integer().map(|i| i as f64))?;
            let hi = a[1].as_float().or(a[1].as_integer().map(|i| i as f64))?;
            (lo <= hi && lo >= *min - 1e-9 && hi <= *max + 1e-9).then_some(Support::Range(lo, hi))
        }
        (ParamKind::IntList { len, min, max }, toml::Value::Array(a))
            if a.len() == 2 && a.iter().all(|x| x.is_array()) =>
        {
            let ints = |x: &toml::Value| -> Option<Vec<i64>> { x.as_array()?.iter().map(|y| y.as_integer()).collect() };
            let (lo, hi) = (ints(&a[0])?, ints(&a[1])?);
            let ok =
                lo.len() == *len && hi.len() == *len && lo.iter().zip(&hi).all(|(l, h)| l <= h && l >= min && h <= max);
            ok.then_some(Support::ListRange(lo, hi))
        }
        (ParamKind::IntList { .. }, toml::Value::Array(_)) => Some(Support::Values(vec![check(v)?])),
        (_, toml::Value::Array(a)) => Some(Support::Values(a.iter().map(check).collect::<Option<Vec<_>>>()?)),
        _ => Some(Support::Values(vec![check(v)?])),
    }
}

/// Reads a user's catalog folder: every `*.toml` (in name order) and the glTF files their
/// entries name (relative to the folder). This is the library's one loader, used by the binary.
pub fn load_dir(dir: &std::path::Path) -> Result<Vec<UserFile>, LibraryError> {
    let name = |p: &std::path::Path| p.display().to_string();
    let rd = std::fs::read_dir(dir)
        .map_err(|e| LibraryError::File { file: name(dir), message: format!("cannot read folder: {e}") })?;
    let mut files: Vec<std::path::PathBuf> =
        rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f)
            .map_err(|e| LibraryError::File { file: name(&f), message: format!("cannot read file: {e}") })?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| LibraryError::File { file: name(&f), message: e.to_string() })?;
        let mut meshes = BTreeMap::new();
        for a in table.get("asset").and_then(|a| a.as_array()).into_iter().flatten() {
            if let Some(g) = a.get("gltf").and_then(|g| g.as_str()) {
                let path = dir.join(g);
                let m = gltf_mesh(&path).map_err(|message| LibraryError::File { file: name(&path), message })?;
                meshes.insert(g.to_string(), m);
            }
        }
        out.push(UserFile { name: name(&f), text, meshes });
    }
    Ok(out)
}

/// A glTF/GLB file's triangles (node transforms applied, in its own Y-up frame) by material
/// name; a primitive without a material gets "concrete".
pub fn gltf_mesh(path: &std::path::Path) -> Result<Mesh, String> {
    let (doc, buffers, _) = gltf::import(path).map_err(|e| format!("cannot read glTF: {e}"))?;
    let mut m = Mesh::default();
    let scene = doc.default_scene().or_else(|| doc.scenes().next()).ok_or("the file has no scene")?;
    let mut stack: Vec<(gltf::Node, glam::Mat4)> = scene.nodes().map(|n| (n, glam::Mat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = glam::Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            for p in mesh.primitives() {
                if p.mode() != gltf::mesh::Mode::Triangles {
                    continue;
                }
                let reader = p.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let Some(pos) = reader.read_positions() else { continue };
                let pos: Vec<glam::Vec3> = pos.map(|q| world.transform_point3(glam::Vec3::from(q))).collect();
                let idx: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..pos.len() as u32).collect(),
                };
                let mat = p.material().name().unwrap_or("concrete").to_string();
                for t in idx.chunks_exact(3) {
                    let get = |i: u32| pos.get(i as usize).copied().ok_or_else(|| format!("index {i} out of range"));
                    m.tri(&mat, [get(t[0])?, get(t[1])?, get(t[2])?]);
                }
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    if m.triangle_count() == 0 {
        return Err("the file has no triangles".into());
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lib() -> Library {
        Library::shipped(&RoleTable::shipped(), &ParamTable::shipped()).unwrap()
    }

    #[test]
    fn the_shipped_catalog_covers_every_role_and_style() {
        let l = lib();
        assert!(l.assets.len() >= 60, "{}", l.assets.len());
        let roles = RoleTable::shipped();
        for r in roles.face.iter().chain(&roles.edge).filter(|r| r.operator != crate::roles::Operator::Skip) {
            assert!(l.for_role(&r.name).count() >= 3, "role {} has few assets", r.name);
            assert!(l.default_for(&r.name).is_some());
        }
        for style in
            ["medieval", "gothic", "classical", "modern", "industrial", "mediterranean", "japanese", "brutalist"]
        {
            let n = l.assets.iter().filter(|a| a.style_tags.iter().any(|t| t == style)).count();
            assert!(n >= 5, "style {style}: {n} assets");
        }
    }

    #[test]
    fn a_bad_entry_names_its_file_and_id() {
        let (roles, params) = (RoleTable::shipped(), ParamTable::shipped());
        let bad = |body: &str| {
            let f = UserFile {
                name: "mine.toml".into(),
                text: format!("[[asset]]\nid = \"x1\"\n{body}"),
                meshes: BTreeMap::new(),
            };
            Library::from_files(&roles, &params, vec![f]).unwrap_err().to_string()
        };
        let e = bad(
            "roles = [\"window\"]\nsize = [1, 1, 0.1]\ngenerator = \"window\"\nparams = { recess_depth_m = [0.1, 3.0] }\n",
        );
        assert!(e.contains("mine.toml") && e.contains("x1") && e.contains("recess_depth_m"), "{e}");
        let e = bad("roles = [\"windw\"]\nsize = [1, 1, 0.1]\ngenerator = \"window\"\n");
        assert!(e.contains("unknown role 'windw'"), "{e}");
        let e = bad(
            "roles = [\"window\"]\nsize = [1, 1, 0.1]\ngenerator = \"window\"\nmaterials = { frame = \"unobtainium\" }\n",
        );
        assert!(e.contains("unobtainium"), "{e}");
        let e = bad("roles = [\"window\"]\nsize = [1, 0, 0.1]\ngenerator = \"window\"\n");
        assert!(e.contains("size"), "{e}");
        let e = bad("roles = [\"window\"]\nsize = [1, 1, 0.1]\ngltf = \"nothere.glb\"\n");
        assert!(e.contains("nothere.glb"), "{e}");
    }

    #[test]
    fn closest_supported_value() {
        assert_eq!(Support::Range(0.1, 0.2).closest(&ParamValue::Number(0.5)), ParamValue::Number(0.2));
        let s = Support::Values(vec![ParamValue::Text("flat".into())]);
        assert_eq!(s.closest(&ParamValue::Text("arched".into())), ParamValue::Text("flat".into()));
        assert_eq!(
            Support::ListRange(vec![1, 1], vec![3, 4]).closest(&ParamValue::IntList(vec![5, 0])),
            ParamValue::IntList(vec![3, 1])
        );
    }
}
