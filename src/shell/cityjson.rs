//! CityJSON 1.0, 1.1, 2.0 and CityJSONSeq (`.jsonl`: a header line, then one CityJSONFeature
//! per line). Every CityObject with 3D geometry (LoD ≥ 1) becomes a shell, from its highest LoD
//! unless `--lod` says which. `transform` applied, inner rings kept as holes, semantic surface
//! types kept as each face's source label. Own serde_json reading: `boundaries` is decoded by the
//! geometry type's nesting depth (MultiSurface 3, Solid 4, MultiSolid 5).

use std::collections::HashMap;
use std::path::Path;

use glam::DVec3;
use serde_json::Value;

use super::{FaceSource, LoadOptions, RawFace, RawShell, check_finite, limits};
use crate::error::{LoadError, LoadErrorKind, Location};

const FORMAT: &str = "CityJSON";

fn malformed(message: impl Into<String>) -> LoadErrorKind {
    LoadErrorKind::Malformed { format: FORMAT, message: message.into() }
}

/// Vertex transform of a CityJSON file (identity when absent, as CityJSON 1.0 allows).
#[derive(Clone, Copy)]
struct Transform {
    scale: DVec3,
    translate: DVec3,
    /// The largest scale, when the file has a transform, at most a centimetre (a coarser
    /// transform is a file's choice of storage, not a building's precision to weld at).
    quantum: Option<f64>,
}

impl Transform {
    fn read(doc: &Value) -> Result<Transform, LoadErrorKind> {
        let Some(t) = doc.get("transform") else {
            return Ok(Transform { scale: DVec3::ONE, translate: DVec3::ZERO, quantum: None });
        };
        let vec3 = |key: &str| -> Result<DVec3, LoadErrorKind> {
            let a = t.get(key).and_then(Value::as_array).filter(|a| a.len() == 3);
            let a = a.ok_or_else(|| malformed(format!("transform.{key} must be an array of 3 numbers")))?;
            let mut out = [0.0; 3];
            for (o, v) in out.iter_mut().zip(a) {
                *o = v.as_f64().ok_or_else(|| malformed(format!("transform.{key} must be an array of 3 numbers")))?;
            }
            Ok(DVec3::from(out))
        };
        let scale = vec3("scale")?;
        let quantum = Some(scale.abs().max_element().min(0.01)).filter(|q| q.is_finite() && *q > 0.0);
        Ok(Transform { scale, translate: vec3("translate")?, quantum })
    }
}

fn read_vertices(
    doc: &Value,
    t: Transform,
    path: &Path,
    loc: &dyn Fn() -> Option<Location>,
) -> Result<Vec<DVec3>, LoadError> {
    let err = |k| LoadError::new(path, loc(), k);
    let Some(list) = doc.get("vertices") else { return Ok(Vec::new()) };
    let list = list.as_array().ok_or_else(|| err(malformed("'vertices' must be an array")))?;
    if list.len() > limits::MAX_VERTICES {
        return Err(err(LoadErrorKind::TooLarge { what: "vertices", value: list.len(), limit: limits::MAX_VERTICES }));
    }
    let mut out = Vec::with_capacity(list.len());
    for (i, v) in list.iter().enumerate() {
        let a = v
            .as_array()
            .filter(|a| a.len() >= 3)
            .ok_or_else(|| err(malformed(format!("vertex {i} is not [x, y, z]"))))?;
        let mut c = [0.0; 3];
        for (o, x) in c.iter_mut().zip(a) {
            *o = x
                .as_f64()
                .ok_or_else(|| err(malformed(format!("vertex {i} has a coordinate that is not a number"))))?;
        }
        out.push(check_finite(DVec3::from(c) * t.scale + t.translate, path, loc())?);
    }
    Ok(out)
}

