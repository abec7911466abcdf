//! The CityJSON writer: a built building as CityJSON 2.0 city objects. The input's object keeps
//! its id, type and attributes, and its ancestors come with it (a 3D BAG `BuildingPart` with its
//! `Building`); the object gets an LoD 3 `MultiSurface` whose semantic surfaces say what was
//! built — `WallSurface`, `RoofSurface`, `GroundSurface`, `OuterFloorSurface`,
//! `OuterCeilingSurface`, `Window`, `Door` — each with the slot, role and asset that made it.
//! Edge components (pillars, beams, railings, braces, pipes) are `BuildingInstallation` children,
//! one per component, with the same attributes. Vertices are integers in a [`Frame`]
//! (`transform`: millimetres from the input file's own `translate` where it has one), shared
//! within a building, never duplicated. Pure: returns JSON values and bytes.
//!
//! A [`Feature`] is one building (its root object and its descendants), what a CityJSONSeq line
//! holds; a [`Document`] gathers features into one CityJSON file.

use std::collections::HashMap;

use rustc_hash::FxHashMap;

use glam::{DVec3, Vec3};
use serde::Serialize;
use serde_json::{Map, Value, json};

use super::{Building, Component};
use crate::recipe::SlotKind;
use crate::shell::{CityObjectInfo, Provenance};

/// The integer grid of the written vertices (m): a millimetre.
pub const SCALE: f64 = 0.001;

/// Where the integer vertices are: `world = q · SCALE + translate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub translate: [f64; 3],
}

impl Frame {
    /// The input file's own `translate` where it has one (the buildings of a file share it), else
    /// the building's origin to the metre below.
    pub fn of(provenance: &Provenance, origin: DVec3) -> Frame {
        Frame { translate: provenance.translate.unwrap_or_else(|| origin.floor().to_array()) }
    }

    /// A world point on the integer grid.
    fn quantise(&self, w: DVec3) -> [i64; 3] {
        (((w - DVec3::from(self.translate)) / SCALE).round()).as_i64vec3().to_array()
    }

    fn transform(&self) -> Value {
        json!({"scale": [SCALE, SCALE, SCALE], "translate": self.translate})
    }
}

/// One building's city objects and the vertices their boundaries index (from 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    /// The root object's id (the farthest ancestor): the CityJSONFeature's `id`.
    pub id: String,
    pub objects: Vec<(String, CityObject)>,
    pub vertices: Vec<[i64; 3]>,
}

/// A city object as written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CityObject {
    #[serde(rename = "type")]
    pub kind: String,
    #[serde(skip_serializing_if = "Map::is_empty")]
    pub attributes: Map<String, Value>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parents: Vec<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub children: Vec<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub geometry: Vec<Written>,
}

/// A geometry as written: the LoD 3 built here, or one of the input's own (LoD 0–2) copied as
/// its file had it, its boundaries renumbered into this feature's vertices.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Written {
    Built(Geometry),
    Copied(Value),
}

impl Written {
    /// The LoD 3 geometry this writer built, if this is it.
    pub fn built(&self) -> Option<&Geometry> {
        match self {
            Written::Built(g) => Some(g),
            Written::Copied(_) => None,
        }
    }

    /// Every vertex index `i` replaced by `f(i)`.
    fn map_indices(&mut self, f: &mut impl FnMut(usize) -> usize) {
        fn walk(v: &mut Value, f: &mut impl FnMut(usize) -> usize) {
            match v {
                Value::Array(items) => items.iter_mut().for_each(|x| walk(x, f)),
                Value::Number(n) => {
                    if let Some(i) = n.as_u64() {
                        *v = Value::from(f(i as usize));
                    }
                }
                _ => {}
            }
        }
        match self {
            Written::Built(g) => g.boundaries.iter_mut().for_each(|t| *t = t.map(&mut *f)),
            Written::Copied(g) => g.get_mut("boundaries").into_iter().for_each(|b| walk(b, f)),
        }
    }

    /// Every vertex index `i` replaced by `to[i]`.
    fn renumber(&mut self, to: &[usize]) {
        self.map_indices(&mut |i| to.get(i).copied().unwrap_or(i));
    }
}

