//! The batch's report: `report.jsonl` written in input order as the lines come (a later
//! building's line waits for the earlier ones), the summary counted, each input's CityJSON
//! written as its buildings come; and, for `--resume`, the lines of the last run.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use proxybuild::instantiate::cityjson::{self, Feature};

use super::{CityJsonOut, Failure, ReportLine, Summary};

/// The report being written.
pub(super) struct ReportWriter {
    path: PathBuf,
    tmp: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
    bar: Option<indicatif::ProgressBar>,
    pending: BTreeMap<usize, ReportLine>,
    next: usize,
    summary: Summary,
    start: Instant,
    city: Option<OpenCityJson>,
}

impl ReportWriter {
    pub(super) fn create(path: &Path) -> Result<ReportWriter, Failure> {
        let tmp = path.with_extension("jsonl.tmp");
        let file = std::fs::File::create(&tmp).map_err(|e| io_failure(path, e))?;
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} {pos} buildings ({per_sec}) {msg} [{elapsed}]")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
            );
            b
        });
        Ok(ReportWriter {
            path: path.to_path_buf(),
            tmp,
            file: std::io::BufWriter::new(file),
            bar,
            pending: BTreeMap::new(),
            next: 0,
            summary: Summary::default(),
            start: Instant::now(),
            city: None,
        })
    }

    /// How many lines are written: every building before this one has its line.
    pub(super) fn written(&self) -> usize {
        self.next
    }

    /// Whether building `seq` has its line (written, or waiting for an earlier one).
    pub(super) fn has(&self, seq: usize) -> bool {
        seq < self.next || self.pending.contains_key(&seq)
    }

    /// Building `seq`'s line; it and every waiting line after it are written once the lines
    /// before them are.
    pub(super) fn accept(&mut self, seq: usize, line: ReportLine) -> Result<(), Failure> {
        if self.has(seq) {
            return Ok(());
        }
        self.pending.insert(seq, line);
        while let Some(line) = self.pending.remove(&self.next) {
            self.next += 1;
            self.write(line)?;
        }
        Ok(())
    }

    fn write(&mut self, mut line: ReportLine) -> Result<(), Failure> {
        let s = &mut self.summary;
        s.total += 1;
        if let Some(sink) = line.sink.take() {
            if self.city.as_ref().is_some_and(|c| !Arc::ptr_eq(&c.sink, &sink)) {
                self.city.take().map(OpenCityJson::finish).transpose()?;
            }
            let c = self.city.get_or_insert_with(|| OpenCityJson::new(sink));
            c.skipped |= line.state == "skipped" || line.carried.is_some();
            if let Some(f) = line.feature.take() {
                c.add(f)?;
            }
        }
        s.add_stages(&line.stages);
        match line.state {
            "ok" => s.ok += 1,
            "skipped" => s.skipped += 1,
            state => {
                match state {
                    "timed_out" => s.timed_out += 1,
                    _ => s.failed += 1,
                }
                let e = line.error.as_deref().unwrap_or(state);
                match e.contains(&line.id) {
                    true => tracing::warn!("{e}"),
                    false => tracing::warn!("{}: {e}", line.id),
                }
            }
        }
        let fail = |e: std::io::Error| io_failure(&self.path, e);
        match &line.carried {
            Some(raw) => self.file.write_all(raw.as_bytes()).map_err(fail)?,
            None => serde_json::to_writer(&mut self.file, &line).map_err(|e| fail(e.into()))?,
        }
        self.file.write_all(b"\n").map_err(fail)?;
        let s = &self.summary;
        match &self.bar {
            Some(b) => {
                b.set_position(s.total as u64);
                b.set_message(format!("{} failed, {} timed out", s.failed, s.timed_out));
            }
            None if s.total.is_multiple_of(100) => eprintln!(
                "batch: {} buildings ({} failed, {} timed out), {:.1}/s",
                s.total,
                s.failed,
                s.timed_out,
                s.total as f64 / self.start.elapsed().as_secs_f64().max(1e-9)
            ),
            None => {}
        }
        Ok(())
    }

    /// The last CityJSON file closed, the report flushed and renamed into place.
    pub(super) fn finish(mut self) -> Result<Summary, Failure> {
        if let Some(c) = self.city.take() {
            c.finish()?;
        }
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
        let path = self.path.clone();
        let fail = |e: std::io::Error| io_failure(&path, e);
        self.file.flush().map_err(fail)?;
        drop(self.file);
        // The GLBs were left to the kernel (`Durability::Deferred`): one flush for all of them,
        // before the report that lists them is renamed into place.
        proxybuild::io::sync_filesystem(path.parent().unwrap_or(Path::new("."))).map_err(fail)?;
        std::fs::rename(&self.tmp, &path).map_err(fail)?;
        Ok(self.summary)
    }
}