fn parse_json(path: &Path, bytes: &[u8], line_offset: usize) -> Result<Value, LoadError> {
    serde_json::from_slice(bytes).map_err(|e| {
        let kind = if e.is_eof() { malformed(format!("the file ends early ({e})")) } else { malformed(e.to_string()) };
        LoadError::new(path, Some(Location::Line(e.line() + line_offset)), kind)
    })
}

fn check_type(doc: &Value, want: &str, path: &Path, loc: Option<Location>) -> Result<(), LoadError> {
    match doc.get("type").and_then(Value::as_str) {
        Some(t) if t == want => Ok(()),
        Some(t) => Err(LoadError::new(path, loc, malformed(format!("type is '{t}', expected '{want}'")))),
        None => Err(LoadError::new(path, loc, malformed(format!("no \"type\": \"{want}\" member")))),
    }
}

pub fn parse(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let doc = parse_json(path, bytes, 0)?;
    check_type(&doc, "CityJSON", path, None)?;
    let t = Transform::read(&doc).map_err(|k| LoadError::new(path, None, k))?;
    let vertices = read_vertices(&doc, t, path, &|| None)?;
    let frame = file_frame(&doc);
    let objects = doc
        .get("CityObjects")
        .and_then(Value::as_object)
        .ok_or_else(|| LoadError::new(path, None, malformed("no 'CityObjects' object")))?;
    let mut shells = Vec::new();
    for (id, obj) in objects {
        if let Some(mut s) = object_shell(id, obj, &vertices, t.quantum, opts)
            .map_err(|k| LoadError::new(path, Some(Location::Object(id.clone())), k))?
        {
            describe(&mut s, id, objects, &vertices, &frame);
            shells.push(s);
        }
    }
    finish(path, shells, opts, objects.keys().map(String::as_str).collect())
}

pub fn parse_seq(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let mut r = SeqReader::new(path, bytes, opts)?;
    let mut shells = Vec::new();
    let mut ids: Vec<String> = Vec::new();
    while let Some(line) = r.next_line() {
        let (ln, bytes) = line?;
        let (these, found) = r.feature(ln, &bytes)?;
        ids.extend(these);
        shells.extend(found);
    }
    finish(path, shells, opts, ids.iter().map(String::as_str).collect())
}

/// A CityJSONSeq stream read one feature at a time (`batch`): what it holds is one line, so a
/// stream of any length reads in the memory of its largest feature. Each feature is checked as
/// [`parse_seq`] checks a whole file; a bad feature is an error for that feature alone, and the
/// next one reads on.
pub struct SeqReader<R: std::io::BufRead> {
    path: std::path::PathBuf,
    input: R,
    t: Transform,
    /// The header's reference system and coordinate origin.
    frame: (Option<String>, Option<[f64; 3]>),
    /// Lines read so far (the next line's number is `line + 1`).
    line: usize,
    opts: LoadOptions,
}

impl<R: std::io::BufRead> SeqReader<R> {
    /// Reads the header line (the `CityJSON` object with the transform).
    pub fn new(path: &Path, input: R, opts: &LoadOptions) -> Result<Self, LoadError> {
        let mut r = SeqReader {
            path: path.to_path_buf(),
            input,
            t: Transform { scale: DVec3::ONE, translate: DVec3::ZERO, quantum: None },
            frame: (None, None),
            line: 0,
            opts: opts.clone(),
        };
        let Some(head) = r.next_line() else { return Err(LoadError::new(path, None, LoadErrorKind::Empty)) };
        let (ln, bytes) = head?;
        let head = parse_json(path, &bytes, ln - 1)?;
        check_type(&head, "CityJSON", path, Some(Location::Line(ln)))?;
        r.t = Transform::read(&head).map_err(|k| LoadError::new(path, Some(Location::Line(ln)), k))?;
        r.frame = file_frame(&head);
        Ok(r)
    }