/// An LoD 3 `MultiSurface` of triangles, with semantics where they say what each is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Geometry {
    #[serde(rename = "type")]
    kind: &'static str,
    lod: &'static str,
    #[serde(serialize_with = "surfaces_of_triangles")]
    pub boundaries: Vec<[usize; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub semantics: Option<Semantics>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Semantics {
    pub surfaces: Vec<Map<String, Value>>,
    pub values: Vec<usize>,
}

/// Each triangle as a surface of one ring: `[[a, b, c]]`.
fn surfaces_of_triangles<S: serde::Serializer>(tris: &[[usize; 3]], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(tris.len()))?;
    for t in tris {
        seq.serialize_element(&[t])?;
    }
    seq.end()
}

impl Geometry {
    fn new(boundaries: Vec<[usize; 3]>, semantics: Option<Semantics>) -> Geometry {
        Geometry { kind: "MultiSurface", lod: "3", boundaries, semantics }
    }
}

/// What a written surface is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Semantic {
    Wall,
    Roof,
    Ground,
    OuterFloor,
    OuterCeiling,
    Window,
    Door,
}

impl Semantic {
    fn name(self) -> &'static str {
        match self {
            Semantic::Wall => "WallSurface",
            Semantic::Roof => "RoofSurface",
            Semantic::Ground => "GroundSurface",
            Semantic::OuterFloor => "OuterFloorSurface",
            Semantic::OuterCeiling => "OuterCeilingSurface",
            Semantic::Window => "Window",
            Semantic::Door => "Door",
        }
    }
}

/// How high above the building's ground (z = 0 in its frame) a downward surface may be and
/// still be its ground (m).
const GROUND_REACH: f32 = 0.3;

/// A triangle's semantic from its orientation and height: up-facing (within 60°) is roof,
/// down-facing is ground near z = 0 and outer ceiling above it, the rest is wall.
fn by_normal(t: &[Vec3; 3]) -> Semantic {
    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
    let top = t.iter().map(|p| p.z).fold(f32::MIN, f32::max);
    if n.z > 0.5 {
        Semantic::Roof
    } else if n.z < -0.5 {
        if top <= GROUND_REACH { Semantic::Ground } else { Semantic::OuterCeiling }
    } else {
        Semantic::Wall
    }
}

/// The semantic of a face component's own geometry (`None`: by each triangle's orientation).
fn of_role(role: &str, tris: &[[Vec3; 3]]) -> Option<Semantic> {
    match role {
        "empty_wall" => Some(Semantic::Wall),
        "flat_roof" | "sloped_roof" => Some(Semantic::Roof),
        "window" => Some(Semantic::Window),
        "opening" => Some(Semantic::Door),
        "floor" => {
            let top = tris.iter().flatten().map(|p| p.z).fold(f32::MIN, f32::max);
            let up: f32 = tris.iter().map(|t| (t[1] - t[0]).cross(t[2] - t[0]).z).sum();
            Some(if top <= GROUND_REACH {
                Semantic::Ground
            } else if up >= 0.0 {
                Semantic::OuterFloor
            } else {
                Semantic::OuterCeiling
            })
        }
        _ => None,
    }
}

/// A `MultiSurface` being written: triangles of integer vertices, with their semantic objects.
#[derive(Default)]
struct Surfaces {
    boundaries: Vec<[usize; 3]>,
    values: Vec<usize>,
    semantics: Vec<Map<String, Value>>,
    /// (component index, semantic) → its index in `semantics`.
    index: FxHashMap<(usize, Semantic), usize>,
}

/// Vertices, each once.
#[derive(Debug, Clone, Default, PartialEq)]
struct Vertices {
    list: Vec<[i64; 3]>,
    index: FxHashMap<[i64; 3], usize>,
}

impl Vertices {
    fn add(&mut self, q: [i64; 3]) -> usize {
        *self.index.entry(q).or_insert_with(|| {
            self.list.push(q);
            self.list.len() - 1
        })
    }
}

struct Writer<'a> {
    b: &'a Building,
    frame: Frame,
    vertices: Vertices,
}

