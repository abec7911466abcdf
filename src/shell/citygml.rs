//! CityGML 1.0, 2.0 and 3.0 (`.gml`, `.xml`, or sniffed by its `CityModel` root) through
//! `quick-xml`'s pull reader: one pass over the events, keeping only the polygons of buildings.
//!
//! - Objects: every `Building` and `BuildingPart` is a shell of its own (as CityJSON objects are;
//!   `--object` picks one by `gml:id`); a polygon belongs to the innermost one it is in.
//! - Surfaces: the innermost thematic surface a polygon is in gives its label (`WallSurface`,
//!   `RoofSurface`, `GroundSurface`, `ClosureSurface`, `OuterCeilingSurface`,
//!   `OuterFloorSurface`, `BuildingInstallation`, and `Window` / `Door` for 1.0/2.0 openings and
//!   3.0 `WindowSurface` / `DoorSurface` filling surfaces). Interiors (rooms, furniture, interior
//!   installations and their surfaces) are left out of the shell.
//! - Geometry: `gml:Polygon` exterior and interiors (`posList` with `srsDimension`, `pos`, 1.0's
//!   `coordinates`) under any `lodN…` property (Solid, MultiSurface, CompositeSurface,
//!   OrientableSurface, whose `-` orientation reverses its rings). A member given as
//!   `xlink:href="#id"` refers to a polygon defined elsewhere: the polygon is taken once, where it
//!   is defined, and takes the label of a thematic surface that refers to it. The LoD is chosen
//!   as for CityJSON: the highest of each object (`--lod 3` picks one).
//! - Every face keeps its object, its index and line in the file and its label, so `eval` can
//!   score real openings.
//! - Each object's polygons at LoD 1 and 2 are kept in its provenance as CityJSON geometries (a
//!   `MultiSurface` per LoD, labels as semantic surfaces) for the CityJSON writer to copy.
//!
//! Errors name the line: malformed XML, a ring of fewer than 3 points, a coordinate that is not
//! a number, an `xlink:href` that no polygon's `gml:id` answers.

use std::collections::HashMap;
use std::io::BufRead;
use std::path::Path;

use glam::DVec3;
use quick_xml::events::{BytesStart, Event};

use super::{FaceSource, LoadOptions, RawFace, RawShell, limits};
use crate::error::{LoadError, LoadErrorKind, Location};
use crate::num::Clamp;

fn malformed(message: impl Into<String>) -> LoadErrorKind {
    LoadErrorKind::Malformed { format: "CityGML", message: message.into() }
}

/// Elements whose content is inside the building, or not part of its shell.
const SKIPPED: [&str; 14] = [
    "interiorRoom",
    "Room",
    "BuildingRoom",
    "buildingRoom",
    "interiorFurniture",
    "BuildingFurniture",
    "buildingFurniture",
    "interiorBuildingInstallation",
    "IntBuildingInstallation",
    "InteriorWallSurface",
    "CeilingSurface",
    "FloorSurface",
    "InteriorFurniture",
    "appearance",
];

/// The label a thematic surface element gives its polygons.
fn surface_label(name: &str) -> Option<&'static str> {
    Some(match name {
        "WallSurface" => "WallSurface",
        "RoofSurface" => "RoofSurface",
        "GroundSurface" => "GroundSurface",
        "ClosureSurface" => "ClosureSurface",
        "OuterCeilingSurface" => "OuterCeilingSurface",
        "OuterFloorSurface" => "OuterFloorSurface",
        "Window" | "WindowSurface" => "Window",
        "Door" | "DoorSurface" => "Door",
        "BuildingInstallation" => "BuildingInstallation",
        _ => return None,
    })
}

/// `lod3MultiSurface` → 3.
fn lod_of(name: &str) -> Option<u8> {
    let rest = name.strip_prefix("lod")?;
    let d = rest.chars().next()?.to_digit(10)?;
    (rest.len() > 1 && d <= 4).then_some(d as u8)
}

struct Poly {
    id: Option<String>,
    object: usize,
    lod: u8,
    label: Option<&'static str>,
    /// The outermost open `Window` or `Door` element's id (or its line), if any.
    opening: Option<String>,
    reversed: bool,
    line: usize,
    rings: Vec<Vec<DVec3>>,
}

struct Ref {
    target: String,
    label: Option<&'static str>,
    line: usize,
    /// From an object `--object` leaves out: only checked to resolve.
    check_only: bool,
}

