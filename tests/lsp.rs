//! The language server, driven in-process over its JSON-RPC interface (as an editor would):
//! diagnostics for checker and model problems, only the newest version published, hover,
//! completion, quick fixes, symbols, formatting, go to definition, the GLB written on save (and
//! kept on a failed build), shell files watched, and survival of hostile documents. The last
//! test drives it with a real client, Neovim.

use std::path::{Path, PathBuf};
use std::time::Duration;

use futures::StreamExt;
use proxybuild::lsp::{Backend, Options, service};
use serde_json::{Value, json};
use tower::{Service, ServiceExt};
use tower_lsp_server::jsonrpc::Request;
use tower_lsp_server::ls_types::Uri;
use tower_lsp_server::{ClientSocket, LspService};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

fn uri(p: &Path) -> String {
    Uri::from_file_path(p).unwrap().as_str().to_string()
}

struct Lsp {
    service: LspService<Backend>,
    socket: ClientSocket,
    id: i64,
}

impl Lsp {
    async fn start(root: &Path, options: Value) -> Lsp {
        let (service, socket) = service(Options::default());
        let mut l = Lsp { service, socket, id: 0 };
        let r = l
            .request("initialize", json!({"capabilities": {}, "rootUri": uri(root), "initializationOptions": options}))
            .await;
        assert!(r["capabilities"]["hoverProvider"].as_bool().unwrap_or(false), "{r}");
        l.notify("initialized", json!({})).await;
        l
    }

    async fn request(&mut self, method: &'static str, params: Value) -> Value {
        self.id += 1;
        let req = Request::build(method).id(self.id).params(params).finish();
        let resp = self.service.ready().await.unwrap().call(req).await.unwrap().expect("a response");
        let v = serde_json::to_value(resp).unwrap();
        assert!(v.get("error").is_none(), "{method}: {v}");
        v["result"].clone()
    }

    async fn notify(&mut self, method: &'static str, params: Value) {
        let req = Request::build(method).params(params).finish();
        let r = self.service.ready().await.unwrap().call(req).await.unwrap();
        assert!(r.is_none());
    }

    /// The params of the next notification `method` about a document (other messages skipped).
    async fn next(&mut self, method: &str, doc: &str) -> Value {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
        loop {
            let msg = tokio::time::timeout_at(deadline, self.socket.next())
                .await
                .unwrap_or_else(|_| panic!("{method} within 60 s"))
                .expect("the server is running");
            let v = serde_json::to_value(&msg).unwrap();
            if v["method"] == method && v["params"]["uri"] == doc {
                return v["params"].clone();
            }
        }
    }

    /// The next publishDiagnostics for a document.
    async fn publish(&mut self, doc: &str) -> Value {
        self.next("textDocument/publishDiagnostics", doc).await
    }

    /// The next `proxybuild/built` of a document: its model assembled (and written, on a save).
    async fn built(&mut self, doc: &str) -> Value {
        self.next("proxybuild/built", doc).await
    }

    async fn open(&mut self, p: &Path, text: &str) -> Value {
        self.notify(
            "textDocument/didOpen",
            json!({"textDocument": {"uri": uri(p), "languageId": "proxy", "version": 1, "text": text}}),
        )
        .await;
        self.publish(&uri(p)).await
    }

    async fn change(&mut self, p: &Path, version: i32, text: &str) {
        self.notify(
            "textDocument/didChange",
            json!({"textDocument": {"uri": uri(p), "version": version}, "contentChanges": [{"text": text}]}),
        )
        .await;
    }

    /// Saved: its diagnostics, once its model is also written (`proxybuild/built` follows them).
    async fn save(&mut self, p: &Path, text: &str) -> Value {
        self.notify("textDocument/didSave", json!({"textDocument": {"uri": uri(p)}, "text": text})).await;
        let diagnostics = self.publish(&uri(p)).await;
        self.built(&uri(p)).await;
        diagnostics
    }