impl Writer<'_> {
    /// A point of the building frame on the integer grid.
    fn quantise(&self, p: Vec3) -> [i64; 3] {
        self.frame.quantise(self.b.origin + p.as_dvec3())
    }

    /// A triangle's vertex indices, or `None` when the grid collapses it to a line or a point.
    fn triangle(&mut self, t: &[Vec3; 3]) -> Option<[usize; 3]> {
        let q = t.map(|p| self.quantise(p));
        let d = |a: [i64; 3], b: [i64; 3]| [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let (u, v) = (d(q[0], q[1]), d(q[0], q[2]));
        let cross = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        if cross == [0, 0, 0] {
            return None;
        }
        Some(q.map(|p| self.vertices.add(p)))
    }

    /// The triangles of a component's meshes in the building frame: its own geometry (per
    /// instance) and the wall left around it.
    fn own(&self, c: &Component) -> Vec<[Vec3; 3]> {
        let mut out = Vec::new();
        for inst in &c.instances {
            for tris in self.b.meshes[inst.mesh].tris.values() {
                out.extend(tris.iter().map(|t| t.map(|p| inst.rot * p + inst.t)));
            }
        }
        out
    }

    /// An input object's own geometries (LoD 0–2), their vertices added to this feature's.
    fn copied(&mut self, o: &CityObjectInfo) -> Vec<Written> {
        let to: Vec<usize> = o.vertices.iter().map(|&w| self.vertices.add(self.frame.quantise(w))).collect();
        o.geometry
            .iter()
            .map(|g| {
                let mut g = Written::Copied(g.clone());
                g.renumber(&to);
                g
            })
            .collect()
    }

    fn surround(&self, c: &Component) -> Vec<[Vec3; 3]> {
        c.surround.map(|m| self.b.meshes[m].tris.values().flatten().copied().collect()).unwrap_or_default()
    }

    fn add(&mut self, s: &mut Surfaces, k: usize, c: &Component, sem: Semantic, t: &[Vec3; 3]) {
        let Some(tri) = self.triangle(t) else { return };
        let next = s.semantics.len();
        let i = *s.index.entry((k, sem)).or_insert(next);
        if i == next {
            let mut o = Map::new();
            o.insert("type".into(), sem.name().into());
            o.extend(made_by(c));
            s.semantics.push(o);
        }
        s.boundaries.push(tri);
        s.values.push(i);
    }
}

/// The attributes that say what made a component.
fn made_by(c: &Component) -> Map<String, Value> {
    let mut m = Map::new();
    let kind = if c.kind == SlotKind::Face { "face" } else { "edge" };
    m.insert("proxybuild_slot".into(), format!("{kind}_{:03}", c.slot).into());
    m.insert("proxybuild_role".into(), c.role.clone().into());
    if !c.asset.is_empty() {
        m.insert("proxybuild_asset".into(), c.asset.clone().into());
    }
    if c.fallback {
        m.insert("proxybuild_fallback".into(), true.into());
    }
    m
}

/// Whether a component is written as a `BuildingInstallation` of its own: the edge components,
/// the chimneys and the steps up to a door.
fn is_edge_role(c: &Component) -> bool {
    c.kind == SlotKind::Edge || c.role == "chimney" || c.role == "steps"
}