    /// The next non-blank line and its number.
    fn next_line(&mut self) -> Option<Result<(usize, Vec<u8>), LoadError>> {
        use std::io::{BufRead, Read};
        loop {
            let mut buf = Vec::new();
            let read = (&mut self.input).take(limits::MAX_FILE_BYTES + 1).read_until(b'\n', &mut buf);
            self.line += 1;
            match read {
                Ok(0) => return None,
                Ok(n) if n as u64 > limits::MAX_FILE_BYTES => {
                    let kind = LoadErrorKind::TooLarge {
                        what: "bytes in one line",
                        value: n,
                        limit: limits::MAX_FILE_BYTES as usize,
                    };
                    return Some(Err(LoadError::new(&self.path, Some(Location::Line(self.line)), kind)));
                }
                Ok(_) if buf.iter().all(u8::is_ascii_whitespace) => continue,
                Ok(_) => return Some(Ok((self.line, buf))),
                Err(e) => return Some(Err(LoadError::new(&self.path, None, LoadErrorKind::Io(e)))),
            }
        }
    }

    /// The next feature: its line and its shells (one per CityObject with 3D geometry at the
    /// chosen LoD, in the feature's order; none for a feature without), or `None` at the end.
    pub fn next_feature(&mut self) -> Option<(usize, Result<Vec<RawShell>, LoadError>)> {
        let (ln, bytes) = match self.next_line()? {
            Ok(l) => l,
            Err(e) => return Some((self.line, Err(e))),
        };
        Some((ln, self.feature(ln, &bytes).map(|(_, shells)| shells)))
    }

    /// A feature's object ids (all of them) and shells.
    fn feature(&self, ln: usize, bytes: &[u8]) -> Result<(Vec<String>, Vec<RawShell>), LoadError> {
        let path = self.path.as_path();
        let feature = parse_json(path, bytes, ln - 1)?;
        check_type(&feature, "CityJSONFeature", path, Some(Location::Line(ln)))?;
        let vertices = read_vertices(&feature, self.t, path, &|| Some(Location::Line(ln)))?;
        let objects = feature.get("CityObjects").and_then(Value::as_object).ok_or_else(|| {
            LoadError::new(path, Some(Location::Line(ln)), malformed("feature has no 'CityObjects' object"))
        })?;
        let mut shells = Vec::new();
        for (id, obj) in objects {
            let loc = || Some(Location::LineObject(ln, id.clone()));
            if let Some(mut s) = object_shell(id, obj, &vertices, self.t.quantum, &self.opts)
                .map_err(|k| LoadError::new(path, loc(), k))?
            {
                describe(&mut s, id, objects, &vertices, &self.frame);
                super::shell_coordinates(&s, true).map_err(|k| LoadError::new(path, loc(), k))?;
                shells.push(s);
            }
        }
        Ok((objects.keys().cloned().collect(), shells))
    }
}

/// An object and its ancestors (a 3D BAG `BuildingPart`, then its `Building`), each with its
/// own type and attributes, up to 8 levels.
fn lineage_of(id: &str, objects: &serde_json::Map<String, Value>, vertices: &[DVec3]) -> Vec<super::CityObjectInfo> {
    let mut chain: Vec<super::CityObjectInfo> = Vec::new();
    let mut cur = Some(id);
    while let Some(k) = cur.filter(|k| chain.len() < 8 && !chain.iter().any(|c| c.id == *k)) {
        let obj = objects.get(k);
        chain.push(super::CityObjectInfo {
            id: k.to_string(),
            kind: obj.and_then(|o| o.get("type")).and_then(Value::as_str).unwrap_or_default().to_string(),
            attributes: obj.and_then(|o| o.get("attributes")).and_then(Value::as_object).cloned().unwrap_or_default(),
            ..Default::default()
        });
        if let (Some(o), Some(info)) = (obj, chain.last_mut()) {
            (info.geometry, info.vertices) = below_lod3(k, o, vertices);
        }
        cur = obj
            .and_then(|o| o.get("parents"))
            .and_then(Value::as_array)
            .and_then(|p| p.first())
            .and_then(Value::as_str);
    }
    chain
}

