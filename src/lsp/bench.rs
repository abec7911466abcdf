//! `proxybuild bench --lsp`: the language server measured as an editor sees it. A real server
//! process (`proxybuild lsp`) is driven over its stdin/stdout; per recipe and repetition a fresh
//! server opens the recipe (a full computation: shell, graph, encoder, every slot placed — timed
//! from `didOpen` to its `publishDiagnostics`), then saves it with one pin changed, several times
//! (timed from `didSave` to `publishDiagnostics`, to `proxybuild/built` once the GLB is written,
//! and to the live preview's server-sent event, the preview having been started with the
//! `proxybuild.preview` command and its `/events` followed over a socket). Medians, and the
//! incremental speed-up against the full computation of the same run.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::{Value, json};

#[derive(Debug, Serialize)]
pub struct RecipeFigures {
    pub recipe: String,
    pub slots: usize,
    /// didOpen → publishDiagnostics.
    pub full_open_ms: f64,
    /// didOpen → proxybuild/built (the model assembled).
    pub full_model_ms: f64,
    /// didSave → publishDiagnostics.
    pub pin_save_ms: f64,
    /// didSave → proxybuild/built (the GLB written).
    pub pin_written_ms: f64,
    /// didSave → the preview's event (the page is told to load the new model).
    pub pin_preview_ms: f64,
    pub speedup: f64,
    pub full_runs: usize,
    pub pin_runs: usize,
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub recipes: Vec<RecipeFigures>,
}

impl Report {
    pub fn human(&self) -> String {
        let mut s = String::from(
            "didOpen/didSave → publishDiagnostics, a real `proxybuild lsp` process over stdio (medians)\n",
        );
        for r in &self.recipes {
            s += &format!(
                "{:<28} {:>4} slots  first open: diagnostics {:>7.1} ms, model {:>7.1} ms   one-pin save: diagnostics {:>6.1} ms, GLB written {:>6.1} ms, preview {:>6.1} ms   speed-up {:>5.1}×   ({} and {} runs)\n",
                r.recipe,
                r.slots,
                r.full_open_ms,
                r.full_model_ms,
                r.pin_save_ms,
                r.pin_written_ms,
                r.pin_preview_ms,
                r.speedup,
                r.full_runs,
                r.pin_runs
            );
        }
        s
    }
}

struct Server {
    child: Child,
    stdin: ChildStdin,
    rx: mpsc::Receiver<Value>,
    id: i64,
}

