//! `proxybuild watch --serve`: the live preview. The server answers only its own routes (no
//! path reaches a file), serves the recipe's last good GLB and what made a slot, and a real
//! headless Chromium (Debian's `chromium`, driven by playwright-core from `viewer/`) sees the
//! building drawn, the role view, a clicked component's slot, and the rebuilt building after the
//! recipe is saved.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `proxybuild watch --serve 127.0.0.1:0 RECIPE`, with the address it printed.
struct Served {
    child: Child,
    addr: String,
    out: mpsc::Receiver<String>,
}

impl Served {
    fn start(recipe: &Path) -> Served {
        let mut child = Command::new(env!("CARGO_BIN_EXE_proxybuild"))
            .args(["watch", "--serve", "127.0.0.1:0"])
            .arg(recipe)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, out) = mpsc::channel();
        let stdout = child.stdout.take().unwrap();
        let t = tx.clone();
        std::thread::spawn(move || {
            for l in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = t.send(l);
            }
        });
        let stderr = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for l in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(l);
            }
        });
        let mut s = Served { child, addr: String::new(), out };
        let line = s.until("preview: http://");
        s.addr = line.trim_start_matches("preview: http://").trim_end_matches('/').to_string();
        s.until("watching 1 recipe");
        s
    }

    fn until(&self, want: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(120);
        let mut got = Vec::new();
        loop {
            match self.out.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(l) if l.contains(want) => return l,
                Ok(l) => got.push(l),
                Err(_) => panic!("no line with {want:?}; got {got:?}"),
            }
        }
    }

    fn get(&self, target: &str, host: &str) -> (u16, Vec<u8>) {
        get(&self.addr, target, host)
    }
}

/// A raw HTTP/1.1 request line (any target) with this Host; the status and the body.
fn get(addr: &str, target: &str, host: &str) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET {target} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let head_end = buf.windows(4).position(|w| w == b"\r\n\r\n").map_or(buf.len(), |p| p + 4);
    let head = String::from_utf8_lossy(&buf[..head_end]).to_string();
    let status = head.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (status, buf[head_end..].to_vec())
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An example (recipe and shell) in a folder of its own (the test edits its recipe).
fn example(dir: &Path, name: &str) -> PathBuf {
    for f in [format!("{name}.proxy"), format!("{name}.obj")] {
        std::fs::copy(root().join("examples").join(&f), dir.join(&f)).unwrap();
    }
    dir.join(format!("{name}.proxy"))
}

fn timber_house(dir: &Path) -> PathBuf {
    example(dir, "timber_house")
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).collect()).unwrap_or_default()
}

/// A slot a diagnostic names may have nothing in the model to tint (an infeasible edge has no
/// component): the state carries the outline of every such slot, and /api/slot any slot's.
#[test]
fn the_state_outlines_the_slots_of_its_diagnostics() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = example(dir.path(), "arcade_hall");
    let s = Served::start(&recipe);
    let host = s.addr.clone();
    let (code, state) = s.get("/api/state", &host);
    assert_eq!(code, 200);
    let state: serde_json::Value = serde_json::from_slice(&state).unwrap();
    let r = &state["recipes"][0];
    let named: std::collections::BTreeSet<&str> = r["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|d| d["slots"].as_array().unwrap().iter().filter_map(|x| x.as_str()))
        .collect();
    assert!(named.iter().any(|n| n.starts_with("edge ")), "arcade_hall has diagnosed edge slots: {named:?}");
    for name in &named {
        let line = floats(&r["marks"][name]);
        assert!(!line.is_empty() && line.len().is_multiple_of(6), "{name}: {line:?}");
        // In metres about the building (the hall is some 30 m long), not the file's coordinates.
        assert!(line.iter().all(|x| x.is_finite() && x.abs() < 200.0), "{name}: {line:?}");
        let (kind, id) = name.split_once(' ').unwrap();
        if kind == "edge" {
            assert_eq!(line.len(), 6, "an edge is one segment: {name}");
        }
        let (code, slot) = s.get(&format!("/api/slot/0/{kind}/{id}"), &host);
        assert_eq!(code, 200, "{name}");
        let slot: serde_json::Value = serde_json::from_slice(&slot).unwrap();
        assert_eq!(floats(&slot["outline"]), line, "{name}: /api/slot says the same outline");
    }
}