fn io_failure(path: &Path, e: std::io::Error) -> Failure {
    Failure { code: 1, error: anyhow::anyhow!("{}: {e}", path.display()) }
}

/// The lines of the last run's report that did not end well (`failed`, `timed_out`), by input
/// and id, in their order: `--resume` carries them over as they were, rather than spend the
/// time on them again, unless `--retry-failed`.
#[derive(Default)]
pub(super) struct Previous {
    failed: HashMap<(String, String), VecDeque<Carried>>,
}

/// A failed line of the last run: as it was written, its state and its error.
pub(super) struct Carried {
    pub raw: String,
    pub state: &'static str,
    pub error: Option<String>,
}

impl Previous {
    /// The failed lines of `report` (none when it does not exist or cannot be read: every such
    /// building is then built again).
    pub(super) fn read(report: &Path) -> Previous {
        let mut p = Previous::default();
        let Ok(text) = std::fs::read_to_string(report) else { return p };
        for raw in text.lines() {
            let Ok(v) = serde_json::from_str::<serde_json::Value>(raw) else { continue };
            let field = |k: &str| v.get(k).and_then(|x| x.as_str()).map(str::to_string);
            let state: &'static str = match field("state").as_deref() {
                Some("failed") => "failed",
                Some("timed_out") => "timed_out",
                _ => continue,
            };
            let (Some(input), Some(id)) = (field("input"), field("id")) else { continue };
            p.failed.entry((input, id)).or_default().push_back(Carried {
                raw: raw.to_string(),
                state,
                error: field("error"),
            });
        }
        p
    }

    /// The next failed line of building `id` of `input`, if the last run had one.
    pub(super) fn take(&mut self, input: &str, id: &str) -> Option<Carried> {
        self.failed.get_mut(&(input.to_string(), id.to_string()))?.pop_front()
    }
}

/// An input's CityJSON output being written, in input order: a stream's features go to its
/// temporary file as they come (the parts of one building joined into one feature), a file's are
/// gathered into one document; either is renamed into place when the input is done. An input
/// some of whose buildings were skipped (`--resume`) keeps the file it has.
struct OpenCityJson {
    sink: Arc<CityJsonOut>,
    skipped: bool,
    doc: cityjson::Document,
    stream: Option<std::io::BufWriter<std::fs::File>>,
    pending: Option<Feature>,
    features: usize,
}

impl OpenCityJson {
    fn new(sink: Arc<CityJsonOut>) -> OpenCityJson {
        let doc = cityjson::Document::new(sink.frame, sink.crs.clone());
        OpenCityJson { sink, skipped: false, doc, stream: None, pending: None, features: 0 }
    }

    fn tmp(&self) -> PathBuf {
        let mut name = self.sink.path.file_name().unwrap_or_default().to_os_string();
        name.push(".tmp");
        self.sink.path.with_file_name(name)
    }

    fn fail(&self, e: std::io::Error) -> Failure {
        Failure { code: 1, error: anyhow::anyhow!("{}: {e}", self.sink.path.display()) }
    }

    fn add(&mut self, f: Feature) -> Result<(), Failure> {
        self.features += 1;
        if !self.sink.stream {
            self.doc.add(f);
            return Ok(());
        }
        match &mut self.pending {
            Some(p) if p.id == f.id => cityjson::join(p, f),
            _ => {
                if let Some(p) = self.pending.replace(f) {
                    self.write_line(&p)?;
                }
            }
        }
        Ok(())
    }

    fn write_line(&mut self, f: &Feature) -> Result<(), Failure> {
        if self.stream.is_none() {
            let file = std::fs::File::create(self.tmp()).map_err(|e| self.fail(e))?;
            let mut w = std::io::BufWriter::new(file);
            w.write_all(&self.doc.seq_header()).map_err(|e| self.fail(e))?;
            self.stream = Some(w);
        }
        let line = cityjson::feature_line(f);
        match &mut self.stream {
            Some(w) => w.write_all(&line).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{e}") }),
            None => Ok(()),
        }
    }

    fn finish(mut self) -> Result<(), Failure> {
        if self.skipped || self.features == 0 {
            if self.stream.take().is_some() {
                let _ = std::fs::remove_file(self.tmp());
            }
            return Ok(());
        }
        if !self.sink.stream {
            let bytes = self.doc.to_bytes();
            return proxybuild::io::write_atomic(&self.sink.path, &bytes).map_err(|e| self.fail(e));
        }
        if let Some(p) = self.pending.take() {
            self.write_line(&p)?;
        }
        if let Some(mut w) = self.stream.take() {
            w.flush().map_err(|e| self.fail(e))?;
            w.into_inner().map_err(|e| self.fail(e.into_error()))?.sync_all().map_err(|e| self.fail(e))?;
        }
        std::fs::rename(self.tmp(), &self.sink.path).map_err(|e| self.fail(e))
    }
}
