//! Issue 17: the same batch on Dask distributed. A scheduler and two workers as separate
//! processes on loopback; `tools/dask/batch_dask.py` splits a CityJSONSeq stream into
//! partitions, pipes each through `proxybuild batch -` on a worker and gathers the outputs: GLBs,
//! CityJSONSeq and report identical to one `proxybuild batch -` over the whole stream.

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;
use serde_json::Value;

/// Processes killed when the test ends, passed or not.
struct Kill(Vec<Child>);

impl Drop for Kill {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Waits for `child` at most `limit`, killing it after.
fn finish(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// The Den Haag stream's features repeated `times`, each copy under new ids, and a line that
/// is not JSON after the first copy.
fn stream(times: usize) -> String {
    let src = std::fs::read_to_string(shared_data().join("cityjson/denhaag_random_5.city.jsonl")).unwrap();
    let lines: Vec<&str> = src.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut out = vec![lines[0].to_string()];
    for r in 0..times {
        for l in &lines[1..] {
            let f: Value = serde_json::from_str(l).unwrap();
            let id = |s: &str| Value::from(format!("{s}-copy{r}"));
            let mut objects = serde_json::Map::new();
            for (k, o) in f["CityObjects"].as_object().unwrap() {
                let mut o = o.clone();
                for key in ["parents", "children"] {
                    if let Some(a) = o.get_mut(key).and_then(Value::as_array_mut) {
                        for x in a.iter_mut() {
                            *x = id(x.as_str().unwrap());
                        }
                    }
                }
                objects.insert(id(k).as_str().unwrap().to_string(), o);
            }
            let g = serde_json::json!({"type": "CityJSONFeature", "id": id(f["id"].as_str().unwrap()),
                "CityObjects": objects, "vertices": f["vertices"]});
            out.push(g.to_string());
        }
        if r == 0 {
            out.push("{not json".into());
        }
    }
    out.join("\n") + "\n"
}

/// A run's outputs: file name → bytes (GLBs and the CityJSONSeq), and the report with the
/// folder made `OUT` and the timings left out.
fn outputs(dir: &Path) -> (BTreeMap<String, Vec<u8>>, Vec<Value>) {
    let files = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && !p.ends_with("report.jsonl"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    let real = dir.canonicalize().unwrap().display().to_string();
    let report = std::fs::read_to_string(dir.join("report.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(&l.replace(&real, "OUT")).unwrap();
            v.as_object_mut().unwrap().remove("ms");
            v
        })
        .collect();
    (files, report)
}

fn python() -> Command {
    let mut c = Command::new("python3");
    c.env("PYTHONUNBUFFERED", "1");
    c
}

#[test]
fn a_stream_on_a_dask_scheduler_and_two_workers_builds_what_one_process_builds() {
    let ok = python().args(["-c", "import distributed"]).status().is_ok_and(|s| s.success());
    assert!(ok, "python3 with Dask distributed is needed: pip install -r tools/dask/requirements.txt (.ci/run does)");
    let tmp = tempfile::tempdir().unwrap();
    let text = stream(6);
    let input = tmp.path().join("city.jsonl");
    std::fs::write(&input, &text).unwrap();
    let bin = env!("CARGO_BIN_EXE_proxybuild");
    let args = ["--style", "a brick house with a slate roof", "--format", "glb,cityjson", "--jobs", "1"];

    // One process over the whole stream.
    let reference = tmp.path().join("one");
    let mut c = Command::new(bin)
        .args(["batch", "-", "--out", reference.to_str().unwrap()])
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    c.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
    let one = finish(c, Duration::from_secs(300));
    assert_eq!(one.status.code(), Some(1), "the bad line fails: {}", stderr(&one));

    // A scheduler and two single-threaded workers, each its own process, on loopback.
    let sched_file = tmp.path().join("scheduler.json");
    let log = |name: &str| std::fs::File::create(tmp.path().join(name)).unwrap();
    let mut procs = Kill(Vec::new());
    procs.0.push(
        python()
            .args(["-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"])
            .arg("--scheduler-file")
            .arg(&sched_file)
            .stdout(log("scheduler.log"))
            .stderr(log("scheduler.err"))
            .spawn()
            .unwrap(),
    );
    let start = Instant::now();
    while !sched_file.is_file() && start.elapsed() < Duration::from_secs(90) {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(sched_file.is_file(), "the scheduler did not start");
    for k in 0..2 {
        procs.0.push(
            python()
                .args(["-m", "distributed.cli.dask_worker", "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1"])
                .args(["--no-dashboard", "--scheduler-file"])
                .arg(&sched_file)
                .stdout(log(&format!("worker{k}.log")))
                .stderr(log(&format!("worker{k}.err")))
                .spawn()
                .unwrap(),
        );
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tools/dask/batch_dask.py");
    let dask = tmp.path().join("dask");
    let c = python()
        .arg(&script)
        .arg(&input)
        .args(["--out", dask.to_str().unwrap(), "--scheduler-file", sched_file.to_str().unwrap()])
        .args(["--workers", "2", "--partition-size", "4", "--proxybuild", bin, "--"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let run = finish(c, Duration::from_secs(400));
    let worker_err = std::fs::read_to_string(tmp.path().join("worker0.err")).unwrap_or_default();
    assert_eq!(run.status.code(), Some(1), "some failed, like the one process: {}\n{worker_err}", stderr(&run));
    let summary: Value = serde_json::from_str(stdout(&run).trim()).unwrap();
    assert!(summary["partitions"].as_u64().unwrap() >= 8, "{summary}");
    assert_eq!(summary["workers_used"], 2, "both workers built partitions: {summary}");

    let (files_one, report_one) = outputs(&reference);
    let (files_dask, report_dask) = outputs(&dask);
    assert!(files_one.len() > 30 && files_one.contains_key("stdin.city.jsonl"), "{:?}", files_one.keys());
    assert_eq!(files_one.keys().collect::<Vec<_>>(), files_dask.keys().collect::<Vec<_>>());
    for (name, bytes) in &files_one {
        assert!(&files_dask[name] == bytes, "{name} differs between Dask and one process");
    }
    // The report: the same lines in the same order, the bad line at its line in the whole stream.
    assert_eq!(report_one, report_dask);
    let failed: Vec<&Value> = report_dask.iter().filter(|l| l["state"] == "failed").collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(failed[0]["id"], "-:7", "{}", failed[0]);
}