#[test]
fn the_preview_server_serves_its_routes_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = timber_house(dir.path());
    let s = Served::start(&recipe);
    let host = s.addr.clone();
    let (code, page) = s.get("/", &host);
    assert_eq!(code, 200);
    assert!(String::from_utf8_lossy(&page).contains("src=\"viewer.js\""));
    let (code, js) = s.get("/viewer.js", &host);
    assert!(code == 200 && js.len() > 100_000, "{code} {}", js.len());
    let (code, glb) = s.get("/model/0.glb", &host);
    assert_eq!(code, 200);
    assert_eq!(&glb[..4], b"glTF", "the served model is the GLB");
    assert_eq!(glb, std::fs::read(dir.path().join("out/timber_house.glb")).unwrap(), "the same bytes build wrote");
    let (code, state) = s.get("/api/state", &host);
    assert_eq!(code, 200);
    let state: serde_json::Value = serde_json::from_slice(&state).unwrap();
    assert_eq!(state["recipes"][0]["built"], true);
    assert!(state["recipes"][0]["slots"].as_u64().unwrap() > 100, "{state}");
    // What made slot face 0, with the recipe lines of its role's pins.
    let (code, slot) = s.get("/api/slot/0/face/0", &host);
    assert_eq!(code, 200);
    let slot: serde_json::Value = serde_json::from_slice(&slot).unwrap();
    assert_eq!(slot["slot"], "face 0");
    assert!(slot["role"].is_string() && slot["prob"].is_number(), "{slot}");
    // The parameters a recipe may pin on it: its role's, not θ_i's measurements (area_m2).
    let params: Vec<&str> = slot["params"].as_array().unwrap().iter().filter_map(|p| p.as_str()).collect();
    assert!(params.contains(&"colour") && !params.contains(&"area_m2"), "{slot}");
    assert!(slot["theta_i"]["area_m2"].is_number(), "{slot}");
    // Outside the routes: nothing, whatever the path says.
    for target in [
        "/../../etc/passwd",
        "/model/../../../../etc/passwd",
        "//etc/passwd",
        "/etc/passwd",
        "/model/0.glb/../../timber_house.proxy",
        "/model/-1.glb",
        "/model/7.glb",
        "/timber_house.proxy",
        "/out/timber_house.glb",
        "/api/slot/0/face/999999",
        "/api/slot/0/roof/1",
        &format!("http://{host}/etc/passwd"),
    ] {
        let (code, body) = s.get(target, &host);
        assert_eq!(code, 404, "{target}");
        assert!(!String::from_utf8_lossy(&body).contains("root:"), "{target}");
    }
    // Another site's name for this address (DNS rebinding) is refused.
    assert_eq!(s.get("/model/0.glb", "evil.example").0, 403);
}

#[test]
fn a_browser_sees_the_building_and_its_rebuild_after_a_save() {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    assert!(
        Path::new(&chromium).exists(),
        "{chromium} not found: install Debian's chromium package (.ci/run does), or set CHROMIUM"
    );
    assert!(
        root().join("viewer/node_modules/playwright-core").exists(),
        "viewer/node_modules missing: run `npm ci --prefix viewer` (.ci/run does)"
    );
    let dir = tempfile::tempdir().unwrap();
    let recipe = timber_house(dir.path());
    let s = Served::start(&recipe);
    let out = Command::new("node")
        .arg(root().join("viewer/test/e2e.mjs"))
        .arg(format!("http://{}/", s.addr))
        .arg(&recipe)
        .arg(dir.path())
        .arg("a modern house with white rendered walls and a flat green roof")
        .env("CHROMIUM", &chromium)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "e2e.mjs failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("")).unwrap();
    eprintln!("{r:#}");
    assert_eq!(r["page_errors"], serde_json::json!([]), "the page threw");
    let coverage = r["coverage"].as_f64().unwrap();
    assert!(coverage > 0.05, "the building covers {coverage} of the picture: not drawn");
    assert_eq!(r["roles_differ"], true, "the role view looks like the materials view");
    assert!(r["legend"].as_str().unwrap().contains("empty_wall"), "{}", r["legend"]);
    let slot = r["slot"]["name"].as_str().unwrap_or_default().to_string();
    assert!(slot.starts_with("face ") || slot.starts_with("edge "), "the click found no slot: {}", r["slot"]);
    assert!(r["slot"]["info"]["role"].is_string(), "the slot's information: {}", r["slot"]);
    assert!(r["slot_panel"].as_str().unwrap().contains(&slot), "{}", r["slot_panel"]);
    let unbuilt = r["unbuilt"].as_str().unwrap_or_default();
    assert!(
        r["marks"].as_array().unwrap().iter().any(|m| m == unbuilt),
        "the highlighted slot {unbuilt} has no component, so the page outlines it: marks {}",
        r["marks"]
    );
    assert_eq!(r["edit_differs"], true, "the picture did not change after the save");
    let ms = r["reload_ms"].as_f64().unwrap();
    assert!(ms < 2000.0, "the rebuilt building was shown {ms} ms after the save");
    assert!(r["coverage_after"].as_f64().unwrap() > 0.05);
    s.until("rebuilt in");
}

