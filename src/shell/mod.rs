//! Shells: planar polygons with holes, sharing welded vertices, with no semantics.
//!
//! Loaders (`obj`, `gltf`, `cityjson`) read a file into [`RawShell`]s in world coordinates
//! (Z up, metres). [`topology::build_shell`] then moves each to its building-local frame, welds
//! vertices, drops degenerate faces, splits T-junctions and numbers edges — producing a [`Shell`].
//! Only this module and its loaders read files.

pub mod citygml;
pub mod cityjson;
pub mod gltf;
pub mod merge;
pub mod obj;
pub mod sides;
pub mod topology;
pub mod up;

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Serialize;

use crate::error::{LoadError, LoadErrorKind, Location};

/// Limits on what one file may hold; a file over them is refused with [`LoadErrorKind::TooLarge`].
/// Documented in `docs/limits.md`.
pub mod limits {
    /// Largest input file read, in bytes.
    pub const MAX_FILE_BYTES: u64 = 1 << 30;
    /// Most faces (polygons, or triangles for glTF) in one shell.
    pub const MAX_FACES: usize = 500_000;
    /// Most vertices in one face ring.
    pub const MAX_RING_VERTICES: usize = 100_000;
    /// Most vertex positions in one file.
    pub const MAX_VERTICES: usize = 20_000_000;
    /// Largest distance of a coordinate from the file's origin (after CityJSON's transform). Room
    /// for every projected CRS on Earth, those whose eastings carry a zone number too (EPSG:3879,
    /// Finland's GK25, at 25.5 × 10⁶ m; EPSG:4647, UTM 32 with its zone, at 32.5 × 10⁶ m) and
    /// geocentric ones (6.4 × 10⁶ m); a wrong unit or transform shows in the extent limit below.
    /// f64 keeps 0.1 µm at 10⁹ m.
    pub const MAX_COORDINATE: f64 = 1e9;
    /// Widest shell in a georeferenced format (CityJSON, CityGML: metres), in metres.
    pub const MAX_EXTENT_M: f64 = 10_000.0;
    /// Most triangles in one glTF file (a city of buildings; each shell is held to `MAX_FACES`).
    pub const MAX_FILE_TRIANGLES: usize = 20_000_000;
}

/// Where a face came from in its file. Never used as a feature: only for tracing and evaluation.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FaceSource {
    /// Object id (CityJSON CityObject, OBJ `o`/`g` name, glTF node name).
    pub object: Option<String>,
    /// Index of the surface inside its object's geometry (CityJSON), or of the face in its file.
    pub surface: Option<usize>,
    /// Semantic surface type from the file (e.g. `WallSurface`); evaluation only.
    pub label: Option<String>,
    /// 1-based line in the file, for text formats with one face per line (OBJ).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line: Option<usize>,
    /// Material name (OBJ `usemtl`, glTF material): triangles of different materials are not
    /// merged into one polygon.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    /// The opening a face is a part of, where the file draws one in several polygons (a CityGML
    /// `Window` or `Door` element: frame, sashes, glass): its id. Evaluation only (recall per
    /// opening).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub opening: Option<String>,
}

/// One polygon as read: rings of indices into [`RawShell::positions`], the first the outer ring.
#[derive(Debug, Clone)]
pub struct RawFace {
    pub rings: Vec<Vec<u32>>,
    pub source: FaceSource,
}

/// One city object a shell came from, as its file has it: what the CityJSON writer gives back.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CityObjectInfo {
    pub id: String,
    /// CityJSON / CityGML type: `Building`, `BuildingPart`, … (empty where the format has none).
    pub kind: String,
    /// Its own attributes (not its parents').
    pub attributes: serde_json::Map<String, serde_json::Value>,
    /// Its own geometries below LoD 3 as the file has them (CityJSON: a 3D BAG part's LoD 1.2,
    /// 1.3 and 2.2 solids, its building's LoD 0 footprint), without appearances, their
    /// `boundaries` indexing `vertices` (world coordinates): the CityJSON writer writes them
    /// beside the LoD 3 it builds, so an output file keeps what its input had.
    pub geometry: Vec<serde_json::Value>,
    pub vertices: Vec<DVec3>,
}

/// Where a shell came from beyond its geometry: the object and its ancestors (the object first,
/// then its parent, …), the file's coordinate reference system and its coordinate origin (the
/// CityJSON `transform.translate`). Carried through every stage to the CityJSON writer.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Provenance {
    pub lineage: Vec<CityObjectInfo>,
    /// `metadata.referenceSystem` (CityJSON) or `srsName` (CityGML).
    pub crs: Option<String>,
    pub translate: Option<[f64; 3]>,
}