/// What one open element is, so its end undoes what its start did.
#[derive(Clone, Copy, PartialEq)]
enum Open {
    Other,
    Object,
    Surface,
    Lod,
    Orientable,
    Skip,
    Polygon,
    Ring,
    Coords,
    /// A generic attribute (`gen:stringAttribute name=…`, 3.0's `gen:StringAttribute`), its
    /// 3.0 `gen:name`, its `gen:value`.
    Generic,
    AttrName,
    AttrValue,
    /// One of a building's own attributes (`bldg:function`, `bldg:yearOfConstruction`, …).
    Field(&'static str),
}

/// The longest attribute text kept (bytes); the rest of a longer one is dropped.
const MAX_ATTRIBUTE: usize = 4096;

/// Generic attribute elements of CityGML 1.0/2.0 (`name` attribute) and 3.0 (`gen:name` child),
/// and whether their value is a number.
fn generic_kind(name: &str) -> Option<bool> {
    match name {
        "stringAttribute" | "StringAttribute" | "dateAttribute" | "DateAttribute" | "uriAttribute" | "UriAttribute"
        | "CodeAttribute" => Some(false),
        "intAttribute" | "IntAttribute" | "doubleAttribute" | "DoubleAttribute" | "measureAttribute"
        | "MeasureAttribute" => Some(true),
        _ => None,
    }
}

/// A building's own attributes, named as CityJSON names them, and whether they are numbers.
const FIELDS: [(&str, bool); 12] = [
    ("function", false),
    ("usage", false),
    ("class", false),
    ("roofType", false),
    ("yearOfConstruction", true),
    ("yearOfDemolition", true),
    ("storeysAboveGround", true),
    ("storeysBelowGround", true),
    ("measuredHeight", true),
    ("storeyHeightsAboveGround", false),
    ("name", false),
    // CityGML 3.0 (`con:`): a date; its year is also given as `yearOfConstruction`.
    ("dateOfConstruction", false),
];

/// A generic attribute being read.
struct AttrRead {
    object: usize,
    name: Option<String>,
    numeric: bool,
    value: Option<String>,
}

/// An attribute's value: a number where the attribute is numeric and its text is one.
fn attr_value(text: &str, numeric: bool) -> serde_json::Value {
    let t = text.trim();
    if numeric {
        if let Ok(i) = t.parse::<i64>() {
            return i.into();
        }
        if let Some(n) = t.parse::<f64>().ok().and_then(serde_json::Number::from_f64) {
            return n.into();
        }
    }
    t.into()
}

/// A reader that counts the newlines it has handed out, so an event's line is known without
/// keeping the file: quick-xml consumes exactly up to the end of each event.
struct Counting<R> {
    inner: R,
    newlines: usize,
}

impl<R: std::io::Read> std::io::Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.newlines += buf[..n].iter().filter(|b| **b == b'\n').count();
        Ok(n)
    }
}

impl<R: BufRead> BufRead for Counting<R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }
    fn consume(&mut self, amt: usize) {
        if let Ok(b) = self.inner.fill_buf() {
            self.newlines += b[..amt.min(b.len())].iter().filter(|c| **c == b'\n').count();
        }
        self.inner.consume(amt);
    }
}

fn attr(e: &BytesStart, local: &[u8]) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.local_name().as_ref() == local)
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

fn attr_qualified(e: &BytesStart, name: &[u8]) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == name)
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

/// A `posList`, `pos` or `coordinates` element being read: its kind, dimension, 1.0's tuple
/// and coordinate separators, and its text so far.
struct Coords {
    kind: String,
    dim: usize,
    cs: String,
    ts: String,
    text: String,
}

/// The reader's state between events.
#[derive(Default)]
struct State {
    open: Vec<Open>,
    objects: Vec<String>,
    /// Per object: `Building` or `BuildingPart`, and the object it is inside.
    kinds: Vec<&'static str>,
    parents: Vec<Option<usize>>,
    /// The first `srsName` in the file (the CityModel's envelope, or a geometry's).
    srs: Option<String>,
    object_stack: Vec<usize>,
    surfaces: Vec<&'static str>,
    /// Per open surface: the id of an opening (`Window`, `Door`), `None` for other surfaces.
    openings: Vec<Option<String>>,
    lods: Vec<u8>,
    orientation: Vec<bool>,
    skipping: usize,
    /// `srsDimension` of the open elements that set it.
    dims: Vec<(usize, usize)>,
    polygon: Option<Poly>,
    ring: Option<Vec<DVec3>>,
    /// The coordinate element being read.
    coords: Option<Coords>,
    polys: Vec<Poly>,
    refs: Vec<Ref>,
    unnamed: usize,
    /// Open geometry elements with a `gml:id` (a CompositeSurface, a MultiSurface, …) that a
    /// reference may name, and the polygons each holds.
    containers: Vec<(usize, String)>,
    groups: HashMap<String, Vec<usize>>,
    /// `--object`: the polygons of other objects are not kept, only their ids (a reference may
    /// name them), so memory holds one building whatever the file's size.
    wanted: Option<String>,
    other_ids: std::collections::HashSet<String>,
    /// Polygons kept per object, and points kept in all.
    per_object: Vec<usize>,
    points: usize,
    /// Per object: the depth of its element, and its attributes.
    object_depths: Vec<usize>,
    attributes: Vec<serde_json::Map<String, serde_json::Value>>,
    /// The generic attribute being read, and the text of the element being captured.
    attr: Option<AttrRead>,
    text: Option<String>,
}

