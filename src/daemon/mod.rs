//! What `watch` and `lsp` share: watching the files recipes depend on (notify with a debouncer)
//! and the editor features computed from an [`Outcome`](crate::engine::Outcome) (`ide`), which
//! know nothing of the protocol.

pub mod ide;
pub mod preview;
pub mod watch;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::io::normalize;
use std::time::Duration;

use notify::RecursiveMode;
use notify_debouncer_full::{DebounceEventResult, Debouncer, RecommendedCache, new_debouncer};

/// How long file events are gathered before a rebuild (an editor's or Blender's save is a burst
/// of events: write a temporary file, rename it over the old one).
pub const DEBOUNCE: Duration = Duration::from_millis(120);

/// The files a computed recipe depends on besides its own text: its shell and its includes.
pub fn dependencies(o: &crate::engine::Outcome) -> Vec<PathBuf> {
    let dir = o.path.parent().unwrap_or(Path::new("."));
    o.header
        .shell
        .iter()
        .map(|s| normalize(&dir.join(&s.node)))
        .chain(o.included.iter().map(|p| normalize(p)))
        .collect()
}

/// Watches files (through their folders, so atomic renames and delete-then-create are seen) and
/// folders (recursively), and sends the changed paths, debounced.
pub struct FileWatcher {
    debouncer: Debouncer<notify::RecommendedWatcher, RecommendedCache>,
    watched: BTreeSet<(PathBuf, bool)>,
}

impl FileWatcher {
    pub fn new(on_change: impl Fn(Vec<PathBuf>) + Send + 'static) -> Result<FileWatcher, notify::Error> {
        let debouncer = new_debouncer(DEBOUNCE, None, move |res: DebounceEventResult| {
            let Ok(events) = res else { return };
            let mut paths: Vec<PathBuf> = events
                .iter()
                .filter(|e| !matches!(e.kind, notify::EventKind::Access(_)))
                .flat_map(|e| e.paths.iter().map(|p| normalize(p)))
                .collect();
            paths.sort();
            paths.dedup();
            if !paths.is_empty() {
                on_change(paths);
            }
        })?;
        Ok(FileWatcher { debouncer, watched: BTreeSet::new() })
    }

    /// Watch exactly these files and folders from now on. A folder that does not exist (yet) is
    /// skipped; the next call tries again.
    pub fn set(&mut self, files: &BTreeSet<PathBuf>, dirs: &BTreeSet<PathBuf>) {
        let mut want: BTreeSet<(PathBuf, bool)> =
            files.iter().filter_map(|f| f.parent().map(|p| (p.to_path_buf(), false))).collect();
        want.extend(dirs.iter().map(|d| (d.clone(), true)));
        for gone in self.watched.difference(&want).cloned().collect::<Vec<_>>() {
            let _ = self.debouncer.unwatch(&gone.0);
            self.watched.remove(&gone);
        }
        for new in want.difference(&self.watched.clone()) {
            let mode = if new.1 { RecursiveMode::Recursive } else { RecursiveMode::NonRecursive };
            match self.debouncer.watch(&new.0, mode) {
                Ok(()) => {
                    self.watched.insert(new.clone());
                }
                Err(e) => tracing::debug!("cannot watch {}: {e}", new.0.display()),
            }
        }
    }
}