/// A shell as read from a file, before welding: world coordinates, Z up, metres.
#[derive(Debug, Clone, Default)]
pub struct RawShell {
    /// The building or part this shell is (CityJSON object id, or the file stem).
    pub object: Option<String>,
    pub positions: Vec<DVec3>,
    pub faces: Vec<RawFace>,
    /// Free-standing polylines (OBJ `l`): each consecutive pair is a wire edge.
    pub wires: Vec<Vec<u32>>,
    /// How the up axis was decided, when the reader detected it (OBJ or glTF with `up auto`).
    pub up: Option<up::UpDetection>,
    /// The file's coordinate quantum, where it has one (CityJSON's `transform.scale`): the weld
    /// tolerance is never below it, since coordinates rounded to it differ by that much.
    pub precision: Option<f64>,
    /// The object's attributes where the file has them (CityJSON `attributes`, its parents'
    /// first, its own over them): what `batch --style-by` maps to a style.
    pub attributes: serde_json::Map<String, serde_json::Value>,
    pub provenance: Provenance,
}

/// Which axis is up in a mesh file: OBJ does not say, and a glTF says Y but is often drawn Z up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, clap::ValueEnum, Serialize)]
pub enum UpAxis {
    /// Z or Y, decided from the shape where it tells (`shell::up`), else Z for OBJ and Y for
    /// glTF. CityJSON and CityGML are Z up by their specifications and georeferenced.
    #[default]
    Auto,
    /// Z up, as in GIS data and proxybuild's own shells.
    Z,
    /// Y up, as in most DCC exports (Blender's OBJ exporter default); turned to Z up on load.
    Y,
}

/// How to read a shell file.
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// Keep only this object (CityJSON object id, OBJ object/group name, glTF node name).
    pub object: Option<String>,
    /// CityJSON level of detail to use (e.g. `2.2`); default the highest 3D one per object.
    pub lod: Option<String>,
    /// Welding tolerance relative to the shell's size (bounding-box diagonal).
    pub weld_relative: f64,
    /// Up axis of OBJ and glTF files.
    pub up: UpAxis,
    /// The folder a shell's own files (glTF buffers and images) must lie in: the recipe's
    /// workspace; `None`, the shell's folder.
    pub root: Option<PathBuf>,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions { object: None, lod: None, weld_relative: 1e-4, up: UpAxis::Auto, root: None }
    }
}

/// A face of a welded shell. Its id is its index in [`Shell::faces`].
#[derive(Debug, Clone)]
pub struct Face {
    /// Rings of vertex indices into [`Shell::vertices`]; `rings[0]` is the outer ring, the rest holes.
    /// T-junction vertices are already inserted, so neighbours share edges.
    pub rings: Vec<Vec<u32>>,
    /// Boundary edge ids, in ring order (outer ring first), each once.
    pub edges: Vec<u32>,
    /// Position of this face among the faces the file gave for this shell (before dropping).
    pub input_index: usize,
    pub source: FaceSource,
    /// Input indices of the other triangles merged into this polygon (`shell::merge`), ascending;
    /// empty for a face the file gave as a polygon.
    pub merged: Vec<usize>,
}

/// An undirected edge between two welded vertices. Its id is its index in [`Shell::edges`].
#[derive(Debug, Clone)]
pub struct Edge {
    /// Vertex indices, smaller first.
    pub v: [u32; 2],
    /// Faces with this edge on their boundary, ascending.
    pub faces: Vec<u32>,
}

impl Edge {
    /// The edge's vertex other than `v` (one of its two).
    pub fn other_end(&self, v: u32) -> u32 {
        if self.v[0] == v { self.v[1] } else { self.v[0] }
    }
    /// A free-standing edge (OBJ `l` line) on no face.
    pub fn is_wire(&self) -> bool {
        self.faces.is_empty()
    }
    /// An edge on exactly one face: an open border of the shell.
    pub fn is_boundary(&self) -> bool {
        self.faces.len() == 1
    }
    /// An edge on three or more faces (party walls, touching parts).
    pub fn is_non_manifold(&self) -> bool {
        self.faces.len() >= 3
    }
}

/// A face that was dropped while building the shell, and why.
#[derive(Debug, Clone, Serialize)]
pub struct DroppedFace {
    pub input_index: usize,
    pub reason: String,
    pub source: FaceSource,
    /// Input indices of the other triangles merged into this face before it was dropped.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub merged: Vec<usize>,
}