impl State {
    fn in_object(&self) -> bool {
        self.skipping == 0 && !self.object_stack.is_empty()
    }

    /// Whether the polygons of the innermost open object are kept (every object, or `--object`).
    fn keeping(&self) -> bool {
        self.wanted.as_ref().is_none_or(|w| self.object_stack.last().and_then(|&o| self.objects.get(o)) == Some(w))
    }

    fn dim(&self) -> usize {
        self.dims.last().map(|d| d.1).unwrap_or(3)
    }

    /// An attribute element of the innermost object starts; `None` for any other element.
    fn attribute_start(&mut self, n: &str, e: &BytesStart, depth: usize) -> Option<Open> {
        let object = *self.object_stack.last()?;
        if let Some(numeric) = generic_kind(n) {
            self.attr = Some(AttrRead { object, name: attr(e, b"name"), numeric, value: None });
            return Some(Open::Generic);
        }
        if self.attr.is_some() && (n == "name" || n == "value") {
            self.text = Some(String::new());
            return Some(if n == "name" { Open::AttrName } else { Open::AttrValue });
        }
        let own = self.object_depths.last().is_some_and(|&d| depth == d + 1);
        let &(field, _) = FIELDS.iter().find(|(f, _)| own && *f == n)?;
        self.text = Some(String::new());
        Some(Open::Field(field))
    }

    /// An element starts (`empty`: it ends at once).
    fn start(&mut self, e: &BytesStart, line: usize) -> Result<Open, LoadErrorKind> {
        let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        let depth = self.open.len();
        if let Some(d) = attr(e, b"srsDimension").and_then(|d| d.trim().parse::<usize>().ok()) {
            self.dims.push((depth, d));
        }
        if self.srs.is_none()
            && let Some(srs) = attr(e, b"srsName").filter(|s| !s.trim().is_empty())
        {
            self.srs = Some(srs.trim().to_string());
        }
        if self.skipping > 0 || SKIPPED.contains(&name.as_str()) {
            self.skipping += 1;
            return Ok(Open::Skip);
        }
        if let Some(href) = attr_qualified(e, b"xlink:href").or_else(|| attr(e, b"href")) {
            if self.in_object() && !self.lods.is_empty() {
                let target = href.trim().trim_start_matches('#').to_string();
                let check_only = !self.keeping();
                if !check_only || !self.other_ids.contains(&target) {
                    self.refs.push(Ref { target, label: self.surfaces.last().copied(), line, check_only });
                }
            }
            return Ok(Open::Other);
        }
        // Attributes: the object's own, not those of its surfaces or geometry.
        if self.in_object()
            && self.surfaces.is_empty()
            && self.lods.is_empty()
            && self.keeping()
            && let Some(open) = self.attribute_start(&name, e, depth)
        {
            return Ok(open);
        }
        Ok(match name.as_str() {
            "Building" | "BuildingPart" => {
                let id = attr(e, b"id").unwrap_or_else(|| {
                    self.unnamed += 1;
                    format!("{}-{}", name, self.unnamed)
                });
                self.objects.push(id);
                self.kinds.push(if name == "Building" { "Building" } else { "BuildingPart" });
                self.parents.push(self.object_stack.last().copied());
                self.object_stack.push(self.objects.len() - 1);
                self.object_depths.push(depth);
                self.attributes.push(Default::default());
                Open::Object
            }
            _ if !self.in_object() => Open::Other,
            n if surface_label(n).is_some() => {
                let label = surface_label(n).unwrap_or("WallSurface");
                self.surfaces.push(label);
                let opening = matches!(label, "Window" | "Door");
                self.openings.push(opening.then(|| attr(e, b"id").unwrap_or_else(|| format!("line {line}"))));
                Open::Surface
            }
            n if lod_of(n).is_some() => {
                self.lods.push(lod_of(n).unwrap_or(0));
                Open::Lod
            }
            "OrientableSurface" => {
                self.orientation.push(attr(e, b"orientation").is_some_and(|o| o.trim() == "-"));
                Open::Orientable
            }
            "CompositeSurface" | "MultiSurface" | "Surface" | "Shell" | "Solid" | "TriangulatedSurface"
                if let Some(id) = attr(e, b"id") =>
            {
                if self.keeping() {
                    self.containers.push((depth, id));
                } else {
                    self.other_ids.insert(id);
                }
                Open::Other
            }
            "Polygon" if !self.lods.is_empty() => {
                if self.polygon.is_some() {
                    return Err(malformed("a Polygon inside a Polygon"));
                }
                let object = *self.object_stack.last().unwrap_or(&0);
                self.polygon = Some(Poly {
                    id: attr(e, b"id"),
                    object,
                    lod: *self.lods.last().unwrap_or(&0),
                    label: self.surfaces.last().copied(),
                    opening: self.openings.iter().flatten().next().cloned(),
                    reversed: self.orientation.iter().filter(|o| **o).count() % 2 == 1,
                    line,
                    rings: Vec::new(),
                });
                Open::Polygon
            }
            "LinearRing" if self.polygon.is_some() => {
                self.ring = Some(Vec::new());
                Open::Ring
            }
            "posList" | "pos" | "coordinates" if self.ring.is_some() => {
                let dim = attr(e, b"srsDimension").and_then(|d| d.trim().parse().ok()).unwrap_or(self.dim());
                let cs = attr(e, b"cs").unwrap_or_else(|| ",".into());
                let ts = attr(e, b"ts").unwrap_or_else(|| " ".into());
                self.coords = Some(Coords { kind: name, dim, cs, ts, text: String::new() });
                Open::Coords
            }
            _ => Open::Other,
        })
    }

