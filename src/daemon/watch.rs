//! `proxybuild watch`: build recipes, then rebuild each one whenever it, its shell, or the user's
//! asset or style folder changes, printing compiler-style diagnostics and one line per rebuild,
//! until stopped. A failed build writes nothing, so the last good GLB stays.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::preview::Hub;
use super::{FileWatcher, dependencies};
use crate::engine::Engine;
use crate::io::normalize;

/// The user's extra asset and style folders (watched; reloaded when they change).
#[derive(Debug, Clone, Default)]
pub struct Sources {
    pub assets: Option<PathBuf>,
    pub styles: Option<PathBuf>,
}

impl Sources {
    /// Reloads the library or the style rules after a change under `changed`; an error is
    /// reported and the previous one kept.
    pub fn reload(&self, engine: &mut Engine, changed: &[PathBuf]) -> Vec<String> {
        let mut errors = Vec::new();
        let under = |d: &Option<PathBuf>| {
            d.as_ref().map(|d| normalize(d)).is_some_and(|d| changed.iter().any(|p| p.starts_with(&d)))
        };
        if under(&self.assets) {
            let dir = self.assets.as_deref().unwrap_or(Path::new("."));
            match crate::library::load_dir(dir)
                .and_then(|u| crate::library::Library::from_files(&engine.roles, &engine.params, u))
            {
                Ok(lib) => engine.set_library(lib),
                Err(e) => errors.push(format!("{}: {e} (the previous library is kept)", dir.display())),
            }
        }
        if under(&self.styles) {
            let dir = self.styles.as_deref().unwrap_or(Path::new("."));
            match crate::attrs::rules::RuleBook::with_dir(dir, &engine.params) {
                Ok(book) => engine.set_book(book),
                Err(e) => errors.push(format!("{}: {e} (the previous style rules are kept)", dir.display())),
            }
        }
        errors
    }

    pub fn dirs(&self) -> BTreeSet<PathBuf> {
        self.assets.iter().chain(&self.styles).map(|d| normalize(d)).collect()
    }
}

/// One recipe rebuilt: the diagnostics and the summary line, as printed.
pub fn rebuild(engine: &mut Engine, recipe: &Path) -> (String, Vec<PathBuf>) {
    rebuild_to(engine, recipe, None)
}

/// [`rebuild`], publishing the outcome to the preview's hub as recipe `index`.
fn rebuild_to(engine: &mut Engine, recipe: &Path, preview: Option<(&Hub, usize)>) -> (String, Vec<PathBuf>) {
    let name = recipe.display().to_string();
    let start = Instant::now();
    let text = match std::fs::read_to_string(recipe) {
        Ok(t) => t,
        Err(e) => return (format!("{name}: error[recipe-unreadable]: {e}\n"), Vec::new()),
    };
    let o = engine.compute(recipe, &text);
    let mut s = String::new();
    for d in &o.diagnostics {
        s += &d.render(&name);
        s.push('\n');
    }
    let warnings = o.diagnostics.len() - o.errors();
    let written = crate::engine::write_output(&o);
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let out = o.output.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    match (&o.building, written) {
        (Some(b), Ok(_)) => {
            s += &format!(
                "{name}: rebuilt in {ms:.1} ms: {} slots ({} recomputed){}, {warnings} warning(s) -> {out}\n",
                b.slots.len(),
                b.recomputed,
                if o.encoder_ran { ", shell loaded" } else { "" }
            )
        }
        (Some(_), Err(e)) => s += &format!("{name}: error[write-failed]: {out}: {e}\n"),
        (None, _) => s += &format!("{name}: not built: {} error(s); {out} keeps the last good build\n", o.errors()),
    }
    if let Some((hub, i)) = preview {
        hub.publish(i, &o);
    }
    (s, dependencies(&o))
}

/// Builds every recipe, then rebuilds on changes until `stop` is set; with a `preview` hub, every
/// outcome is published to it (the page of `watch --serve`).
pub fn run(
    engine: &mut Engine,
    recipes: &[PathBuf],
    sources: &Sources,
    out: &mut dyn Write,
    stop: &AtomicBool,
    preview: Option<&Hub>,
) -> Result<(), String> {
    let (tx, rx) = mpsc::channel();
    let mut watcher = FileWatcher::new(move |p| {
        let _ = tx.send(p);
    })
    .map_err(|e| format!("cannot watch files: {e}"))?;
    let abs: Vec<PathBuf> = recipes.iter().map(|r| normalize(r)).collect();
    let mut deps: Vec<Vec<PathBuf>> = vec![Vec::new(); recipes.len()];
    let mut print = |s: &str| {
        let _ = out.write_all(s.as_bytes());
        let _ = out.flush();
    };
    for (i, r) in recipes.iter().enumerate() {
        let (text, d) = rebuild_to(engine, r, preview.map(|h| (h, i)));
        print(&text);
        deps[i] = d;
    }
    let dirs = sources.dirs();
    let files = |deps: &[Vec<PathBuf>]| -> BTreeSet<PathBuf> {
        abs.iter().cloned().chain(deps.iter().flatten().cloned()).collect()
    };
    watcher.set(&files(&deps), &dirs);
    print(&format!("watching {} recipe(s); Ctrl-C stops\n", recipes.len()));
    while !stop.load(Ordering::Relaxed) {
        let Ok(mut changed) = rx.recv_timeout(Duration::from_millis(200)) else { continue };
        // Gather what else arrives right after.
        while let Ok(more) = rx.try_recv() {
            changed.extend(more);
        }
        let errors = sources.reload(engine, &changed);
        for e in &errors {
            print(&format!("{e}\n"));
        }
        let all = dirs.iter().any(|d| changed.iter().any(|p| p.starts_with(d)));
        let mut report = String::new();
        for (i, r) in recipes.iter().enumerate() {
            if all || changed.contains(&abs[i]) || deps[i].iter().any(|d| changed.contains(d)) {
                let (text, d) = rebuild_to(engine, r, preview.map(|h| (h, i)));
                report += &text;
                deps[i] = d;
            }
        }
        // A recipe may now name another shell, or a folder may have appeared: watched before
        // the rebuild is reported, so a change right after it is seen.
        watcher.set(&files(&deps), &dirs);
        print(&report);
    }
    Ok(())
}