    async fn at(&mut self, method: &'static str, p: &Path, line: u32, character: u32) -> Value {
        self.request(
            method,
            json!({"textDocument": {"uri": uri(p)}, "position": {"line": line, "character": character}}),
        )
        .await
    }
}

fn codes(publish: &Value) -> Vec<(String, u64)> {
    publish["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| (d["code"].as_str().unwrap().to_string(), d["range"]["start"]["line"].as_u64().unwrap()))
        .collect()
}

fn workspace() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    for f in ["house.obj", "arcade_hall.obj"] {
        std::fs::copy(example(f), dir.path().join(f)).unwrap();
    }
    let p = dir.path().to_path_buf();
    (dir, p)
}

// The house's own faces (`partition off`: its coarse walls stay whole), as the ids name them.
const BAD: &str = "shell \"house.obj\"\nstyle \"a modern house\"\nface 9999 = window\nwindow.recess_depth_m = 2\nwindo.head_profile = arched\nface 1 = floor\nface 1 = window\npartition off\n";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn diagnostics_follow_the_newest_text() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("r.proxy");
    let p = l.open(&doc, BAD).await;
    assert_eq!(
        codes(&p),
        vec![
            ("unknown-slot".into(), 2),
            ("param-out-of-range".into(), 3),
            ("unknown-role".into(), 4),
            ("duplicate".into(), 6)
        ]
    );
    let d = &p["diagnostics"][0];
    assert_eq!(d["severity"], 1);
    assert_eq!(d["source"], "proxybuild");
    assert_eq!(
        (d["range"]["start"]["character"].as_u64(), d["range"]["end"]["character"].as_u64()),
        (Some(5), Some(9)),
        "the id is underlined: {d}"
    );
    assert_eq!(p["version"], 1);
    // A burst of edits: whatever is published comes in version order, and the last is the newest.
    for v in 2..=8 {
        let text = if v == 8 {
            "shell \"house.obj\"\nstyle \"a modern house\"\npartition off\n".to_string()
        } else {
            format!("{BAD}face {v}000 = window\n")
        };
        l.change(&doc, v, &text).await;
    }
    let mut last = 0;
    loop {
        let p = l.publish(&uri(&doc)).await;
        let v = p["version"].as_i64().unwrap();
        assert!(v > last, "published out of order: {v} after {last}");
        last = v;
        if v == 8 {
            assert_eq!(codes(&p), vec![], "{p}");
            break;
        }
    }
    // Unicode before a problem: columns in UTF-16 units.
    l.change(
        &doc,
        9,
        "shell \"house.obj\"\nstyle \"maison ancienne à colombages 🏠\" # 🏠\nface 9999 = window\npartition off\n",
    )
    .await;
    let p = l.publish(&uri(&doc)).await;
    let slot = p["diagnostics"].as_array().unwrap().iter().find(|d| d["code"] == "unknown-slot").expect("unknown-slot");
    assert_eq!(slot["range"]["start"], json!({"line": 2, "character": 5}));
    // The style's words that matched nothing are reported even when the recipe has errors.
    assert!(codes(&p).contains(&("style-unmatched".to_string(), 1)), "{p}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn model_problems_land_on_their_lines_and_have_fixes() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("hall.proxy");
    let text = std::fs::read_to_string(example("arcade_hall.proxy")).unwrap();
    let p = l.open(&doc, &text).await;
    let model: Vec<&Value> = p["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| ["collision", "infeasible-slot", "floating-component"].contains(&d["code"].as_str().unwrap()))
        .collect();
    assert!(!model.is_empty(), "{p}");
    let d = model[0];
    assert_eq!(d["range"]["start"]["line"], 1, "no statement names the slot: the shell line: {d}");
    assert_eq!(d["severity"], 2);
    let slot = d["message"].as_str().unwrap().split(" (").next().unwrap().to_string();
    assert!(slot.starts_with("face ") || slot.starts_with("edge "), "the slot is named: {slot}");
    // Quick fixes: pin the fallback asset, or switch the slot off.
    let acts = l
        .request(
            "textDocument/codeAction",
            json!({"textDocument": {"uri": uri(&doc)}, "range": d["range"], "context": {"diagnostics": [d]}}),
        )
        .await;
    let titles: Vec<&str> = acts.as_array().unwrap().iter().map(|a| a["title"].as_str().unwrap()).collect();
    assert!(titles.iter().any(|t| t.starts_with("Pin the fallback asset")), "{titles:?}");
    let off = acts
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["title"].as_str().unwrap().starts_with(&format!("Set {slot} to")))
        .expect("switch off");
    let edit = &off["edit"]["changes"][uri(&doc)][0];
    let added = edit["newText"].as_str().unwrap();
    assert!(added.starts_with(&slot) && added.contains("= "), "{added}");
    // Applying it: that slot's problem is gone, and nothing else became an error.
    let fixed = format!("{text}{added}");
    l.change(&doc, 2, &fixed).await;
    let p2 = l.publish(&uri(&doc)).await;
    let still: Vec<&Value> = p2["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["message"].as_str().unwrap().starts_with(&format!("{slot} ")))
        .collect();
    assert!(still.is_empty(), "{still:?}");
    // Nothing became an error (warnings, and the style text's info, stay).
    assert!(p2["diagnostics"].as_array().unwrap().iter().all(|d| d["severity"] != 1), "{p2}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hover_completion_fixes_symbols_format_definition() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("r.proxy");
    let text = "shell \"house.obj\"\nstyle \"a medieval house with small arched windows\"\nface 3 = window\nwindow.recess_depth_m = 0.15\nface 3 asset = \"win_casement_oak\"\npartition off\n";
    let p = l.open(&doc, text).await;
    assert!(p["diagnostics"].as_array().unwrap().iter().all(|d| d["severity"] != 1), "{p}");
    // Hover on a slot: prediction, component, θ_i, size.
    let h = l.at("textDocument/hover", &doc, 2, 5).await;
    let md = h["contents"]["value"].as_str().unwrap();
    for want in [
        "face 3",
        "predicted:",
        "role: window (set by the recipe)",
        "asset `win_casement_oak`",
        "Φ_text",
        "θ_i:",
        "recess_depth_m",
        " m²",
    ] {
        assert!(md.contains(want), "hover lacks {want:?}: {md}");
    }
    // On a parameter, a role and an asset: their documentation.
    let h = l.at("textDocument/hover", &doc, 3, 10).await;
    assert!(
        h["contents"]["value"].as_str().unwrap().contains("window.recess_depth_m** — a number in [0.05, 0.4]"),
        "{h}"
    );
    let h = l.at("textDocument/hover", &doc, 2, 11).await;
    assert!(h["contents"]["value"].as_str().unwrap().contains("operator InsetAttach"), "{h}");
    let h = l.at("textDocument/hover", &doc, 4, 20).await;
    assert!(h["contents"]["value"].as_str().unwrap().contains("win_casement_oak"), "{h}");

    // Completion: statements, roles for a face, keys of a role, enum values, assets for the slot, slot ids.
    let labels = |v: &Value| -> Vec<String> {
        v.as_array().unwrap().iter().map(|i| i["label"].as_str().unwrap().to_string()).collect()
    };
    let complete = async |l: &mut Lsp, line: &str| -> Vec<String> {
        let t = format!("{text}{line}");
        l.change(&doc, 100 + line.len() as i32, &t).await;
        let _ = l.publish(&uri(&doc)).await;
        labels(&l.at("textDocument/completion", &doc, 6, line.chars().count() as u32).await)
    };
    let c = complete(&mut l, "").await;
    assert!(
        c.contains(&"shell".to_string()) && c.contains(&"faces".to_string()) && c.contains(&"window.".to_string()),
        "{c:?}"
    );
    let c = complete(&mut l, "face 2 = ").await;
    assert!(
        c.contains(&"window".to_string())
            && c.contains(&"sloped_roof".to_string())
            && !c.contains(&"pillar".to_string()),
        "{c:?}"
    );
    let c = complete(&mut l, "edge 2 = ").await;
    assert!(c.contains(&"pillar".to_string()) && !c.contains(&"window".to_string()), "{c:?}");
    let c = complete(&mut l, "window.").await;
    assert!(c.contains(&"head_profile".to_string()) && c.contains(&"mullion_grid".to_string()), "{c:?}");
    let c = complete(&mut l, "window.head_profile = ").await;
    assert_eq!(c, vec!["flat", "arched", "pointed"]);
    let c = complete(&mut l, "face 3 asset = ").await;
    assert!(c.contains(&"win_casement_oak".to_string()) && !c.iter().any(|a| a.starts_with("beam")), "{c:?}");
    let c = complete(&mut l, "face ").await;
    assert_eq!(c.len(), 8, "the house has 8 faces: {c:?}");

    // Quick fixes for the checker's codes.
    let bad = "shell \"house.obj\"\nwindo.head_profile = arched\nwindow.recess_depth_m = 2\nface 1 = floor\nface 1 = window\npartition off\n";
    l.change(&doc, 500, bad).await;
    let p = l.publish(&uri(&doc)).await;
    let fix = async |l: &mut Lsp, i: usize| -> Vec<(String, String)> {
        let d = &p["diagnostics"][i];
        let acts = l
            .request(
                "textDocument/codeAction",
                json!({"textDocument": {"uri": uri(&doc)}, "range": d["range"], "context": {"diagnostics": [d]}}),
            )
            .await;
        acts.as_array()
            .unwrap()
            .iter()
            .filter(|a| a["diagnostics"][0]["code"] == d["code"])
            .map(|a| {
                (
                    a["title"].as_str().unwrap().to_string(),
                    a["edit"]["changes"][uri(&doc)][0]["newText"].as_str().unwrap().to_string(),
                )
            })
            .collect()
    };
    assert_eq!(fix(&mut l, 0).await[0], ("Change to 'window'".to_string(), "window".to_string()));
    assert_eq!(fix(&mut l, 1).await[0], ("Clamp into range: 0.4".to_string(), "0.4".to_string()));
    let dup = fix(&mut l, 2).await;
    assert_eq!(dup[0].0, "Remove the earlier statement on line 4 (this one wins)");

    // Symbols, formatting, definition.
    let messy = "shell   \"house.obj\"\nface 3=window # mine\n";
    l.change(&doc, 600, messy).await;
    let _ = l.publish(&uri(&doc)).await;
    let syms = l.request("textDocument/documentSymbol", json!({"textDocument": {"uri": uri(&doc)}})).await;
    assert_eq!(
        labels(&syms.as_array().unwrap().iter().map(|s| json!({"label": s["name"]})).collect::<Value>()),
        vec!["shell \"house.obj\"", "face 3 = window"]
    );
    let f = l
        .request(
            "textDocument/formatting",
            json!({"textDocument": {"uri": uri(&doc)}, "options": {"tabSize": 4, "insertSpaces": true}}),
        )
        .await;
    assert_eq!(f[0]["newText"], "shell \"house.obj\"\nface 3 = window  # mine\n");
    let def = l.at("textDocument/definition", &doc, 0, 10).await;
    assert_eq!(def["uri"], uri(&ws.join("house.obj")));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn save_writes_the_glb_and_a_failed_build_keeps_it() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("r.proxy");
    let out = ws.join("out/house.glb");
    let good = "shell \"house.obj\"\nstyle \"a modern house\"\noutput \"out/house.glb\"\n";
    l.open(&doc, good).await;
    assert!(!out.exists(), "nothing is written before a save");
    l.notify("textDocument/didSave", json!({"textDocument": {"uri": uri(&doc)}, "text": good})).await;
    let p = l.publish(&uri(&doc)).await;
    // The diagnostics come first; then the model, written, is announced.
    let b = l.built(&uri(&doc)).await;
    assert_eq!(b["built"], true, "{b}");
    assert!(b["written"].as_str().is_some_and(|w| w.ends_with("out/house.glb")), "{b}");
    // The house's coarse walls are cut (`partition auto`), and the editor is told so.
    assert_eq!(codes(&p), vec![("partitioned".to_string(), 0)]);
    assert_eq!(p["diagnostics"][0]["severity"], 3, "information: {p}");
    let bytes = std::fs::read(&out).expect("written on save");
    assert_eq!(&bytes[..4], b"glTF");
    // A broken recipe saved: diagnostics, and the last good GLB stays.
    let p = l.save(&doc, &format!("{good}face 99 = window\n")).await;
    assert_eq!(codes(&p), vec![("partitioned".to_string(), 0), ("unknown-slot".to_string(), 3)]);
    assert_eq!(std::fs::read(&out).unwrap(), bytes);
    // Outputs outside the workspace are refused.
    let p = l.save(&doc, "shell \"house.obj\"\noutput \"../escape.glb\"\n").await;
    assert_eq!(codes(&p), vec![("partitioned".to_string(), 0), ("output-outside-workspace".to_string(), 1)]);
    assert!(!ws.parent().unwrap().join("escape.glb").exists());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shell_changed_by_another_tool_is_rebuilt() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("r.proxy");
    let shell = ws.join("house.obj");
    let text = "shell \"house.obj\"\nface 7 = empty_wall\npartition off\n";
    assert_eq!(codes(&l.open(&doc, text).await), vec![]);
    // Deleted: shell-not-found on the shell line.
    std::fs::remove_file(&shell).unwrap();
    assert_eq!(codes(&l.publish(&uri(&doc)).await), vec![("shell-not-found".to_string(), 0)]);
    // Saved back the way Blender does it: a temporary file renamed over the name.
    let tmp = ws.join("house.obj.tmp");
    std::fs::copy(example("house.obj"), &tmp).unwrap();
    std::fs::rename(&tmp, &shell).unwrap();
    assert_eq!(codes(&l.publish(&uri(&doc)).await), vec![]);
    // Rewritten with fewer faces: face 7 no longer exists.
    let obj = std::fs::read_to_string(example("house.obj")).unwrap();
    let fewer: String = obj
        .lines()
        .filter(|l| !l.starts_with("f "))
        .chain(obj.lines().filter(|l| l.starts_with("f ")).take(5))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&shell, fewer).unwrap();
    assert_eq!(codes(&l.publish(&uri(&doc)).await), vec![("unknown-slot".to_string(), 1)]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_documents_do_not_stop_the_server() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let nasty = [
        "\u{0}\u{1}\u{fffd}\n\"\"\"\nface 99999999999999999999 = window\n".to_string(),
        format!("shell \"{}\"\n", "../".repeat(50) + "etc/passwd"),
        "shell \"/dev/zero\"\n".to_string(),
        format!(
            "faces 0..4294967295 = window\nedges where length > 1e308 = beam\nwindow.mullion_grid = [{}]\n",
            "9,".repeat(10_000)
        ),
        "shell \"house.obj\"\nshell \"house.obj\"\n".repeat(2000),
        "# padding\n".repeat(200_000),
    ];
    for (i, t) in nasty.iter().enumerate() {
        let p = l.open(&ws.join(format!("n{i}.proxy")), t).await;
        assert!(!p["diagnostics"].as_array().unwrap().is_empty(), "document {i} has problems: {p}");
    }
    // With shells allowed from anywhere, a device is still refused, not read forever.
    let mut open = Lsp::start(&ws, json!({"allowShellsOutsideWorkspace": true})).await;
    let p = open.open(&ws.join("dev.proxy"), "shell \"/dev/zero\"\n").await;
    assert_eq!(codes(&p), vec![("shell-unreadable".to_string(), 0)]);
    // Still serving another document.
    let doc = ws.join("ok.proxy");
    assert_eq!(codes(&l.open(&doc, "shell \"house.obj\"\n").await), vec![("partitioned".to_string(), 0)]);
    let h = l.at("textDocument/hover", &doc, 0, 8).await;
    let md = h["contents"]["value"].as_str().unwrap();
    assert!(md.contains("43 faces") && md.contains("cut by `partition`; 8 faces in the file"), "{h}");
}

/// Issue 40: a build that panics (the test-only trigger, for shells named `boom.obj` only) is an
/// `internal-error` diagnostic on the document; the server goes on serving it and the others.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_internal_error_is_a_diagnostic_and_the_server_goes_on() {
    let (_d, ws) = workspace();
    std::fs::copy(ws.join("house.obj"), ws.join("boom.obj")).unwrap();
    proxybuild::fault::set_test_fault(Some("panic:boom.obj"));
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("boom.proxy");
    let p = l.open(&doc, "shell \"boom.obj\"\nstyle \"a modern house\"\n").await;
    assert_eq!(codes(&p), vec![("internal-error".to_string(), 0)], "{p}");
    let message = p["diagnostics"][0]["message"].as_str().unwrap();
    assert!(message.contains("test fault") && message.contains("please report it"), "{message}");
    let ok = ws.join("ok.proxy");
    assert_eq!(codes(&l.open(&ok, "shell \"house.obj\"\n").await), vec![("partitioned".to_string(), 0)]);
    // The same document again, still served.
    l.change(&doc, 2, "shell \"boom.obj\"\nstyle \"a gothic house\"\n").await;
    assert_eq!(codes(&l.publish(&uri(&doc)).await), vec![("internal-error".to_string(), 0)]);
}

/// A real editor: Neovim headless opens a recipe with errors and reads the diagnostics it got.
#[test]
fn neovim_receives_the_diagnostics() {
    let nvim = which_nvim();
    let (_d, ws) = workspace();
    let doc = ws.join("r.proxy");
    std::fs::write(&doc, BAD).unwrap();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/nvim/lsp_diag.lua");
    let o = std::process::Command::new(nvim)
        .args(["--headless", "-u", "NONE", "-i", "NONE", "-n", "-c"])
        .arg(format!("luafile {}", script.display()))
        .arg("--")
        .arg(&doc)
        .arg(env!("CARGO_BIN_EXE_proxybuild"))
        .arg("lsp")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "nvim failed: {out}{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<&str> = out.lines().collect();
    let tail = |l: &str| l.split_once(".proxy:").map(|x| x.1.to_string()).unwrap_or_default();
    let got: Vec<String> = lines.iter().map(|l| tail(l)).collect();
    assert!(got.iter().any(|l| l.starts_with("3:6: ERROR unknown-slot: there is no face 9999")), "{out}");
    assert!(
        got.iter().any(|l| l.starts_with("5:1: ERROR unknown-role: 'windo' is not a role; did you mean 'window'?")),
        "{out}"
    );
    assert!(got.iter().any(|l| l.starts_with("7:1: WARN") && l.contains("duplicate")), "{out}");
}

/// Neovim from Debian's package (`.ci/run` installs it; this installs it when missing and the
/// tests run as root, as on CI machines).
fn which_nvim() -> &'static str {
    let found = || std::process::Command::new("nvim").arg("--version").output().is_ok_and(|o| o.status.success());
    if !found() {
        let _ = std::process::Command::new("apt-get")
            .args(["install", "-y", "-q", "neovim"])
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status();
    }
    assert!(found(), "Neovim is needed for the real-client test: apt-get install neovim");
    "nvim"
}