/// The building as one feature: the input's object (with `object` as its id where the
/// provenance has none) and its ancestors, the LoD 3 geometry, an installation per edge
/// component.
pub fn feature(b: &Building, provenance: &Provenance, object: &str, frame: Frame) -> Feature {
    let mut w = Writer { b, frame, vertices: Vertices::default() };
    let mut lineage = provenance.lineage.clone();
    if lineage.is_empty() {
        lineage.push(CityObjectInfo { id: object.to_string(), ..Default::default() });
    }
    for o in &mut lineage {
        if o.kind.is_empty() {
            o.kind = "Building".into();
        }
    }
    let me = lineage[0].id.clone();
    let mut surfaces = Surfaces::default();
    let mut installations: Vec<(String, CityObject)> = Vec::new();
    for (k, c) in b.components.iter().enumerate() {
        if is_edge_role(c) {
            let boundaries: Vec<[usize; 3]> = w.own(c).iter().filter_map(|t| w.triangle(t)).collect();
            if boundaries.is_empty() {
                continue;
            }
            let mut attributes = made_by(c);
            let function = if c.role == "steps" { "stairs" } else { c.role.as_str() };
            attributes.insert("function".into(), function.into());
            let o = CityObject {
                kind: "BuildingInstallation".into(),
                attributes,
                parents: vec![me.clone()],
                children: Vec::new(),
                geometry: vec![Written::Built(Geometry::new(boundaries, None))],
            };
            installations.push((format!("{me}-{}", c.name), o));
            continue;
        }
        let own = w.own(c);
        let sem = of_role(&c.role, &own);
        for t in &own {
            w.add(&mut surfaces, k, c, sem.unwrap_or_else(|| by_normal(t)), t);
        }
        for t in &w.surround(c) {
            w.add(&mut surfaces, k, c, by_normal(t), t);
        }
    }
    let mut objects = Vec::new();
    let mut surfaces = Some(surfaces);
    for (i, o) in lineage.iter().enumerate() {
        let mut v = CityObject {
            kind: o.kind.clone(),
            attributes: o.attributes.clone(),
            parents: lineage.get(i + 1).map(|p| p.id.clone()).into_iter().collect(),
            children: Vec::new(),
            geometry: Vec::new(),
        };
        if i > 0 {
            v.children.push(lineage[i - 1].id.clone());
        } else if let Some(s) = surfaces.take() {
            v.children.extend(installations.iter().map(|(id, _)| id.clone()));
            let sem = Semantics { surfaces: s.semantics, values: s.values };
            v.geometry.push(Written::Built(Geometry::new(s.boundaries, Some(sem))));
        }
        v.geometry.extend(w.copied(o));
        objects.push((o.id.clone(), v));
    }
    objects.extend(installations);
    let root = lineage.last().map(|o| o.id.clone()).unwrap_or(me);
    Feature { id: root, objects, vertices: w.vertices.list }
}

/// Features gathered into one set of city objects with one vertex list.
#[derive(Debug, Clone, PartialEq)]
pub struct Document {
    pub frame: Frame,
    pub crs: Option<String>,
    objects: Vec<(String, CityObject)>,
    /// Where each object is in `objects`.
    index: HashMap<String, usize>,
    vertices: Vertices,
}

impl Document {
    pub fn new(frame: Frame, crs: Option<String>) -> Document {
        Document { frame, crs, objects: Vec::new(), index: HashMap::new(), vertices: Vertices::default() }
    }

    pub fn vertices(&self) -> &[[i64; 3]] {
        &self.vertices.list
    }

    pub fn object(&self, id: &str) -> Option<&CityObject> {
        self.index.get(id).map(|&i| &self.objects[i].1)
    }

    /// Adds a feature written in this document's frame: its vertices joined to those here (a
    /// wall two buildings share has its corners once), its indices renumbered; an object
    /// already here (a shared parent) gets the feature's children.
    pub fn add(&mut self, f: Feature) {
        let mut fresh: Vec<(String, CityObject)> = Vec::new();
        for (id, o) in f.objects {
            let have = match self.index.get(&id) {
                Some(&i) => &mut self.objects[i].1,
                None => match fresh.iter_mut().find(|(k, _)| *k == id) {
                    Some((_, have)) => have,
                    None => {
                        fresh.push((id, o));
                        continue;
                    }
                },
            };
            for c in o.children {
                if !have.children.contains(&c) {
                    have.children.push(c);
                }
            }
        }
        // Only the vertices of the objects added (an object already here, a parent's footprint
        // every part of it carries, leaves its vertices out), in the feature's order.
        let mut used = vec![false; f.vertices.len()];
        for g in fresh.iter_mut().flat_map(|(_, o)| &mut o.geometry) {
            g.map_indices(&mut |i| {
                if let Some(u) = used.get_mut(i) {
                    *u = true;
                }
                i
            });
        }
        let to: Vec<usize> =
            f.vertices.iter().zip(&used).map(|(&q, &u)| if u { self.vertices.add(q) } else { usize::MAX }).collect();
        for (id, mut o) in fresh {
            for g in &mut o.geometry {
                g.renumber(&to);
            }
            self.index.insert(id.clone(), self.objects.len());
            self.objects.push((id, o));
        }
    }

