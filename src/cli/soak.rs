//! `proxybuild bench --fuzz N`: the soak of the whole build path ([`proxybuild::soak`]) on N
//! cases drawn from `--seed`, on `--jobs` threads, each case under a time limit. Prints the
//! verdicts, the throughput, the slowest cases and every finding with the seed and index that
//! replay it (`--fuzz 1 --fuzz-start INDEX`); with `--out DIR`, each finding's recipe and shell
//! (OBJ), and the slowest case's, are written there too. Exit 1 on findings.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use proxybuild::soak::{Case, Verdict};

use super::Failure;

pub struct Soak {
    pub builds: usize,
    /// The first case's index (`--fuzz 1 --fuzz-start K` replays case K).
    pub start: usize,
    pub seed: u64,
    pub jobs: usize,
    pub timeout_s: f64,
    pub out: Option<PathBuf>,
    pub model: super::ModelArgs,
}

/// What one worker holds while a case runs: when it started, and its cancellation.
struct Running {
    since: Mutex<Option<Instant>>,
    cancel: Arc<AtomicBool>,
}

pub fn run(s: &Soak) -> Result<serde_json::Value, Failure> {
    let params = proxybuild::params::ParamTable::shipped();
    let book =
        proxybuild::attrs::rules::RuleBook::shipped(&params).map_err(|e| Failure { code: 2, error: e.into() })?;
    let settings = proxybuild::engine::Settings { allow_outside_shells: true, textures: false, ..Default::default() };
    let jobs = s.jobs.max(1);
    let mut engines = Vec::with_capacity(jobs);
    for _ in 0..jobs {
        engines.push(super::engine(None, None, &s.model, settings.clone())?);
    }
    let dir = std::env::temp_dir().join(format!("proxybuild-soak-{}", std::process::id()));
    let next = AtomicUsize::new(0);
    let done = AtomicBool::new(false);
    let results: Mutex<Vec<(u64, Verdict, f64)>> = Mutex::new(Vec::with_capacity(s.builds));
    let running: Vec<Running> =
        (0..jobs).map(|_| Running { since: Mutex::new(None), cancel: Arc::new(AtomicBool::new(false)) }).collect();
    let limit = Duration::from_secs_f64(s.timeout_s.max(0.1));
    let start = Instant::now();
    std::thread::scope(|scope| {
        // The watchdog: a case past its limit is cancelled at its next checkpoint.
        scope.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                for r in &running {
                    let late = r.since.lock().map(|t| t.is_some_and(|t| t.elapsed() > limit)).unwrap_or(false);
                    if late {
                        r.cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
        });
        let workers: Vec<_> = engines
            .into_iter()
            .zip(&running)
            .map(|(mut engine, r)| {
                let (book, params, next, results, dir) = (&book, &params, &next, &results, &dir);
                scope.spawn(move || {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
                    let mut work = || loop {
                        let i = next.fetch_add(1, Ordering::Relaxed) + s.start;
                        if i >= s.start + s.builds {
                            break;
                        }
                        let case = Case::draw(s.seed, i as u64, book, params);
                        r.cancel.store(false, Ordering::Relaxed);
                        if let Ok(mut t) = r.since.lock() {
                            *t = Some(Instant::now());
                        }
                        let (v, ms) = proxybuild::fault::with_cancel(r.cancel.clone(), || {
                            proxybuild::soak::run(&mut engine, &case, dir)
                        });
                        if let Ok(mut t) = r.since.lock() {
                            *t = None;
                        }
                        if v.is_finding() {
                            eprintln!("finding: case {} (seed {}): {v:?}", i, s.seed);
                            save(s.out.as_deref(), &case);
                        }
                        if let Ok(mut res) = results.lock() {
                            res.push((i as u64, v, ms));
                            if res.len() % 500 == 0 {
                                eprintln!(
                                    "soak: {} cases, {:.1}/s",
                                    res.len(),
                                    res.len() as f64 / start.elapsed().as_secs_f64().max(1e-9)
                                );
                            }
                        }
                    };
                    match &pool {
                        Some(p) => p.install(work),
                        None => work(),
                    }
                })
            })
            .collect();
        for w in workers {
            let _ = w.join();
        }
        done.store(true, Ordering::Relaxed);
    });
    let seconds = start.elapsed().as_secs_f64();
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|r| r.0);
    let count = |f: fn(&Verdict) -> bool| results.iter().filter(|r| f(&r.1)).count();
    let mut ms: Vec<f64> = results.iter().map(|r| r.2).collect();
    ms.sort_by(f64::total_cmp);
    let pct = |q: f64| ms.get(((ms.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0.0);
    let findings: Vec<serde_json::Value> = results
        .iter()
        .filter(|r| r.1.is_finding())
        .map(|r| serde_json::json!({"index": r.0, "verdict": r.1}))
        .collect();
    // What the refusals were: the diagnostic code of their first error, or `shell` for a shell
    // that did not load.
    let mut refused_by = std::collections::BTreeMap::<String, usize>::new();
    let mut examples = std::collections::BTreeMap::<String, String>::new();
    for r in &results {
        if let Verdict::Refused { reason } = &r.1 {
            let code = reason.split(':').next().filter(|c| !c.contains(' ') && !c.is_empty()).unwrap_or("shell");
            *refused_by.entry(code.to_string()).or_default() += 1;
            examples.entry(code.to_string()).or_insert_with(|| format!("case {}: {reason}", r.0));
        }
    }
    let mut slow: Vec<&(u64, Verdict, f64)> = results.iter().collect();
    slow.sort_by(|a, b| b.2.total_cmp(&a.2));
    let slowest: Vec<serde_json::Value> =
        slow.iter().take(5).map(|r| serde_json::json!({"index": r.0, "ms": (r.2 * 10.0).round() / 10.0})).collect();
    // The slowest case in full, to look at.
    let slowest_case = slow.first().map(|r| Case::draw(s.seed, r.0, &book, &params));
    if let Some(c) = &slowest_case {
        save(s.out.as_deref(), c);
    }
    Ok(serde_json::json!({
        "seed": s.seed,
        "slowest": slowest,
        "slowest_case": slowest_case,
        "refused_by": refused_by,
        "refusal_examples": examples,
        "cases": results.len(),
        "jobs": jobs,
        "seconds": (seconds * 10.0).round() / 10.0,
        "cases_per_s": (results.len() as f64 / seconds.max(1e-9) * 10.0).round() / 10.0,
        "built": count(|v| matches!(v, Verdict::Built { .. })),
        "refused": count(|v| matches!(v, Verdict::Refused { .. })),
        "faults": count(|v| matches!(v, Verdict::Fault { .. })),
        "bad_outputs": count(|v| matches!(v, Verdict::BadOutput { .. })),
        "ms": {"median": pct(0.5), "p99": pct(0.99), "max": pct(1.0)},
        "findings": findings,
    }))
}

/// A finding's recipe and shell, where `--out` says, to turn into a regression test.
fn save(out: Option<&std::path::Path>, case: &Case) {
    let Some(dir) = out else { return };
    let name = format!("case-{}-{}", case.seed, case.index);
    let _ = std::fs::create_dir_all(dir);
    let _ = std::fs::write(dir.join(format!("{name}.proxy")), case.recipe.replace("case.obj", &format!("{name}.obj")));
    if let Ok(raw) = case.raw_shell() {
        let _ = std::fs::write(dir.join(format!("{name}.obj")), obj_text(&raw));
    }
    let _ = std::fs::write(dir.join(format!("{name}.json")), serde_json::to_string_pretty(case).unwrap_or_default());
}

/// A raw shell as OBJ (outer rings only).
fn obj_text(raw: &proxybuild::shell::RawShell) -> String {
    let mut s = String::from("o case\n");
    for p in &raw.positions {
        s += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for f in &raw.faces {
        if let Some(r) = f.rings.first() {
            s += "f";
            for v in r {
                s += &format!(" {}", v + 1);
            }
            s += "\n";
        }
    }
    s
}

pub fn human(r: &serde_json::Value) -> String {
    let mut out = format!(
        "soak of the build path, seed {}: {} cases on {} thread(s) in {:.1} s ({:.1} cases/s)\n  built {}, refused {} (input or recipe errors a user can act on: {}), faults {}, bad outputs {}\n  ms per case: median {:.1}, p99 {:.1}, max {:.1}; slowest cases {}\n",
        r["seed"],
        r["cases"],
        r["jobs"],
        r["seconds"].as_f64().unwrap_or(0.0),
        r["cases_per_s"].as_f64().unwrap_or(0.0),
        r["built"],
        r["refused"],
        r["refused_by"],
        r["faults"],
        r["bad_outputs"],
        r["ms"]["median"].as_f64().unwrap_or(0.0),
        r["ms"]["p99"].as_f64().unwrap_or(0.0),
        r["ms"]["max"].as_f64().unwrap_or(0.0),
        r["slowest"],
    );
    for f in r["findings"].as_array().into_iter().flatten() {
        out += &format!("  finding: case {}: {}\n", f["index"], f["verdict"]);
    }
    out
}