    fn end(&mut self, what: Open, line: usize) -> Result<(), LoadErrorKind> {
        let depth = self.open.len();
        while self.dims.last().is_some_and(|d| d.0 >= depth) {
            self.dims.pop();
        }
        while self.containers.last().is_some_and(|c| c.0 >= depth) {
            self.containers.pop();
        }
        match what {
            Open::Skip => self.skipping -= 1,
            Open::Object => {
                self.object_stack.pop();
            }
            Open::Surface => {
                self.surfaces.pop();
                self.openings.pop();
            }
            Open::Lod => {
                self.lods.pop();
            }
            Open::Orientable => {
                self.orientation.pop();
            }
            Open::Coords => {
                if let (Some(c), Some(ring)) = (self.coords.take(), self.ring.as_mut()) {
                    read_coords(&c, ring)?;
                }
            }
            Open::Ring => {
                if let (Some(mut r), Some(p)) = (self.ring.take(), self.polygon.as_mut()) {
                    if r.len() > 1 && r.first() == r.last() {
                        r.pop();
                    }
                    if r.len() < 3 {
                        return Err(malformed(format!(
                            "a ring of polygon starting on line {} has {} distinct points (at least 3 needed)",
                            p.line,
                            r.len()
                        )));
                    }
                    p.rings.push(r);
                }
            }
            Open::Polygon => {
                if let Some(mut p) = self.polygon.take() {
                    if p.rings.is_empty() {
                        return Err(malformed(format!("the polygon ending on line {line} has no ring")));
                    }
                    if p.reversed {
                        for r in &mut p.rings {
                            r.reverse();
                        }
                    }
                    if !self.keeping() {
                        self.other_ids.extend(p.id);
                        return Ok(());
                    }
                    for (_, id) in &self.containers {
                        self.groups.entry(id.clone()).or_default().push(self.polys.len());
                    }
                    if self.per_object.len() <= p.object {
                        self.per_object.resize(p.object + 1, 0);
                    }
                    self.per_object[p.object] += 1;
                    if self.per_object[p.object] > limits::MAX_FACES {
                        return Err(LoadErrorKind::TooLarge {
                            what: "polygons in one building",
                            value: self.per_object[p.object],
                            limit: limits::MAX_FACES,
                        });
                    }
                    self.points += p.rings.iter().map(Vec::len).sum::<usize>();
                    if self.points > limits::MAX_VERTICES {
                        return Err(LoadErrorKind::TooLarge {
                            what: "vertex positions in one file",
                            value: self.points,
                            limit: limits::MAX_VERTICES,
                        });
                    }
                    self.polys.push(p);
                }
            }
            Open::AttrName => {
                if let Some(a) = self.attr.as_mut() {
                    a.name = self.text.take().map(|t| t.trim().to_string());
                }
            }
            Open::AttrValue => {
                if let Some(a) = self.attr.as_mut() {
                    a.value = self.text.take();
                }
            }
            Open::Generic => {
                if let Some(AttrRead { object, name: Some(name), numeric, value: Some(v) }) = self.attr.take()
                    && !name.is_empty()
                    && let Some(map) = self.attributes.get_mut(object)
                {
                    map.insert(name, attr_value(&v, numeric));
                }
            }
            Open::Field(field) => {
                let numeric = FIELDS.iter().any(|(f, n)| *f == field && *n);
                if let (Some(t), Some(&o)) = (self.text.take(), self.object_stack.last())
                    && let Some(map) = self.attributes.get_mut(o)
                {
                    // A repeated field (several `bldg:function`s) keeps its first value.
                    if field == "dateOfConstruction"
                        && let Some(year) = t.trim().get(..4).and_then(|y| y.parse::<i64>().ok())
                    {
                        map.entry("yearOfConstruction").or_insert(year.into());
                    }
                    map.entry(field).or_insert_with(|| attr_value(&t, numeric));
                }
            }
            Open::Other => {}
        }
        Ok(())
    }
}