    fn header(&self, objects: &[(String, CityObject)], vertices: &[[i64; 3]]) -> Vec<u8> {
        #[derive(Serialize)]
        struct Head<'a> {
            #[serde(rename = "type")]
            kind: &'static str,
            version: &'static str,
            transform: Value,
            #[serde(skip_serializing_if = "Option::is_none")]
            metadata: Option<Value>,
            #[serde(rename = "CityObjects", serialize_with = "as_map")]
            objects: &'a [(String, CityObject)],
            vertices: &'a [[i64; 3]],
        }
        let metadata = self.crs.as_deref().and_then(crs_uri).map(|crs| json!({"referenceSystem": crs}));
        let h =
            Head { kind: "CityJSON", version: "2.0", transform: self.frame.transform(), metadata, objects, vertices };
        let mut out = serde_json::to_vec(&h).unwrap_or_default();
        out.push(b'\n');
        out
    }

    /// The CityJSON file.
    pub fn to_bytes(&self) -> Vec<u8> {
        self.header(&self.objects, &self.vertices.list)
    }

    /// The first line of a CityJSONSeq stream in this frame: the header with no objects.
    pub fn seq_header(&self) -> Vec<u8> {
        self.header(&[], &[])
    }
}

/// Objects as a JSON object keyed by id, in their order.
fn as_map<S: serde::Serializer>(objects: &&[(String, CityObject)], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(objects.len()))?;
    for (id, o) in objects.iter() {
        m.serialize_entry(id, o)?;
    }
    m.end()
}

/// A reference system as CityJSON 2.0 writes it (an OGC URL,
/// `https://www.opengis.net/def/crs/EPSG/0/7415`), from the forms inputs use: that URL, the URN
/// of CityJSON 1.x and CityGML (`urn:ogc:def:crs:EPSG::7415`, with compound `…:EPSG::28992,5709`
/// taking its first part), `EPSG:7415`. `None` for a system with no EPSG code (such a file gets
/// no `referenceSystem` rather than an invalid one).
pub fn crs_uri(crs: &str) -> Option<String> {
    let c = crs.trim();
    if c.starts_with("https://www.opengis.net/def/crs/") || c.starts_with("http://www.opengis.net/def/crs/") {
        return Some(c.to_string());
    }
    let lower = c.to_ascii_lowercase();
    let code = match lower.strip_prefix("urn:ogc:def:crs:epsg:") {
        Some(rest) => rest.rsplit(':').next(),
        None => lower.strip_prefix("epsg:"),
    }?;
    let code = code.split(',').next()?.trim();
    (!code.is_empty() && code.chars().all(|ch| ch.is_ascii_digit()))
        .then(|| format!("https://www.opengis.net/def/crs/EPSG/0/{code}"))
}

/// A feature as one CityJSONSeq line.
pub fn feature_line(f: &Feature) -> Vec<u8> {
    #[derive(Serialize)]
    struct Line<'a> {
        #[serde(rename = "type")]
        kind: &'static str,
        id: &'a str,
        #[serde(rename = "CityObjects", serialize_with = "as_map")]
        objects: &'a [(String, CityObject)],
        vertices: &'a [[i64; 3]],
    }
    let l = Line { kind: "CityJSONFeature", id: &f.id, objects: &f.objects, vertices: &f.vertices };
    let mut out = serde_json::to_vec(&l).unwrap_or_default();
    out.push(b'\n');
    out
}

/// Merges consecutive features with the same root (the parts of one building, which a
/// CityJSONSeq stream must write as one feature): `a` takes `b`'s objects and vertices.
pub fn join(a: &mut Feature, b: Feature) {
    let mut d = Document::new(Frame { translate: [0.0; 3] }, None);
    let id = std::mem::take(&mut a.id);
    d.add(std::mem::replace(a, Feature { id: String::new(), objects: Vec::new(), vertices: Vec::new() }));
    d.add(b);
    *a = Feature { id, objects: d.objects, vertices: d.vertices.list };
}