/// A welded shell with its face–edge topology, in the building-local frame: origin at the
/// footprint centroid on the ground, Z up, metres. `world = local + origin`.
#[derive(Debug, Clone)]
pub struct Shell {
    pub object: Option<String>,
    pub origin: DVec3,
    pub vertices: Vec<DVec3>,
    /// For each vertex, the 0-based index of the first input position welded into it.
    pub input_vertex: Vec<u32>,
    pub faces: Vec<Face>,
    pub edges: Vec<Edge>,
    /// (face, edge) pairs: the edge is on the face's boundary. Sorted by face, then ring order.
    pub incidence: Vec<[u32; 2]>,
    /// (face a, face b) with a < b sharing at least one edge. Sorted, unique.
    pub adjacency: Vec<[u32; 2]>,
    pub dropped: Vec<DroppedFace>,
    /// Absolute welding tolerance used, metres.
    pub weld_tolerance: f64,
    /// Vertices inserted into face rings to split T-junctions.
    pub tjunction_splits: usize,
    /// How the up axis was decided, when it was detected (OBJ or glTF with `up auto`).
    pub up: Option<up::UpDetection>,
    pub provenance: Provenance,
}

impl Shell {
    /// Number of connected pieces (vertices joined by edges, faces or wires).
    pub fn components(&self) -> usize {
        let mut parent: Vec<u32> = (0..self.vertices.len() as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        for e in &self.edges {
            let (a, b) = (find(&mut parent, e.v[0]), find(&mut parent, e.v[1]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
        (0..self.vertices.len() as u32).filter(|&v| find(&mut parent, v) == v).count()
    }

    /// Axis-aligned bounds of the vertices in the local frame.
    /// The shell `factor` times as large about its local origin (on the ground): its world
    /// placement (`origin`) stays.
    pub fn scale(&mut self, factor: f64) {
        for v in &mut self.vertices {
            *v *= factor;
        }
    }

    pub fn bounds(&self) -> (DVec3, DVec3) {
        bounds(self.vertices.iter().copied())
    }
}

pub fn bounds(points: impl Iterator<Item = DVec3>) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    if lo.x > hi.x { (DVec3::ZERO, DVec3::ZERO) } else { (lo, hi) }
}

/// The shell formats proxybuild reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Obj,
    Gltf,
    CityJson,
    CityJsonSeq,
    CityGml,
}

impl Format {
    /// The format a file name says (`.obj`, `.glb`/`.gltf`, `.jsonl`/`.cjseq`, `.gml`/`.citygml`/
    /// `.xml`, `.json`/`.cityjson`), case-insensitive; `None` for any other name. A `.json` may
    /// still hold glTF: [`Format::detect`] looks inside.
    pub fn from_name(path: &Path) -> Option<Format> {
        let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
        let ends = |exts: &[&str]| exts.iter().any(|e| name.ends_with(e));
        if ends(&[".obj"]) {
            Some(Format::Obj)
        } else if ends(&[".glb", ".gltf"]) {
            Some(Format::Gltf)
        } else if ends(&[".jsonl", ".cjseq"]) {
            Some(Format::CityJsonSeq)
        } else if ends(&[".gml", ".citygml", ".xml"]) {
            Some(Format::CityGml)
        } else if ends(&[".json", ".cityjson"]) {
            Some(Format::CityJson)
        } else {
            None
        }
    }

    /// Guess the format from the file name, then from the first bytes.
    pub fn detect(path: &Path, bytes: &[u8]) -> Option<Format> {
        let named = Format::from_name(path);
        if let Some(f) = named.filter(|f| *f != Format::CityJson) {
            return Some(f);
        }
        if named.is_some() {
            // A .json may still be a glTF: look inside.
            let head = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]);
            if head.contains("\"asset\"") && !head.contains("\"CityJSON\"") {
                return Some(Format::Gltf);
            }
            return Some(Format::CityJson);
        }
        if bytes.starts_with(b"glTF") {
            return Some(Format::Gltf);
        }
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]);
        let first_line = head.lines().next().unwrap_or("");
        if head.contains("\"CityJSON\"") {
            if first_line.contains("\"CityJSON\"") && head.lines().nth(1).is_some_and(|l| l.contains("CityJSONFeature"))
            {
                return Some(Format::CityJsonSeq);
            }
            return Some(Format::CityJson);
        }
        if citygml::sniff(&head) {
            return Some(Format::CityGml);
        }
        if head.lines().any(|l| l.trim_start().starts_with("v ")) {
            return Some(Format::Obj);
        }
        None
    }
}