/// Points from a `posList`, a `pos` or a 1.0 `coordinates` text, appended to `ring`.
fn read_coords(c: &Coords, ring: &mut Vec<DVec3>) -> Result<(), LoadErrorKind> {
    let Coords { kind, dim, cs, ts, text } = c;
    let (kind, dim, cs, ts) = (kind.as_str(), *dim, cs.as_str(), ts.as_str());
    let num = |s: &str| -> Result<f64, LoadErrorKind> {
        s.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| LoadErrorKind::NonFinite(format!("'{s}' in a {kind} is not a number")))
    };
    let point = |v: &[f64]| match v {
        [x, y] => DVec3::new(*x, *y, 0.0),
        [x, y, z, ..] => DVec3::new(*x, *y, *z),
        _ => DVec3::ZERO,
    };
    if kind == "coordinates" {
        let tuples: Vec<&str> = if ts.trim().is_empty() {
            text.split_whitespace().collect()
        } else {
            text.split(ts).map(str::trim).filter(|t| !t.is_empty()).collect()
        };
        for t in tuples {
            let v = t.split(cs).map(|c| num(c.trim())).collect::<Result<Vec<_>, _>>()?;
            if v.len() < 2 {
                return Err(malformed(format!("coordinate tuple '{t}' has fewer than 2 values")));
            }
            ring.push(point(&v));
        }
        return Ok(());
    }
    let v = text.split_whitespace().map(num).collect::<Result<Vec<_>, _>>()?;
    let dim = dim.clamped(2, 3);
    if v.len() % dim != 0 {
        return Err(malformed(format!("a {kind} of {} numbers is not a list of {dim}-D points", v.len())));
    }
    ring.extend(v.chunks_exact(dim).map(point));
    Ok(())
}

/// Whether bytes look like a CityGML document (its `CityModel` root near the start).
pub fn sniff(head: &str) -> bool {
    head.trim_start().starts_with('<') && head.contains("CityModel")
}

pub fn parse(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    parse_reader(path, bytes, opts)
}