/// One building as a whole CityJSON file (`build -o X.city.json`).
pub fn document(b: &Building, provenance: &Provenance, object: &str) -> Vec<u8> {
    let frame = Frame::of(provenance, b.origin);
    let mut d = Document::new(frame, provenance.crs.clone());
    d.add(feature(b, provenance, object, frame));
    d.to_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_systems_become_ogc_urls_or_nothing() {
        let want = Some("https://www.opengis.net/def/crs/EPSG/0/7415".to_string());
        assert_eq!(crs_uri("urn:ogc:def:crs:EPSG::7415"), want);
        assert_eq!(crs_uri("urn:ogc:def:crs:EPSG:0:7415"), want);
        assert_eq!(crs_uri("EPSG:7415"), want);
        assert_eq!(crs_uri("https://www.opengis.net/def/crs/EPSG/0/7415"), want);
        assert_eq!(crs_uri("urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::5783"), None);
        assert_eq!(crs_uri("urn:adv:crs:ETRS89_UTM32*DE_DHHN92_NH"), None);
    }

    /// A building `b` with one part `p` of one triangle.
    fn part(b: &str, p: &str, vertices: Vec<[i64; 3]>) -> Feature {
        let object = |kind: &str, parents: Vec<String>, children: Vec<String>, geometry: Vec<Written>| CityObject {
            kind: kind.into(),
            attributes: Map::new(),
            parents,
            children,
            geometry,
        };
        Feature {
            id: b.into(),
            objects: vec![
                (
                    p.into(),
                    object(
                        "BuildingPart",
                        vec![b.into()],
                        vec![],
                        vec![Written::Built(Geometry::new(vec![[0, 1, 2]], None))],
                    ),
                ),
                (b.into(), object("Building", vec![], vec![p.into()], vec![])),
            ],
            vertices,
        }
    }

    #[test]
    fn a_document_renumbers_each_features_indices_and_joins_shared_parents() {
        let mut d = Document::new(Frame { translate: [0.0; 3] }, None);
        d.add(part("B", "B-0", vec![[0, 0, 0], [1, 0, 0], [0, 1, 0]]));
        d.add(part("B", "B-1", vec![[5, 0, 0], [6, 0, 0], [5, 1, 0]]));
        assert_eq!(d.vertices().len(), 6);
        let tris = |d: &Document, id: &str| d.object(id).unwrap().geometry[0].built().unwrap().boundaries.clone();
        assert_eq!(tris(&d, "B-0"), vec![[0, 1, 2]]);
        assert_eq!(tris(&d, "B-1"), vec![[3, 4, 5]]);
        assert_eq!(d.object("B").unwrap().children, vec!["B-0".to_string(), "B-1".to_string()]);
        // join does the same for the parts of one stream feature.
        let mut a = part("B", "B-0", vec![[0, 0, 0], [1, 0, 0], [0, 1, 0]]);
        join(&mut a, part("B", "B-1", vec![[5, 0, 0], [6, 0, 0], [5, 1, 0]]));
        assert_eq!(a.objects, d.objects);
        assert_eq!(a.vertices, d.vertices());
        // A corner two features share is written once.
        let mut e = Document::new(Frame { translate: [0.0; 3] }, None);
        e.add(part("B", "B-0", vec![[0, 0, 0], [1, 0, 0], [0, 1, 0]]));
        e.add(part("C", "C-0", vec![[1, 0, 0], [2, 0, 0], [1, 1, 0]]));
        assert_eq!(e.vertices().len(), 5);
        assert_eq!(tris(&e, "C-0"), vec![[1, 3, 4]]);
        // Written as CityJSON: each triangle a surface of one ring.
        let v: Value = serde_json::from_slice(&e.to_bytes()).unwrap();
        assert_eq!(v["CityObjects"]["C-0"]["geometry"][0]["boundaries"], json!([[[1, 3, 4]]]));
        assert_eq!(v["CityObjects"]["C"]["children"], json!(["C-0"]));
        assert_eq!(v["vertices"].as_array().unwrap().len(), 5);
    }

    #[test]
    fn a_frame_keeps_the_files_origin_else_the_metre_below_the_buildings() {
        let with = Provenance { translate: Some([85000.5, 446000.25, 1.0]), ..Default::default() };
        assert_eq!(Frame::of(&with, DVec3::new(1.0, 2.0, 3.0)).translate, [85000.5, 446000.25, 1.0]);
        let without = Provenance::default();
        assert_eq!(Frame::of(&without, DVec3::new(10.7, -3.2, 0.4)).translate, [10.0, -4.0, 0.0]);
    }
}