/// A soak: 1,000 random edits in a row (half of them saved), then the last published diagnostics
/// and the last written GLB are those of a fresh build of the final text.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn soak_a_thousand_edits() {
    use rand::{Rng, SeedableRng};
    let (_d, ws) = workspace();
    std::fs::copy(example("timber_house.obj"), ws.join("timber_house.obj")).unwrap();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("soak.proxy");
    let base = "shell \"timber_house.obj\"\nstyle \"a medieval house with classic half-timbered walls and small arched windows\"\noutput \"out/soak.glb\"\n";
    l.open(&doc, base).await;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut lines: Vec<String> = Vec::new();
    for v in 2..1002 {
        // Valid edits accumulate (some removed again); an error is there for one step only.
        let (face, edge) = (rng.random_range(0..368), rng.random_range(0..770));
        let line = match rng.random_range(0..8) {
            0 => format!("window.head_profile = {}", ["flat", "arched", "pointed"][rng.random_range(0..3)]),
            1 => format!("window.recess_depth_m = {:.2}", rng.random_range(0.05..0.4)),
            2 => format!("face {face} = {}", ["window", "empty_wall", "opening"][rng.random_range(0..3)]),
            3 => format!("edge {edge} = {}", ["beam", "null", "pillar", "railing"][rng.random_range(0..4)]),
            4 => {
                format!("face {face} asset = \"{}\"", ["win_casement_oak", "win_ribbon_modern"][rng.random_range(0..2)])
            }
            _ => String::new(),
        };
        if line.is_empty() && !lines.is_empty() {
            let i = rng.random_range(0..lines.len());
            lines.remove(i);
        } else if !line.is_empty() {
            lines.push(line);
        }
        let transient = match rng.random_range(0..6) {
            0 => "fase 1 = floor \"unterminated\n",
            1 => "face 99999 = window\nwindow.head_profile = gothic\n",
            _ => "",
        };
        let text = format!("{base}{}{transient}", lines.iter().map(|l| format!("{l}\n")).collect::<String>());
        l.change(&doc, v, &text).await;
        if rng.random_bool(0.5) {
            l.notify("textDocument/didSave", json!({"textDocument": {"uri": uri(&doc)}, "text": text})).await;
        }
        if v % 100 == 0 {
            // Drain what was published so far.
            while let Ok(Some(_)) = tokio::time::timeout(Duration::from_millis(1), l.socket.next()).await {}
        }
    }
    // The final text, saved so the GLB is written.
    let final_text =
        format!("{base}{}window.head_profile = arched\n", lines.iter().map(|l| format!("{l}\n")).collect::<String>());
    l.change(&doc, 2000, &final_text).await;
    l.notify("textDocument/didSave", json!({"textDocument": {"uri": uri(&doc)}, "text": final_text})).await;
    let mut last = None;
    while let Ok(Some(msg)) = tokio::time::timeout(Duration::from_secs(5), l.socket.next()).await {
        let v = serde_json::to_value(&msg).unwrap();
        if v["method"] == "textDocument/publishDiagnostics" {
            last = Some(v["params"].clone());
        }
    }
    let last = last.expect("diagnostics were published");
    assert_eq!(last["version"], 2000);
    // A fresh build of the final text, outside the server.
    let mut e = proxybuild::engine::Engine::shipped(proxybuild::engine::Settings {
        workspace: Some(ws.clone()),
        ..Default::default()
    })
    .unwrap();
    let fresh = e.compute(&doc, &final_text);
    let want: Vec<(String, u64, String)> =
        fresh.diagnostics.iter().map(|d| (d.code.to_string(), d.span.line as u64 - 1, d.message.clone())).collect();
    let got: Vec<(String, u64, String)> = last["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            (
                d["code"].as_str().unwrap().to_string(),
                d["range"]["start"]["line"].as_u64().unwrap(),
                d["message"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(got, want);
    match &fresh.glb {
        Some(bytes) => {
            assert!(std::fs::read(ws.join("out/soak.glb")).unwrap() == *bytes, "the written GLB is the fresh build's")
        }
        None => panic!("the final recipe should build: {want:?}"),
    }
}

/// The Neovim setup shipped in editors/nvim, loaded as its README says.
#[test]
fn neovim_attaches_with_the_plugin() {
    let nvim = which_nvim();
    let (_d, ws) = workspace();
    let doc = ws.join("r.proxy");
    std::fs::write(&doc, BAD).unwrap();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new(nvim)
        .args(["--headless", "-u", "NONE", "-i", "NONE", "-n", "-c"])
        .arg(format!("luafile {}", root.join("tests/nvim/plugin_diag.lua").display()))
        .arg("--")
        .arg(&doc)
        .arg(root.join("editors/nvim"))
        .arg(env!("CARGO_BIN_EXE_proxybuild"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "nvim failed: {out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("r.proxy:3:6: unknown-slot") && out.contains("r.proxy:5:1: unknown-role"), "{out}");
}

/// A raw HTTP GET on loopback; the body.
fn http_get(addr: &str, path: &str) -> Vec<u8> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let at = buf.windows(4).position(|w| w == b"\r\n\r\n").map_or(buf.len(), |p| p + 4);
    buf[at..].to_vec()
}

/// `workspace/executeCommand proxybuild.preview URI` (the VS Code extension's "Open Preview to
/// the Side") serves the document's live preview, and every later computation of it reaches the
/// page's state: a broken edit is shown as not built (keeping the last good model), a fixed one
/// as a new model.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_preview_command_serves_the_document_and_follows_its_edits() {
    let (_d, ws) = workspace();
    let mut l = Lsp::start(&ws, json!({})).await;
    let doc = ws.join("r.proxy");
    let good = "shell \"house.obj\"\nstyle \"a modern house\"\noutput \"out/house.glb\"\n";
    l.open(&doc, good).await;
    let r =
        l.request("workspace/executeCommand", json!({"command": "proxybuild.preview", "arguments": [uri(&doc)]})).await;
    let url = r["url"].as_str().unwrap_or_else(|| panic!("{r}")).to_string();
    let addr = url.trim_start_matches("http://").split('/').next().unwrap().to_string();
    assert!(url.ends_with("/?recipe=0"), "{url}");
    let state = |addr: &str| -> Value { serde_json::from_slice(&http_get(addr, "/api/state")).unwrap() };
    let s0 = tokio::task::block_in_place(|| state(&addr));
    assert_eq!(s0["recipes"][0]["built"], true, "{s0}");
    let v0 = s0["recipes"][0]["model_version"].as_u64().unwrap();
    let glb = tokio::task::block_in_place(|| http_get(&addr, "/model/0.glb"));
    assert_eq!(&glb[..4], b"glTF");
    // A broken edit: not built, the last good model kept.
    l.change(&doc, 2, &format!("{good}face 99999 = window\n")).await;
    l.publish(&uri(&doc)).await;
    assert_eq!(l.built(&uri(&doc)).await["built"], false);
    let s1 = tokio::task::block_in_place(|| state(&addr));
    assert_eq!(s1["recipes"][0]["built"], false, "{s1}");
    assert_eq!(s1["recipes"][0]["model_version"].as_u64().unwrap(), v0);
    assert!(s1["recipes"][0]["diagnostics"].to_string().contains("unknown-slot"), "{s1}");
    // Fixed with another style: a new model.
    l.change(&doc, 3, "shell \"house.obj\"\nstyle \"a victorian townhouse\"\noutput \"out/house.glb\"\n").await;
    l.publish(&uri(&doc)).await;
    let b = l.built(&uri(&doc)).await;
    assert_eq!(
        (b["built"].as_bool(), b["version"].as_i64(), b["written"].as_str()),
        (Some(true), Some(3), None),
        "{b}"
    );
    let s2 = tokio::task::block_in_place(|| state(&addr));
    assert_eq!(s2["recipes"][0]["built"], true, "{s2}");
    assert!(s2["recipes"][0]["model_version"].as_u64().unwrap() > v0, "{s2}");
    assert_ne!(tokio::task::block_in_place(|| http_get(&addr, "/model/0.glb")), glb);
    // Asking again gives the same page.
    let again =
        l.request("workspace/executeCommand", json!({"command": "proxybuild.preview", "arguments": [uri(&doc)]})).await;
    assert_eq!(again["url"], url.as_str());
}