/// [`parse`] from a reader, in one pass: memory holds the polygons read (with `--object`, only
/// that object's), never the file.
pub fn parse_reader(path: &Path, input: impl BufRead, opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let mut reader = quick_xml::Reader::from_reader(Counting { inner: input, newlines: 0 });
    reader.config_mut().trim_text(true);
    let mut st = State { wanted: opts.object.clone(), ..Default::default() };
    let mut buf = Vec::new();
    loop {
        let ev = reader.read_event_into(&mut buf).map_err(|e| {
            let line = reader.get_ref().newlines + 1;
            LoadError::new(path, Some(Location::Line(line)), malformed(format!("malformed XML: {e}")))
        })?;
        // The line of the event's last byte (a tag's `>`).
        let line = reader.get_ref().newlines + 1;
        let here = |k: LoadErrorKind| LoadError::new(path, Some(Location::Line(line)), k);
        match ev {
            Event::Start(e) => {
                let open = st.start(&e, line).map_err(here)?;
                st.open.push(open);
            }
            Event::Empty(e) => {
                let open = st.start(&e, line).map_err(here)?;
                st.open.push(open);
                let what = st.open.pop().unwrap_or(Open::Other);
                st.end(what, line).map_err(here)?;
            }
            Event::End(_) => {
                let what = st.open.pop().unwrap_or(Open::Other);
                st.end(what, line).map_err(here)?;
            }
            Event::Text(t) => {
                if let Some(c) = st.coords.as_mut() {
                    let s = t.decode().map_err(|e| here(malformed(format!("text is not UTF-8: {e}"))))?;
                    c.text.push(' ');
                    c.text.push_str(&s);
                } else if let Some(text) = st.text.as_mut().filter(|t| t.len() < MAX_ATTRIBUTE) {
                    let s = t.decode().map_err(|e| here(malformed(format!("text is not UTF-8: {e}"))))?;
                    text.push_str(&s);
                }
            }
            Event::Eof => break,
            _ => {}
        }
        buf.clear();
    }
    if !st.open.is_empty() {
        return Err(LoadError::new(path, None, malformed("the file ends inside an element")));
    }
    // References: a polygon is taken where it is defined; a thematic surface referring to it
    // gives it its label.
    let mut by_id: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, p) in st.polys.iter().enumerate() {
        if let Some(id) = p.id.as_deref() {
            by_id.entry(id).or_default().push(i);
        }
    }
    for (id, g) in &st.groups {
        by_id.entry(id.as_str()).or_default().extend(g.iter().copied());
    }
    let mut labels: Vec<(usize, &'static str)> = Vec::new();
    for r in &st.refs {
        let Some(found) = by_id.get(r.target.as_str()) else {
            if st.other_ids.contains(&r.target) {
                continue;
            }
            return Err(LoadError::new(
                path,
                Some(Location::Line(r.line)),
                malformed(format!("xlink:href '#{}' names no polygon or surface in this file", r.target)),
            ));
        };
        if let (Some(l), false) = (r.label, r.check_only) {
            labels.extend(found.iter().map(|&i| (i, l)));
        }
    }
    for (i, l) in labels {
        if st.polys[i].label.is_none() {
            st.polys[i].label = Some(l);
        }
    }
    let mut lower: Vec<Vec<&Poly>> = (0..st.objects.len()).map(|_| Vec::new()).collect();
    for p in st.polys.iter().filter(|p| (1..3).contains(&p.lod)) {
        lower[p.object].push(p);
    }
    let want: Option<u8> = opts.lod.as_deref().and_then(|l| l.trim().chars().next()?.to_digit(10)).map(|d| d as u8);
    let mut shells = Vec::new();
    let mut by_object: Vec<Vec<&Poly>> = (0..st.objects.len()).map(|_| Vec::new()).collect();
    for p in st.polys.iter().filter(|p| p.lod >= 1) {
        by_object[p.object].push(p);
    }
    for (oi, id) in st.objects.iter().enumerate() {
        if opts.object.as_ref().is_some_and(|w| w != id) {
            continue;
        }
        let mine = std::mem::take(&mut by_object[oi]);
        let lod = match want {
            Some(w) => w,
            None => match mine.iter().map(|p| p.lod).max() {
                Some(l) => l,
                None => continue,
            },
        };
        let mut shell = RawShell { object: Some(id.clone()), ..Default::default() };
        shell.provenance.crs = st.srs.clone();
        let mut cur = Some(oi);
        while let Some(o) = cur.filter(|_| shell.provenance.lineage.len() < 8) {
            let (geometry, vertices) = lower_geometry(&lower[o]);
            shell.provenance.lineage.push(super::CityObjectInfo {
                id: st.objects[o].clone(),
                kind: st.kinds[o].to_string(),
                attributes: st.attributes.get(o).cloned().unwrap_or_default(),
                geometry,
                vertices,
            });
            cur = st.parents[o];
        }
        shell.attributes = super::cityjson::merged_attributes(&shell.provenance.lineage);
        for (k, p) in mine.into_iter().filter(|p| p.lod == lod).enumerate() {
            let mut rings = Vec::with_capacity(p.rings.len());
            for r in &p.rings {
                let base = shell.positions.len() as u32;
                shell.positions.extend(r.iter().copied());
                rings.push((base..base + r.len() as u32).collect());
            }
            shell.faces.push(RawFace {
                rings,
                source: FaceSource {
                    object: Some(id.clone()),
                    surface: Some(k),
                    label: p.label.map(str::to_string),
                    line: Some(p.line),
                    material: None,
                    opening: p.opening.clone(),
                },
            });
        }
        if !shell.faces.is_empty() {
            shells.push(shell);
        }
    }
    super::cityjson::finish(path, shells, opts, st.objects.iter().map(String::as_str).collect())
}