/// Read a shell file into raw shells (world coordinates), honouring `opts.object` and `opts.lod`.
pub fn read_raw(path: &Path, opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let err = |kind| LoadError::new(path, None, kind);
    let meta = std::fs::metadata(path).map_err(|e| err(LoadErrorKind::Io(e)))?;
    if meta.len() > limits::MAX_FILE_BYTES {
        return Err(err(LoadErrorKind::TooLarge {
            what: "file size in bytes",
            value: meta.len() as usize,
            limit: limits::MAX_FILE_BYTES as usize,
        }));
    }
    if !meta.is_file() {
        // A device or a pipe (`/dev/zero`) could be read forever.
        return Err(err(LoadErrorKind::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ))));
    }
    // CityGML is streamed (it can be a city of a gigabyte); every other format is read whole.
    let mut head = vec![0u8; 4096];
    let n = {
        let mut f = std::fs::File::open(path).map_err(|e| err(LoadErrorKind::Io(e)))?;
        read_up_to(&mut f, &mut head).map_err(|e| err(LoadErrorKind::Io(e)))?
    };
    head.truncate(n);
    if Format::detect(path, &head) == Some(Format::CityGml) && !head.iter().all(|b| b.is_ascii_whitespace()) {
        let f = std::fs::File::open(path).map_err(|e| err(LoadErrorKind::Io(e)))?;
        let input = std::io::BufReader::with_capacity(1 << 16, std::io::Read::take(f, limits::MAX_FILE_BYTES));
        let shells = citygml::parse_reader(path, input, opts)?;
        check_coordinates(path, &shells, true)?;
        return select_object(path, shells, opts);
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::io::Read::read_to_end(
        &mut std::io::Read::take(
            std::fs::File::open(path).map_err(|e| err(LoadErrorKind::Io(e)))?,
            limits::MAX_FILE_BYTES + 1,
        ),
        &mut bytes,
    )
    .map_err(|e| err(LoadErrorKind::Io(e)))?;
    if bytes.len() as u64 > limits::MAX_FILE_BYTES {
        return Err(err(LoadErrorKind::TooLarge {
            what: "file size in bytes",
            value: bytes.len(),
            limit: limits::MAX_FILE_BYTES as usize,
        }));
    }
    parse_bytes(path, &bytes, opts)
}

/// Read a shell file's bytes into raw shells, as [`read_raw`] does once it has them (`path`
/// names the file in errors and picks the format with the bytes). For callers that hold the
/// bytes already, and for the readers' fuzz target.
pub fn parse_bytes(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let err = |kind| LoadError::new(path, None, kind);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(err(LoadErrorKind::Empty));
    }
    let format = Format::detect(path, bytes).ok_or_else(|| err(LoadErrorKind::UnknownFormat))?;
    let shells = match format {
        Format::Obj => obj::parse(path, bytes, opts)?,
        Format::Gltf => gltf::parse(path, bytes, opts)?,
        Format::CityJson => cityjson::parse(path, bytes, opts)?,
        Format::CityJsonSeq => cityjson::parse_seq(path, bytes, opts)?,
        Format::CityGml => citygml::parse(path, bytes, opts)?,
    };
    // Georeferenced formats are in metres: a shell wider than a district is a wrong transform.
    // (A CityJSONSeq reader checks each feature as it reads it.)
    let metres = matches!(format, Format::CityJson | Format::CityGml);
    if format != Format::CityJsonSeq {
        check_coordinates(path, &shells, metres)?;
    }
    select_object(path, shells, opts)
}

/// The coordinates of a shell that can be a building: none farther than
/// [`limits::MAX_COORDINATE`] from the origin, and (in metres) no extent over
/// [`limits::MAX_EXTENT_M`].
fn check_coordinates(path: &Path, shells: &[RawShell], metres: bool) -> Result<(), LoadError> {
    for s in shells {
        shell_coordinates(s, metres).map_err(|k| LoadError::new(path, s.object.clone().map(Location::Object), k))?;
    }
    Ok(())
}