impl Server {
    fn start(exe: &Path, root: &Path) -> Result<Server, String> {
        let mut child = Command::new(exe)
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("{}: {e}", exe.display()))?;
        let stdin = child.stdin.take().ok_or("no stdin")?;
        let stdout = child.stdout.take().ok_or("no stdout")?;
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            loop {
                let mut len = 0usize;
                loop {
                    let mut line = String::new();
                    if r.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let line = line.trim_end();
                    if line.is_empty() {
                        break;
                    }
                    if let Some(n) = line.strip_prefix("Content-Length: ") {
                        len = n.parse().unwrap_or(0);
                    }
                }
                let mut body = vec![0u8; len];
                if r.read_exact(&mut body).is_err() {
                    return;
                }
                if let Ok(v) = serde_json::from_slice::<Value>(&body)
                    && tx.send(v).is_err()
                {
                    return;
                }
            }
        });
        let mut s = Server { child, stdin, rx, id: 0 };
        let root_uri =
            tower_lsp_server::ls_types::Uri::from_file_path(root).map(|u| u.as_str().to_string()).unwrap_or_default();
        s.id += 1;
        s.send(json!({"jsonrpc": "2.0", "id": s.id, "method": "initialize", "params": {"capabilities": {}, "rootUri": root_uri}}))?;
        s.wait(|v| v.get("id") == Some(&json!(1)))?;
        s.send(json!({"jsonrpc": "2.0", "method": "initialized", "params": {}}))?;
        Ok(s)
    }

    fn send(&mut self, v: Value) -> Result<(), String> {
        let body = v.to_string();
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len())
            .and_then(|_| self.stdin.flush())
            .map_err(|e| format!("the server stopped: {e}"))
    }

    fn wait(&mut self, want: impl Fn(&Value) -> bool) -> Result<Value, String> {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let v = self.rx.recv_timeout(left).map_err(|_| "no answer from the server within 120 s".to_string())?;
            if want(&v) {
                return Ok(v);
            }
        }
    }

    fn publish(&mut self) -> Result<Value, String> {
        self.wait(|v| v["method"] == "textDocument/publishDiagnostics")
    }

    fn built(&mut self) -> Result<Value, String> {
        self.wait(|v| v["method"] == "proxybuild/built")
    }

    /// Starts the live preview of `uri`; its server-sent events, each as the instant it arrived.
    fn preview(&mut self, uri: &str) -> Result<mpsc::Receiver<Instant>, String> {
        self.id += 1;
        let id = self.id;
        self.send(json!({"jsonrpc": "2.0", "id": id, "method": "workspace/executeCommand", "params": {"command": "proxybuild.preview", "arguments": [uri]}}))?;
        let r = self.wait(|v| v.get("id") == Some(&json!(id)))?;
        let url = r["result"]["url"].as_str().ok_or_else(|| format!("no preview: {r}"))?;
        let addr = url.trim_start_matches("http://").split('/').next().unwrap_or_default().to_string();
        let mut sock = std::net::TcpStream::connect(&addr).map_err(|e| format!("{addr}: {e}"))?;
        write!(sock, "GET /events HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n")
            .map_err(|e| e.to_string())?;
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(sock).lines().map_while(Result::ok) {
                if line.starts_with("data:") && tx.send(Instant::now()).is_err() {
                    return;
                }
            }
        });
        Ok(rx)
    }

    fn stop(mut self) {
        let _ = self.send(json!({"jsonrpc": "2.0", "id": 999_999, "method": "shutdown"}));
        let _ = self.wait(|v| v.get("id") == Some(&json!(999_999)));
        let _ = self.send(json!({"jsonrpc": "2.0", "method": "exit"}));
        drop(self.stdin);
        let _ = self.child.wait();
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

/// Runs the benchmark on recipes (each copied with its shell into a scratch folder).
pub fn run(exe: &Path, recipes: &[PathBuf], reps: usize, pins: usize) -> Result<Report, String> {
    let scratch = std::env::temp_dir().join(format!("proxybuild-bench-{}", std::process::id()));
    let mut out = Vec::new();
    for recipe in recipes {
        let text = std::fs::read_to_string(recipe).map_err(|e| format!("{}: {e}", recipe.display()))?;
        let (header_recipe, _) = crate::recipe::parse(&text);
        let shell = header_recipe
            .statements
            .iter()
            .find_map(|s| if let crate::recipe::Stmt::Shell(p) = &s.stmt { Some(p.node.clone()) } else { None })
            .ok_or_else(|| format!("{}: no shell", recipe.display()))?;
        let dir = scratch.join(recipe.file_stem().unwrap_or_default());
        std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
        let src_shell = recipe.parent().unwrap_or(Path::new(".")).join(&shell);
        let name = Path::new(&shell).file_name().ok_or("shell has no file name")?;
        std::fs::copy(&src_shell, dir.join(name)).map_err(|e| format!("{}: {e}", src_shell.display()))?;
        let body: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("shell") && !l.trim_start().starts_with("output"))
            .map(|l| format!("{l}\n"))
            .collect();
        let base = format!("shell \"{}\"\noutput \"out/bench.glb\"\n{body}", name.to_string_lossy());
        let doc = dir.join("bench.proxy");
        let uri =
            tower_lsp_server::ls_types::Uri::from_file_path(&doc).map(|u| u.as_str().to_string()).unwrap_or_default();
        let (mut full, mut full_model, mut pin, mut written, mut previewed) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        // The slot count, and the windows whose pins the edits change, from one computation here.
        let mut engine = crate::engine::Engine::shipped(crate::engine::Settings::default())?;
        let o = engine.compute(&doc, &base);
        let b = o.building.ok_or_else(|| format!("{}: the recipe does not build", recipe.display()))?;
        let slots = b.slots.len();
        let windows: Vec<usize> =
            b.slots.iter().filter(|s| s.role == "window" && s.asset.is_some()).map(|s| s.id).collect();
        if windows.is_empty() {
            return Err(format!("{}: no window to pin", recipe.display()));
        }
        for _ in 0..reps {
            let mut s = Server::start(exe, &dir)?;
            let t = Instant::now();
            s.send(json!({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": {"uri": uri, "languageId": "proxy", "version": 1, "text": base}}}))?;
            s.publish()?;
            full.push(t.elapsed().as_secs_f64() * 1e3);
            s.built()?;
            full_model.push(t.elapsed().as_secs_f64() * 1e3);
            let events = s.preview(&uri)?;
            // The preview's first event (the document published to it), not a save's.
            let _ = events.recv_timeout(Duration::from_secs(5));
            for k in 0..pins {
                // Saved with the edit in it (the text rides on didSave): one slot's pin changed.
                let text = format!(
                    "{base}face {} window.recess_depth_m = {:.2}\n",
                    windows[k % windows.len()],
                    0.1 + 0.02 * (k % 8) as f64
                );
                let t = Instant::now();
                s.send(json!({"jsonrpc": "2.0", "method": "textDocument/didSave", "params": {"textDocument": {"uri": uri}, "text": text}}))?;
                s.publish()?;
                pin.push(t.elapsed().as_secs_f64() * 1e3);
                s.built()?;
                written.push(t.elapsed().as_secs_f64() * 1e3);
                let at = events.recv_timeout(Duration::from_secs(120)).map_err(|_| "no preview event within 120 s")?;
                previewed.push(at.duration_since(t).as_secs_f64() * 1e3);
            }
            s.stop();
        }
        let (f, p) = (median(full.clone()), median(pin.clone()));
        out.push(RecipeFigures {
            recipe: recipe.display().to_string(),
            slots,
            full_open_ms: crate::geom::round6(f),
            full_model_ms: crate::geom::round6(median(full_model)),
            pin_save_ms: crate::geom::round6(p),
            pin_written_ms: crate::geom::round6(median(written)),
            pin_preview_ms: crate::geom::round6(median(previewed)),
            speedup: crate::geom::round6(if p > 0.0 { f / p } else { 0.0 }),
            full_runs: full.len(),
            pin_runs: pin.len(),
        });
    }
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(Report { recipes: out })
}