/// An object's own polygons at LoD 1 and 2 as CityJSON geometries for the CityJSON writer: a
/// `MultiSurface` per LoD (holes kept), each polygon's thematic surface as its semantic surface
/// (one per type), the boundaries indexing the returned vertices (world coordinates).
fn lower_geometry(polys: &[&Poly]) -> (Vec<serde_json::Value>, Vec<DVec3>) {
    use serde_json::{Value, json};
    let mut lods: Vec<u8> = polys.iter().map(|p| p.lod).collect();
    lods.sort_unstable();
    lods.dedup();
    let mut vertices = Vec::new();
    let mut out = Vec::new();
    for lod in lods {
        let (mut boundaries, mut values, mut types) = (Vec::new(), Vec::new(), Vec::<&str>::new());
        for p in polys.iter().filter(|p| p.lod == lod) {
            let rings: Vec<Vec<usize>> = p
                .rings
                .iter()
                .map(|r| {
                    let base = vertices.len();
                    vertices.extend_from_slice(r);
                    (base..vertices.len()).collect()
                })
                .collect();
            boundaries.push(rings);
            let sem = p.label.filter(|l| *l != "BuildingInstallation");
            values.push(sem.map(|l| match types.iter().position(|t| *t == l) {
                Some(i) => i,
                None => {
                    types.push(l);
                    types.len() - 1
                }
            }));
        }
        let mut g = json!({"type": "MultiSurface", "lod": lod.to_string(), "boundaries": boundaries});
        if !types.is_empty() {
            let surfaces: Vec<Value> = types.iter().map(|t| json!({"type": t})).collect();
            g["semantics"] = json!({"surfaces": surfaces, "values": values});
        }
        out.push(g);
    }
    (out, vertices)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(doc: &str) -> Result<Vec<RawShell>, LoadError> {
        parse(Path::new("t.gml"), doc.as_bytes(), &LoadOptions::default())
    }

    const HEAD: &str = r#"<?xml version="1.0"?>
<core:CityModel xmlns:core="http://www.opengis.net/citygml/2.0" xmlns:bldg="http://www.opengis.net/citygml/building/2.0" xmlns:gml="http://www.opengis.net/gml" xmlns:xlink="http://www.w3.org/1999/xlink">
<core:cityObjectMember><bldg:Building gml:id="B1">"#;
    const TAIL: &str = "</bldg:Building></core:cityObjectMember></core:CityModel>";

    fn square(id: &str, z: f64) -> String {
        format!(
            r#"<gml:Polygon gml:id="{id}"><gml:exterior><gml:LinearRing><gml:posList srsDimension="3">0 0 {z} 1 0 {z} 1 1 {z} 0 1 {z} 0 0 {z}</gml:posList></gml:LinearRing></gml:exterior></gml:Polygon>"#
        )
    }

    #[test]
    fn a_buildings_own_and_generic_attributes_are_read_and_its_surfaces_are_not() {
        let doc = format!(
            r#"{HEAD}<gml:name>Rathaus</gml:name>
<gen:stringAttribute name="Gemeinde"><gen:value>09563000</gen:value></gen:stringAttribute>
<gen:doubleAttribute name="HoeheDach"><gen:value>14.5</gen:value></gen:doubleAttribute>
<genericAttribute><gen:IntAttribute><gen:name>Geschosse</gen:name><gen:value>3</gen:value></gen:IntAttribute></genericAttribute>
<bldg:function>1000</bldg:function><bldg:function>2000</bldg:function>
<bldg:yearOfConstruction>1911</bldg:yearOfConstruction><bldg:measuredHeight uom="m">12.5</bldg:measuredHeight>
<bldg:boundedBy><bldg:RoofSurface><gen:stringAttribute name="Gemeinde"><gen:value>not mine</gen:value></gen:stringAttribute><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>{}</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:RoofSurface></bldg:boundedBy>
<bldg:consistsOfBuildingPart><bldg:BuildingPart gml:id="P1"><bldg:roofType>1030</bldg:roofType><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>{}</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:BuildingPart></bldg:consistsOfBuildingPart>
{TAIL}"#,
            square("r", 1.0),
            square("p", 2.0)
        );
        let shells = read(&doc).unwrap();
        let b = shells.iter().find(|s| s.object.as_deref() == Some("B1")).unwrap();
        let a = &b.attributes;
        assert_eq!(a["name"], "Rathaus");
        assert_eq!(a["Gemeinde"], "09563000", "a string keeps its leading zero; the roof's is not the building's");
        assert_eq!(a["HoeheDach"], 14.5);
        assert_eq!(a["Geschosse"], 3);
        assert_eq!(a["function"], "1000");
        assert_eq!(a["yearOfConstruction"], 1911);
        assert_eq!(a["measuredHeight"], 12.5);
        assert!(!a.contains_key("roofType"), "the part's attribute is the part's");
        let p = shells.iter().find(|s| s.object.as_deref() == Some("P1")).unwrap();
        assert_eq!(p.attributes["roofType"], "1030");
        assert_eq!(p.attributes["yearOfConstruction"], 1911, "a part inherits its building's");
        assert_eq!(p.provenance.lineage[1].attributes["function"], "1000");
    }

    #[test]
    fn a_solid_of_references_does_not_double_the_surfaces_and_gives_their_labels() {
        let doc = format!(
            r##"{HEAD}<bldg:lod2Solid><gml:Solid><gml:exterior><gml:CompositeSurface>
<gml:surfaceMember xlink:href="#r"/><gml:surfaceMember xlink:href="#g"/>
</gml:CompositeSurface></gml:exterior></gml:Solid></bldg:lod2Solid>
<bldg:boundedBy><bldg:RoofSurface><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>{}</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:RoofSurface></bldg:boundedBy>
<bldg:boundedBy><bldg:GroundSurface><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember><gml:OrientableSurface orientation="-"><gml:baseSurface>{}</gml:baseSurface></gml:OrientableSurface></gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:GroundSurface></bldg:boundedBy>
{TAIL}"##,
            square("r", 3.0),
            square("g", 0.0)
        );
        let s = read(&doc).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].object.as_deref(), Some("B1"));
        let labels: Vec<_> = s[0].faces.iter().map(|f| f.source.label.clone().unwrap()).collect();
        assert_eq!(labels, ["RoofSurface", "GroundSurface"]);
        // The ground's orientation "-" reverses its ring: it faces down.
        let g = &s[0].faces[1].rings[0];
        let p: Vec<DVec3> = g.iter().map(|&i| s[0].positions[i as usize]).collect();
        assert!(crate::geom::ring_area_vector2(&p).z < 0.0);
        assert!(s[0].faces[0].source.line.unwrap() > 3);
    }

    #[test]
    fn errors_name_the_line() {
        let bad_ref = format!(
            r##"{HEAD}<bldg:lod2MultiSurface><gml:MultiSurface>
<gml:surfaceMember xlink:href="#nowhere"/></gml:MultiSurface></bldg:lod2MultiSurface>{TAIL}"##
        );
        let e = read(&bad_ref).unwrap_err().to_string();
        assert!(e.starts_with("t.gml:4:") && e.contains("#nowhere"), "{e}");
        let bad_num = format!(
            "{HEAD}<bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>\n{}</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface>{TAIL}",
            square("a", 0.0).replace("1 1 0", "1 x 0")
        );
        let e = read(&bad_num).unwrap_err().to_string();
        assert!(e.starts_with("t.gml:4:") && e.contains("'x'"), "{e}");
        let short = format!(
            "{HEAD}<bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>\n<gml:Polygon><gml:exterior><gml:LinearRing><gml:posList>0 0 0 1 0 0 0 0 0</gml:posList></gml:LinearRing></gml:exterior></gml:Polygon></gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface>{TAIL}"
        );
        let e = read(&short).unwrap_err().to_string();
        assert!(e.starts_with("t.gml:4:") && e.contains("at least 3"), "{e}");
        let e = read(&format!("{HEAD}<bldg:lod2MultiSurface></bldg:lod2Solid>{TAIL}")).unwrap_err().to_string();
        assert!(e.contains("malformed XML"), "{e}");
    }

    #[test]
    fn with_object_other_buildings_are_checked_but_not_kept() {
        let building = |id: &str, target: &str| {
            format!(
                r##"<core:cityObjectMember><bldg:Building gml:id="{id}"><bldg:lod2Solid><gml:Solid><gml:exterior><gml:CompositeSurface><gml:surfaceMember xlink:href="#{target}"/></gml:CompositeSurface></gml:exterior></gml:Solid></bldg:lod2Solid>
<bldg:boundedBy><bldg:WallSurface><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>{}</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:WallSurface></bldg:boundedBy></bldg:Building></core:cityObjectMember>"##,
                square(&format!("{id}p"), 0.0)
            )
        };
        let head = HEAD.split("<core:cityObjectMember>").next().unwrap_or_default();
        let doc = |a: &str| format!("{head}{}{}</core:CityModel>", building("A", a), building("B", "Bp"));
        let opts = LoadOptions { object: Some("B".into()), ..Default::default() };
        let s = parse(Path::new("t.gml"), doc("Ap").as_bytes(), &opts).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].object.as_deref(), Some("B"));
        assert_eq!(s[0].faces.len(), 1);
        // A reference in a building left out must still resolve.
        let e = parse(Path::new("t.gml"), doc("nowhere").as_bytes(), &opts).unwrap_err().to_string();
        assert!(e.contains("#nowhere"), "{e}");
    }

    #[test]
    fn citygml_1_coordinates_and_the_lod_choice() {
        let poly = |z: f64| {
            format!(
                "<gml:Polygon><gml:exterior><gml:LinearRing><gml:coordinates>0,0,{z} 2,0,{z} 2,2,{z} 0,0,{z}</gml:coordinates></gml:LinearRing></gml:exterior></gml:Polygon>"
            )
        };
        let doc = format!(
            "{HEAD}<bldg:lod1Solid><gml:Solid><gml:exterior><gml:CompositeSurface><gml:surfaceMember>{}</gml:surfaceMember></gml:CompositeSurface></gml:exterior></gml:Solid></bldg:lod1Solid>\
             <bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember>{}</gml:surfaceMember><gml:surfaceMember>{}</gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface>{TAIL}",
            poly(1.0),
            poly(2.0),
            poly(3.0)
        );
        let s = read(&doc).unwrap();
        assert_eq!(s[0].faces.len(), 2, "the highest LoD");
        assert_eq!(s[0].positions[0], DVec3::new(0.0, 0.0, 2.0));
        let one =
            parse(Path::new("t.gml"), doc.as_bytes(), &LoadOptions { lod: Some("1".into()), ..Default::default() })
                .unwrap();
        assert_eq!(one[0].faces.len(), 1);
    }
}