fn shell_coordinates(s: &RawShell, metres: bool) -> Result<(), LoadErrorKind> {
    let used = |i: &u32| s.positions.get(*i as usize).copied();
    let pts = s.faces.iter().flat_map(|f| f.rings.iter().flatten()).chain(s.wires.iter().flatten()).filter_map(used);
    let (lo, hi) = bounds(pts);
    if !lo.is_finite() || !hi.is_finite() {
        return Ok(());
    }
    let far = lo.abs().max(hi.abs()).max_element();
    if far > limits::MAX_COORDINATE {
        return Err(LoadErrorKind::OutOfRange(format!(
            "a coordinate is {far:.3e} from the origin, beyond the {:.0e} limit (a wrong transform or scale?)",
            limits::MAX_COORDINATE
        )));
    }
    let extent = (hi - lo).max_element();
    if metres && extent > limits::MAX_EXTENT_M {
        return Err(LoadErrorKind::OutOfRange(format!(
            "the shell is {extent:.0} m across, more than the {} m limit for one building or block (a wrong transform?)",
            limits::MAX_EXTENT_M
        )));
    }
    Ok(())
}

/// Read until `buf` is full or the input ends; the count read.
fn read_up_to(r: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Apply `--object` to loaders that split by object (CityJSON): keep the named shell, or fail
/// with the nearest names as a hint.
fn select_object(path: &Path, shells: Vec<RawShell>, opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let Some(wanted) = &opts.object else { return Ok(shells) };
    if shells.iter().any(|s| s.object.as_deref() == Some(wanted.as_str())) {
        return Ok(shells.into_iter().filter(|s| s.object.as_deref() == Some(wanted.as_str())).collect());
    }
    // Loaders of single-shell formats filter faces by object themselves and keep the shell's name.
    if shells.len() == 1
        && shells[0].faces.iter().all(|f| f.source.object.as_deref() == Some(wanted.as_str()))
        && !shells[0].faces.is_empty()
    {
        return Ok(shells);
    }
    let names: Vec<&str> = shells.iter().filter_map(|s| s.object.as_deref()).collect();
    Err(LoadError::new(
        path,
        None,
        LoadErrorKind::UnknownObject { wanted: wanted.clone(), hint: object_hint(wanted, &names) },
    ))
}

/// ", did you mean 'X'?" for the closest name, or a list of a few names.
pub(crate) fn object_hint(wanted: &str, names: &[&str]) -> String {
    if names.is_empty() {
        return String::new();
    }
    let best = names.iter().min_by_key(|n| strsim::levenshtein(wanted, n)).copied();
    match best {
        Some(b) if strsim::levenshtein(wanted, b) <= wanted.len().max(3) / 3 => format!("; did you mean '{b}'?"),
        _ => {
            let shown: Vec<&str> = names.iter().take(5).copied().collect();
            format!(
                "; it has {} object(s): {}{}",
                names.len(),
                shown.join(", "),
                if names.len() > 5 { ", …" } else { "" }
            )
        }
    }
}

/// Read and build every shell of a file.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Vec<Shell>, LoadError> {
    let raws = read_raw(path, opts)?;
    let mut shells = Vec::with_capacity(raws.len());
    for raw in raws {
        let object = raw.object.clone();
        let shell = topology::build_shell(raw, opts.weld_relative)
            .map_err(|kind| LoadError::new(path, object.clone().map(Location::Object), kind))?;
        let copy = |d: &&DroppedFace| d.reason.starts_with("back-to-back") || d.reason.starts_with("repeats");
        let copies = shell.dropped.iter().filter(copy).count();
        if copies > 0 {
            tracing::info!(
                "{}: {copies} face(s) given twice (a double-sided mesh?): one copy of each kept, the one facing out",
                path.display()
            );
        }
        let degenerate: Vec<&DroppedFace> = shell.dropped.iter().filter(|d| !copy(d)).collect();
        if degenerate.len() > 10 {
            tracing::warn!(
                "{}: {} degenerate faces dropped; the first 10 follow (`inspect` lists them all)",
                path.display(),
                degenerate.len()
            );
        }
        for d in degenerate.into_iter().take(10) {
            tracing::warn!(
                "{}: dropped face {} ({}){}",
                path.display(),
                d.input_index,
                d.reason,
                d.source.object.as_deref().map(|o| format!(" of object '{o}'")).unwrap_or_default()
            );
        }
        shells.push(shell);
    }
    Ok(shells)
}

/// Fail when a coordinate is NaN or infinite.
pub(crate) fn check_finite(p: DVec3, path: &Path, location: Option<Location>) -> Result<DVec3, LoadError> {
    if p.is_finite() {
        Ok(p)
    } else {
        Err(LoadError::new(path, location, LoadErrorKind::NonFinite(format!("({}, {}, {})", p.x, p.y, p.z))))
    }
}
