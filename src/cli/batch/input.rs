//! The batch's reading: inputs expanded and read in order, one building at a time handed to the
//! workers (a CityJSONSeq stream one feature at a time), each with a unique output name.

use std::collections::HashSet;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc;
use std::time::Instant;

use proxybuild::instantiate::cityjson::Frame;
use proxybuild::shell::{self, LoadOptions, Shell};

use super::{CityJsonOut, Work};

/// Folders expanded into their shell files, in name order; `-` kept (stdin).
pub(super) fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in inputs {
        if p.as_os_str() == "-" || !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let mut inner: Vec<PathBuf> = std::fs::read_dir(p)
            .map_err(|e| format!("{}: {e}", p.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|f| f.is_file() && is_shell_name(f))
            .collect();
        inner.sort();
        out.extend(inner);
    }
    Ok(out)
}

fn is_shell_name(f: &Path) -> bool {
    shell::Format::from_name(f).is_some()
}

pub(super) fn is_stream(f: &Path) -> bool {
    f.as_os_str() == "-" || shell::Format::from_name(f) == Some(shell::Format::CityJsonSeq)
}

/// A building as read: its id, its shell (or why not), its attributes.
type Built = (String, Result<Shell, String>, serde_json::Map<String, serde_json::Value>);

/// The reading thread's state: what it has sent, and the CityJSON output of the input it reads.
struct Reader<'a> {
    tx: mpsc::SyncSender<Work>,
    seq: usize,
    names: HashSet<String>,
    /// `--format cityjson`: the output folder, the output names used, the current input's.
    cityjson: Option<&'a Path>,
    stems: HashSet<String>,
    sink: Option<Arc<CityJsonOut>>,
}

impl Reader<'_> {
    fn start(&mut self) {
        self.sink = None;
    }

    /// Hands a building to the workers; false when they are gone. The first building read from
    /// an input sets its CityJSON output's frame: the file's own `translate`, else its origin.
    fn send(&mut self, input: &Path, (id, shell, attributes): Built, read_ms: f64) -> bool {
        if let (Some(out), None, Ok(s)) = (self.cityjson, &self.sink, &shell) {
            let stream = is_stream(input);
            let stem = if input.as_os_str() == "-" { "stdin".to_string() } else { input_stem(input) };
            let ext = if stream { "city.jsonl" } else { "city.json" };
            let name = unique_name(&format!("{stem}.{ext}"), &mut self.stems);
            self.sink = Some(Arc::new(CityJsonOut {
                path: out.join(name),
                stream,
                frame: Frame::of(&s.provenance, s.origin),
                crs: s.provenance.crs.clone(),
            }));
        }
        let name = unique_name(&id, &mut self.names);
        let sink = self.sink.clone();
        let w = Work { seq: self.seq, input: input.to_path_buf(), id, name, shell, attributes, sink, read_ms };
        self.seq += 1;
        self.tx.send(w).is_ok()
    }
}

/// An input's name without its folder and its shell extension (`tile.city.json` → `tile`).
fn input_stem(input: &Path) -> String {
    let name = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let lower = name.to_lowercase();
    for ext in [".city.jsonl", ".city.json", ".cityjson", ".cjseq", ".jsonl", ".json", ".citygml", ".gml", ".xml"] {
        if lower.ends_with(ext) && lower.len() > ext.len() {
            return name[..name.len() - ext.len()].to_string();
        }
    }
    input.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or(name)
}

/// Reads every input in order and hands its buildings to the workers; a file or feature that
/// cannot be read becomes a failed building, and so does one whose reading panics (our bug: the
/// rest of the input, or the next input, is read on). Returns how many buildings it handed over.
pub(super) fn read_inputs(
    inputs: &[PathBuf],
    opts: &LoadOptions,
    tx: mpsc::SyncSender<Work>,
    cityjson: Option<&Path>,
) -> usize {
    let mut r = Reader { tx, seq: 0, names: HashSet::new(), cityjson, stems: HashSet::new(), sink: None };
    for input in inputs {
        r.start();
        let sent_before = r.seq;
        match proxybuild::fault::catch_mut(|| read_input(&mut r, input, opts)) {
            Ok(true) => {}
            Ok(false) => break,
            Err(fault) => {
                // What the input gave before the panic stands; the rest of it is one failed line.
                let id = match r.seq > sent_before {
                    true => format!("{} (after building {})", input.display(), r.seq - sent_before),
                    false => input.display().to_string(),
                };
                if !r.send(input, unread(id, fault.to_string()), 0.0) {
                    break;
                }
            }
        }
    }
    r.seq
}