/// An object's own geometries below LoD 3 (not templates), without their appearances, their
/// boundaries renumbered into the vertices they use (world coordinates). A geometry whose
/// boundaries are not arrays of vertex indices in range is left out (with a warning): the
/// shell's own geometry is checked where it is read.
fn below_lod3(id: &str, obj: &Value, vertices: &[DVec3]) -> (Vec<Value>, Vec<DVec3>) {
    let mut used: Vec<DVec3> = Vec::new();
    let mut index: rustc_hash::FxHashMap<u64, u64> = Default::default();
    let mut out = Vec::new();
    let geoms = obj.get("geometry").and_then(Value::as_array).map(Vec::as_slice).unwrap_or_default();
    for g in geoms {
        let Some(lod) = lod_text(g).filter(|l| l.parse::<f64>().is_ok_and(|l| l < 3.0)) else { continue };
        if g.get("type").and_then(Value::as_str) == Some("GeometryInstance") {
            continue;
        }
        let Some(mut copy) = g.as_object().cloned() else { continue };
        copy.remove("material");
        copy.remove("texture");
        // CityJSON 1.0 wrote the LoD as a number; 2.0 as text.
        copy.insert("lod".into(), Value::String(lod));
        let Some(b) = copy.get_mut("boundaries").filter(|b| indices_in_range(b, vertices.len())) else {
            tracing::warn!(
                "object '{id}': a geometry with boundaries that are not vertex indices in range is not copied"
            );
            continue;
        };
        renumber(b, vertices, &mut used, &mut index);
        out.push(Value::Object(copy));
    }
    (out, used)
}

/// Whether `b` is an array of vertex indices below `n` and of such arrays.
fn indices_in_range(b: &Value, n: usize) -> bool {
    let fits = |v: &Value| v.as_u64().map_or_else(|| indices_in_range(v, n), |i| (i as usize) < n);
    b.as_array().is_some_and(|items| items.iter().all(fits))
}

/// Every vertex index in `b` (checked by [`indices_in_range`]) replaced by its index in `used`.
fn renumber(b: &mut Value, vertices: &[DVec3], used: &mut Vec<DVec3>, index: &mut rustc_hash::FxHashMap<u64, u64>) {
    match b {
        Value::Array(items) => items.iter_mut().for_each(|v| renumber(v, vertices, used, index)),
        Value::Number(n) => {
            if let Some(i) = n.as_u64() {
                let j = *index.entry(i).or_insert_with(|| {
                    used.push(vertices[i as usize]);
                    used.len() as u64 - 1
                });
                *b = Value::from(j);
            }
        }
        _ => {}
    }
}