/// The viewer the binary embeds (`viewer/dist/viewer.js`) is what esbuild makes of its source
/// today: `npm run build --prefix viewer` was run after the last change.
#[test]
fn the_embedded_viewer_is_the_bundle_of_its_source() {
    let viewer = root().join("viewer");
    let esbuild = viewer.join("node_modules/.bin/esbuild");
    assert!(esbuild.exists(), "viewer/node_modules missing: run `npm ci --prefix viewer` (.ci/run does)");
    let package: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(viewer.join("package.json")).unwrap()).unwrap();
    let script = package["scripts"]["build"].as_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("viewer.js");
    let args: Vec<String> = script
        .split_whitespace()
        .skip(1)
        .map(|a| if a.starts_with("--outfile=") { format!("--outfile={}", fresh.display()) } else { a.to_string() })
        .collect();
    let o = Command::new(&esbuild).args(&args).current_dir(&viewer).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read(&fresh).unwrap() == std::fs::read(viewer.join("dist/viewer.js")).unwrap(),
        "viewer/dist/viewer.js is stale: run `npm run build --prefix viewer` and commit it"
    );
}

/// Neovim's `:ProxybuildPreview` (editors/nvim/proxybuild.lua) starts the preview server for the
/// buffer's recipe and opens its page; the server stops with Neovim.
#[test]
fn neovim_opens_the_preview_of_its_recipe() {
    let nvim = which("nvim").expect("nvim not found: install Neovim (.ci/run does)");
    let dir = tempfile::tempdir().unwrap();
    let recipe = timber_house(dir.path());
    let done = dir.path().join("DONE");
    let mut child = Command::new(nvim)
        .args(["--headless", "-u", "NONE", "-i", "NONE", "-n", "-c"])
        .arg(format!("luafile {}", root().join("tests/nvim/preview.lua").display()))
        .arg("--")
        .arg(&recipe)
        .arg(root().join("editors/nvim"))
        .arg(env!("CARGO_BIN_EXE_proxybuild"))
        .arg(&done)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let url = line.trim().strip_prefix("opened http://").unwrap_or_else(|| {
        let _ = child.kill();
        let mut err = String::new();
        let _ = child.stderr.take().unwrap().read_to_string(&mut err);
        panic!("no URL opened: {line:?} {err}")
    });
    let addr = url.trim_end_matches('/').to_string();
    let (code, state) = get(&addr, "/api/state", &addr);
    let _ = std::fs::write(&done, "");
    assert_eq!(code, 200);
    let state: serde_json::Value = serde_json::from_slice(&state).unwrap();
    assert_eq!(state["recipes"][0]["name"], recipe.display().to_string(), "{state}");
    assert!(child.wait().unwrap().success(), "nvim failed");
    // The server went with Neovim.
    let deadline = Instant::now() + Duration::from_secs(10);
    while TcpStream::connect(&addr).is_ok() {
        assert!(Instant::now() < deadline, "the preview server outlived Neovim");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?.to_str()?.split(':').map(|d| Path::new(d).join(name)).find(|p| p.exists())
}