/// A building that could not be read, with why.
fn unread(id: String, e: String) -> Built {
    (id, Err(e), Default::default())
}

/// One input's buildings handed over; false when the workers are gone.
fn read_input(r: &mut Reader<'_>, input: &Path, opts: &LoadOptions) -> bool {
    let build = |mut raw: shell::RawShell| -> Built {
        let id = raw.object.clone().unwrap_or_else(|| "building".into());
        let attributes = std::mem::take(&mut raw.attributes);
        let s = match proxybuild::fault::catch_mut(|| shell::topology::build_shell(raw, opts.weld_relative)) {
            Ok(s) => s.map_err(|k| {
                proxybuild::LoadError::new(input, Some(proxybuild::error::Location::Object(id.clone())), k).to_string()
            }),
            Err(fault) => Err(fault.to_string()),
        };
        (id, s, attributes)
    };
    // Each building's read time: its share of the parse, and its own shell.
    let send_all = |r: &mut Reader<'_>, raws: Vec<shell::RawShell>, parse_ms: f64| {
        let share = parse_ms / raws.len().max(1) as f64;
        raws.into_iter().all(|raw| {
            let t = Instant::now();
            let built = build(raw);
            r.send(input, built, share + proxybuild::engine::ms(t))
        })
    };
    let whole = || input.display().to_string();
    if !is_stream(input) {
        let t = Instant::now();
        return match shell::read_raw(input, opts) {
            Ok(raws) => send_all(r, raws, proxybuild::engine::ms(t)),
            Err(e) => r.send(input, unread(whole(), e.to_string()), proxybuild::engine::ms(t)),
        };
    }
    let reader: Box<dyn BufRead> = if input.as_os_str() == "-" {
        Box::new(std::io::BufReader::new(std::io::stdin()))
    } else {
        match std::fs::File::open(input) {
            Ok(f) => Box::new(std::io::BufReader::with_capacity(1 << 16, f)),
            Err(e) => return r.send(input, unread(whole(), format!("{}: {e}", input.display())), 0.0),
        }
    };
    let mut seq = match shell::cityjson::SeqReader::new(input, reader, opts) {
        Ok(s) => s,
        Err(e) => return r.send(input, unread(whole(), e.to_string()), 0.0),
    };
    let mut t = Instant::now();
    while let Some((line, feature)) = seq.next_feature() {
        let parse_ms = proxybuild::engine::ms(t);
        let sent = match feature {
            Ok(raws) => send_all(r, raws, parse_ms),
            Err(e) => r.send(input, unread(format!("{}:{line}", input.display()), e.to_string()), parse_ms),
        };
        if !sent {
            return false;
        }
        t = Instant::now();
    }
    true
}

/// A file name for a building's output: its id with every character but letters, digits, `.`,
/// `_` and `-` replaced by `_`, and a number added when another building of this run has it.
pub(super) fn unique_name(id: &str, used: &mut HashSet<String>) -> String {
    let mut base: String =
        id.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
    if base.is_empty() || base.starts_with('.') {
        base.insert(0, '_');
    }
    // A number goes before a CityJSON extension (`tile-2.city.json`).
    let (stem, ext) = match [".city.jsonl", ".city.json"].iter().find(|e| base.len() > e.len() && base.ends_with(*e)) {
        Some(e) => (&base[..base.len() - e.len()], *e),
        None => (base.as_str(), ""),
    };
    let mut name = base.clone();
    let mut k = 2;
    while !used.insert(name.clone()) {
        name = format!("{stem}-{k}{ext}");
        k += 1;
    }
    name
}