/// An object's attributes with its parents' under them (a 3D BAG `BuildingPart` has none of
/// its own; its `Building` has the construction year): the farthest ancestor's first, the
/// object's own last.
pub(super) fn merged_attributes(lineage: &[super::CityObjectInfo]) -> serde_json::Map<String, Value> {
    let mut out = serde_json::Map::new();
    for o in lineage.iter().rev() {
        out.extend(o.attributes.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    out
}

/// The file's coordinate reference system and its coordinate origin.
fn file_frame(doc: &Value) -> (Option<String>, Option<[f64; 3]>) {
    let crs = doc.get("metadata").and_then(|m| m.get("referenceSystem")).and_then(Value::as_str).map(str::to_string);
    let translate = doc.get("transform").and_then(|t| t.get("translate")).and_then(Value::as_array).and_then(|a| {
        let v: Vec<f64> = a.iter().filter_map(Value::as_f64).collect();
        <[f64; 3]>::try_from(v).ok()
    });
    (crs, translate)
}

/// Fills a shell's attributes and provenance from its object.
fn describe(
    s: &mut RawShell,
    id: &str,
    objects: &serde_json::Map<String, Value>,
    vertices: &[DVec3],
    frame: &(Option<String>, Option<[f64; 3]>),
) {
    let lineage = lineage_of(id, objects, vertices);
    s.attributes = merged_attributes(&lineage);
    s.provenance = super::Provenance { lineage, crs: frame.0.clone(), translate: frame.1 };
}

pub(super) fn finish(
    path: &Path,
    shells: Vec<RawShell>,
    opts: &LoadOptions,
    ids: Vec<&str>,
) -> Result<Vec<RawShell>, LoadError> {
    if let Some(w) = &opts.object {
        if !ids.contains(&w.as_str()) {
            return Err(LoadError::new(
                path,
                None,
                LoadErrorKind::UnknownObject { wanted: w.clone(), hint: super::object_hint(w, &ids) },
            ));
        }
        if !shells.iter().any(|s| s.object.as_deref() == Some(w)) {
            return Err(LoadError::new(
                path,
                Some(Location::Object(w.clone())),
                LoadErrorKind::NoFaces(" with 3D geometry at the chosen LoD".into()),
            ));
        }
    }
    if shells.is_empty() {
        let lod = opts.lod.as_deref().map(|l| format!(" at LoD {l}")).unwrap_or_default();
        return Err(LoadError::new(
            path,
            None,
            LoadErrorKind::NoFaces(format!(": no CityObject has 3D geometry{lod}")),
        ));
    }
    Ok(shells)
}

/// A LoD as text ("2.2"), whether the file wrote it as a string or (CityJSON 1.0) a number.
fn lod_text(g: &Value) -> Option<String> {
    match g.get("lod")? {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

fn depth_of(kind: &str) -> Option<usize> {
    match kind {
        "MultiSurface" | "CompositeSurface" => Some(3),
        "Solid" => Some(4),
        "MultiSolid" | "CompositeSolid" => Some(5),
        _ => None,
    }
}

/// The shell of one CityObject at the chosen LoD, or `None` when it has no 3D geometry there.
fn object_shell(
    id: &str,
    obj: &Value,
    vertices: &[DVec3],
    precision: Option<f64>,
    opts: &LoadOptions,
) -> Result<Option<RawShell>, LoadErrorKind> {
    if let Some(w) = &opts.object
        && w != id
    {
        return Ok(None);
    }
    let Some(geoms) = obj.get("geometry").and_then(Value::as_array) else { return Ok(None) };
    let candidates: Vec<(&Value, String)> = geoms
        .iter()
        .filter(|g| g.get("type").and_then(Value::as_str).and_then(depth_of).is_some())
        .filter_map(|g| lod_text(g).map(|l| (g, l)))
        .filter(|(_, l)| l.parse::<f64>().is_ok_and(|x| x >= 1.0))
        .collect();
    let chosen: Vec<&Value> = match &opts.lod {
        Some(want) => candidates.iter().filter(|(_, l)| l == want).map(|(g, _)| *g).collect(),
        None => {
            let best =
                candidates.iter().map(|(_, l)| l.parse::<f64>().unwrap_or(0.0)).fold(f64::NEG_INFINITY, f64::max);
            candidates
                .iter()
                .filter(|(_, l)| l.parse::<f64>().unwrap_or(0.0) == best)
                .take(1)
                .map(|(g, _)| *g)
                .collect()
        }
    };
    if chosen.is_empty() {
        if geoms.iter().any(|g| g.get("type").and_then(Value::as_str) == Some("GeometryInstance")) {
            tracing::warn!("object '{id}': GeometryInstance (templates) is not supported, skipped");
        }
        return Ok(None);
    }
    let mut shell = RawShell { object: Some(id.to_string()), precision, ..Default::default() };
    let mut remap: HashMap<usize, u32> = HashMap::new();
    let mut surface = 0usize;
    for g in chosen {
        let kind = g.get("type").and_then(Value::as_str).unwrap_or_default();
        let depth = depth_of(kind).unwrap_or(3);
        let boundaries =
            g.get("boundaries").ok_or_else(|| malformed(format!("{kind} geometry has no 'boundaries'")))?;
        let sem = g.get("semantics");
        let sem_surfaces = sem.and_then(|s| s.get("surfaces")).and_then(Value::as_array);
        let sem_values = sem.and_then(|s| s.get("values"));
        let mut polys: Vec<(&Value, Option<&Value>)> = Vec::new();
        collect_surfaces(boundaries, sem_values, depth, &mut polys)?;
        for (poly, value) in polys {
            let rings =
                poly.as_array().ok_or_else(|| malformed(format!("surface {surface} is not an array of rings")))?;
            let mut out_rings = Vec::with_capacity(rings.len());
            for ring in rings {
                let ring = ring
                    .as_array()
                    .ok_or_else(|| malformed(format!("surface {surface} has a ring that is not an array")))?;
                let mut r = Vec::with_capacity(ring.len());
                for i in ring {
                    let i = i
                        .as_i64()
                        .ok_or_else(|| malformed(format!("surface {surface} has an index that is not an integer")))?;
                    if i < 0 || i as usize >= vertices.len() {
                        return Err(LoadErrorKind::IndexOutOfRange {
                            index: i,
                            count: vertices.len(),
                            what: "vertices",
                        });
                    }
                    let next = shell.positions.len() as u32;
                    let local = *remap.entry(i as usize).or_insert_with(|| {
                        shell.positions.push(vertices[i as usize]);
                        next
                    });
                    r.push(local);
                }
                out_rings.push(r);
            }
            if out_rings.is_empty() {
                return Err(malformed(format!("surface {surface} has no ring")));
            }
            let label = value
                .and_then(Value::as_u64)
                .and_then(|k| sem_surfaces.and_then(|s| s.get(k as usize)))
                .and_then(|s| s.get("type"))
                .and_then(Value::as_str)
                .map(str::to_string);
            shell.faces.push(RawFace {
                rings: out_rings,
                source: FaceSource {
                    object: Some(id.to_string()),
                    surface: Some(surface),
                    label,
                    line: None,
                    material: None,
                    opening: None,
                },
            });
            surface += 1;
            if shell.faces.len() > limits::MAX_FACES {
                return Err(LoadErrorKind::TooLarge {
                    what: "faces in one shell",
                    value: shell.faces.len(),
                    limit: limits::MAX_FACES,
                });
            }
        }
    }
    Ok(Some(shell))
}

/// Walk `boundaries` down to surfaces (arrays of rings), pairing each with its semantic value
/// (semantics.values has one nesting level less than boundaries).
fn collect_surfaces<'a>(
    b: &'a Value,
    sem: Option<&'a Value>,
    depth: usize,
    out: &mut Vec<(&'a Value, Option<&'a Value>)>,
) -> Result<(), LoadErrorKind> {
    if depth == 2 {
        out.push((b, sem));
        return Ok(());
    }
    let items = b.as_array().ok_or_else(|| malformed("'boundaries' is not nested as its geometry type requires"))?;
    let sems = sem.and_then(Value::as_array);
    for (k, item) in items.iter().enumerate() {
        collect_surfaces(item, sems.and_then(|a| a.get(k)), depth - 1, out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(doc: &str, opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
        parse(Path::new("t.city.json"), doc.as_bytes(), opts)
    }

    /// A wall with a window hole, as MultiSurface at LoD 2 (CityJSON 1.0 writes LoD as a number),
    /// and a LoD 1 block that must not be chosen by default.
    const DOC: &str = r#"{"type":"CityJSON","version":"1.0",
      "transform":{"scale":[0.01,0.01,0.01],"translate":[1000,2000,10]},
      "vertices":[[0,0,0],[400,0,0],[400,0,300],[0,0,300],[100,0,100],[100,0,200],[200,0,200],[200,0,100],[0,100,0]],
      "CityObjects":{
        "w":{"type":"Building","geometry":[
          {"type":"MultiSurface","lod":1,"boundaries":[[[0,1,8]]]},
          {"type":"MultiSurface","lod":2,"boundaries":[[[0,1,2,3],[4,5,6,7]],[[0,8,1]]],
           "semantics":{"surfaces":[{"type":"WallSurface"},{"type":"GroundSurface"}],"values":[0,null]}}]},
        "empty":{"type":"Building"}
      }}"#;

    #[test]
    fn holes_transform_semantics_and_lod() {
        let shells = read(DOC, &LoadOptions::default()).unwrap();
        assert_eq!(shells.len(), 1, "objects without 3D geometry give no shell");
        let s = &shells[0];
        assert_eq!(s.faces.len(), 2);
        assert_eq!(s.faces[0].rings.len(), 2, "the window is a hole");
        assert_eq!(s.faces[0].source.label.as_deref(), Some("WallSurface"));
        assert_eq!(s.faces[1].source.label, None, "a null semantic value is no label");
        assert_eq!(s.faces[1].source.surface, Some(1));
        // transform applied: vertex 2 = (400, 0, 300) × 0.01 + (1000, 2000, 10).
        let p = s.positions[s.faces[0].rings[0][2] as usize];
        assert!((p - DVec3::new(1004.0, 2000.0, 13.0)).length() < 1e-9);
        let lod1 = read(DOC, &LoadOptions { lod: Some("1".into()), ..Default::default() }).unwrap();
        assert_eq!(lod1[0].faces.len(), 1);
    }

    #[test]
    fn solids_and_multisolids_are_flattened_in_order() {
        let doc = r#"{"type":"CityJSON","version":"2.0","vertices":[[0,0,0],[1,0,0],[0,1,0],[0,0,1]],
          "CityObjects":{"s":{"type":"Building","geometry":[{"type":"MultiSolid","lod":"2.2",
            "boundaries":[[[[[0,2,1]],[[0,1,3]]]],[[[[1,2,3]],[[2,0,3]]]]],
            "semantics":{"surfaces":[{"type":"RoofSurface"}],"values":[[[null,0]],[[0,null]]]}}]}}}"#;
        let s = &read(doc, &LoadOptions::default()).unwrap()[0];
        assert_eq!(s.faces.len(), 4);
        let labels: Vec<Option<&str>> = s.faces.iter().map(|f| f.source.label.as_deref()).collect();
        assert_eq!(labels, vec![None, Some("RoofSurface"), Some("RoofSurface"), None]);
        assert_eq!(s.faces.iter().map(|f| f.source.surface.unwrap()).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    }

    #[test]
    fn seq_errors_name_the_line_and_object() {
        let text = concat!(
            r#"{"type":"CityJSON","version":"2.0","transform":{"scale":[1,1,1],"translate":[0,0,0]},"CityObjects":{},"vertices":[]}"#,
            "\n",
            r#"{"type":"CityJSONFeature","id":"a","CityObjects":{"a":{"type":"Building","geometry":[{"type":"MultiSurface","lod":"2","boundaries":[[[0,1,2]]]}]}},"vertices":[[0,0,0],[1,0,0],[0,1,0]]}"#,
            "\n",
            r#"{"type":"CityJSONFeature","id":"b","CityObjects":{"b":{"type":"Building","geometry":[{"type":"MultiSurface","lod":"2","boundaries":[[[0,1,5]]]}]}},"vertices":[[0,0,0],[1,0,0],[0,1,0]]}"#,
            "\n"
        );
        let e = parse_seq(Path::new("t.jsonl"), text.as_bytes(), &LoadOptions::default()).unwrap_err();
        assert_eq!(e.to_string(), "t.jsonl:3: object 'b': index 5 is out of range (3 vertices)");
    }
}
