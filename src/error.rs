//! Typed errors of the library. Every error that comes from input data names the file and,
//! where there is one, the line or the object, so the CLI can print it as `file:line: message`.

use std::fmt;
use std::path::PathBuf;

/// Where in an input file a problem sits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// 1-based line number in a text file.
    Line(usize),
    /// An object id (CityJSON CityObject, OBJ object/group, glTF node).
    Object(String),
    /// An object inside a line (CityJSONSeq feature lines).
    LineObject(usize, String),
}

/// A file that could not be turned into shells.
#[derive(Debug, thiserror::Error)]
pub struct LoadError {
    pub path: PathBuf,
    pub location: Option<Location>,
    pub kind: LoadErrorKind,
}

#[derive(Debug, thiserror::Error)]
pub enum LoadErrorKind {
    #[error("cannot read file: {0}")]
    Io(#[from] std::io::Error),
    #[error("unknown shell format (expected .obj, .gltf, .glb, .city.json, .city.jsonl or CityGML .gml)")]
    UnknownFormat,
    #[error("file is empty")]
    Empty,
    #[error("malformed {format}: {message}")]
    Malformed { format: &'static str, message: String },
    #[error("coordinate is not a finite number: {0}")]
    NonFinite(String),
    #[error("index {index} is out of range ({count} {what})")]
    IndexOutOfRange { index: i64, count: usize, what: &'static str },
    #[error("no faces{0}")]
    NoFaces(String),
    #[error("too large: {what} is {value}, the limit is {limit} (see docs/limits.md)")]
    TooLarge { what: &'static str, value: usize, limit: usize },
    #[error("coordinates out of range: {0} (see docs/limits.md)")]
    OutOfRange(String),
    #[error("no object '{wanted}' in this file{hint}")]
    UnknownObject { wanted: String, hint: String },
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        match &self.location {
            Some(Location::Line(l)) => write!(f, ":{l}")?,
            Some(Location::Object(o)) => write!(f, ": object '{o}'")?,
            Some(Location::LineObject(l, o)) => write!(f, ":{l}: object '{o}'")?,
            None => {}
        }
        write!(f, ": {}", self.kind)
    }
}

impl LoadError {
    pub fn new(path: impl Into<PathBuf>, location: Option<Location>, kind: LoadErrorKind) -> Self {
        LoadError { path: path.into(), location, kind }
    }
}
