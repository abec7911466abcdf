//! The opt-in LLM attribute source against a loopback HTTP server that speaks Ollama's
//! `/api/generate` wire protocol, with a recorded answer and every kind of bad one: prose and
//! out-of-range values around the JSON, an HTTP error, a timeout, a refusal. Each repair is an
//! `llm-fallback` diagnostic; answers are cached on disk, so the second run needs no server and
//! gives the same attributes; off without `proxybuild.toml`; a non-loopback host in the project
//! file is refused.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use common::*;
use serde_json::Value;

const WINDOW: &str = r#"{"slot_id":"face_003","role_label_r":"window","geometry_context":{"polygon_center":[0,0,0],"normal_vector":[1,0,0],"bounding_box_2d":{"width_u":1.2,"height_v":1.8}},"semantic_attributes":{"family":"timber_mullioned_casement","materials":["aged wood","glass"],"style_tags":["medieval","timbered"]},"procedural_params_theta_r":{"head_profile":"pointed","recess_depth_m":0.22,"frame_thickness_m":0.09,"mullion_grid":[3,4],"shutters":false}}"#;
const WALL: &str = "Here you go:\n```json\n{\"semantic_attributes\":{\"family\":\"wattle and daub\",\"materials\":[\"lime\"],\"style_tags\":[\"medieval\"]},\"procedural_params_theta_r\":{\"finish\":\"marble\",\"thickness_m\":9}}\n```\nHope it helps!";

struct Fake {
    port: u16,
    requests: Arc<AtomicUsize>,
    bodies: Arc<Mutex<Vec<Value>>>,
    /// Embedding answers with one vector too few.
    bad_embed: Arc<std::sync::atomic::AtomicBool>,
}

/// A deterministic embedding: each word adds to one of 16 dimensions (texts sharing words point
/// the same way).
fn embedding(text: &str) -> Vec<f64> {
    let mut v = vec![0.01; 16];
    for w in text.split(|c: char| !c.is_alphanumeric()).filter(|w| w.len() > 2) {
        let h = w.to_lowercase().bytes().fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
        v[(h % 16) as usize] += 1.0;
    }
    v
}

/// Serves `/api/generate`: by the prompt's role, a recorded answer, a malformed one, an HTTP
/// error, a hang past the client's timeout, or a refusal.
fn fake_ollama() -> Fake {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let requests = Arc::new(AtomicUsize::new(0));
    let bodies = Arc::new(Mutex::new(Vec::new()));
    let bad_embed = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (r, b, bad) = (requests.clone(), bodies.clone(), bad_embed.clone());
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { continue };
            let (r, b, bad) = (r.clone(), b.clone(), bad.clone());
            std::thread::spawn(move || {
                let mut reader = BufReader::new(stream.try_clone().unwrap());
                let mut len = 0usize;
                let mut first = String::new();
                loop {
                    let mut line = String::new();
                    if reader.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    if line == "\r\n" {
                        break;
                    }
                    if first.is_empty() {
                        first = line.clone();
                    }
                    if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                        len = v.trim().parse().unwrap_or(0);
                    }
                }
                let mut body = vec![0; len];
                reader.read_exact(&mut body).unwrap();
                let req: Value = serde_json::from_slice(&body).unwrap();
                r.fetch_add(1, Ordering::SeqCst);
                if first.starts_with("POST /api/embed ") {
                    let inputs: Vec<String> = req["input"]
                        .as_array()
                        .map(|a| a.iter().map(|x| x.as_str().unwrap_or("").to_string()).collect())
                        .unwrap_or_default();
                    let mut vecs: Vec<Vec<f64>> = inputs.iter().map(|t| embedding(t)).collect();
                    if bad.load(Ordering::SeqCst) {
                        vecs.pop();
                    }
                    let body = serde_json::json!({"model": req["model"], "embeddings": vecs}).to_string();
                    let _ = write!(
                        stream,
                        "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                        body.len()
                    );
                    return;
                }
                let prompt = req["prompt"].as_str().unwrap_or("").to_string();
                b.lock().unwrap().push(req);
                let role = prompt.split("Predicted Role: \"").nth(1).and_then(|x| x.split('"').next()).unwrap_or("");
                let (status, answer) = match role {
                    "window" => ("200 OK", WINDOW.to_string()),
                    "empty_wall" => ("200 OK", WALL.to_string()),
                    "sloped_roof" => ("500 Internal Server Error", String::new()),
                    "floor" => {
                        std::thread::sleep(std::time::Duration::from_secs(4));
                        ("200 OK", WINDOW.to_string())
                    }
                    _ => ("200 OK", "I'm sorry, I can't help with designing buildings.".to_string()),
                };
                let body = if status.starts_with("200") {
                    serde_json::json!({"model": "fake", "created_at": "2026-12-15T00:00:00Z", "response": answer, "done": true}).to_string()
                } else {
                    "{\"error\":\"model crashed\"}".to_string()
                };
                let _ = write!(
                    stream,
                    "HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                    body.len()
                );
            });
        }
    });
    Fake { port, requests, bodies, bad_embed }
}

fn project(dir: &Path, config: &str) -> PathBuf {
    std::fs::copy(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/house.obj"), dir.join("house.obj")).unwrap();
    if !config.is_empty() {
        std::fs::write(dir.join("proxybuild.toml"), config).unwrap();
    }
    let r = dir.join("r.proxy");
    std::fs::write(
        &r,
        "shell \"house.obj\"\nstyle \"a medieval house with classic half-timbered walls\"\nface 3 = window\n",
    )
    .unwrap();
    r
}

fn attributes(r: &Path) -> (Value, String) {
    let o = run(&["attributes", r.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    (serde_json::from_slice(&o.stdout).unwrap(), stderr(&o))
}

#[test]
fn the_llm_path_validates_every_answer_and_caches_it() {
    let fake = fake_ollama();
    let dir = tempfile::tempdir().unwrap();
    let r = project(
        dir.path(),
        &format!(
            "[llm]\nhost = \"http://127.0.0.1:{}\"\nmodel = \"fake\"\ntimeout_s = 1.5\ncache = \"llm-cache\"\n",
            fake.port
        ),
    );
    let (a, err) = attributes(&r);
    let roles: Vec<String> = a["theta_r"].as_object().unwrap().keys().cloned().collect();
    assert!(
        fake.requests.load(Ordering::SeqCst) >= 4,
        "one request per role present: {}",
        fake.requests.load(Ordering::SeqCst)
    );
    // The request: the paper's system prompt, the style and geometry, a JSON schema.
    let first = fake.bodies.lock().unwrap()[0].clone();
    assert!(first["system"].as_str().unwrap().contains("expert architectural computational designer"), "{first}");
    assert!(
        first["prompt"].as_str().unwrap().contains("half-timbered")
            && first["prompt"].as_str().unwrap().contains("width_u="),
        "{first}"
    );
    assert_eq!(first["format"]["type"], "object", "structured outputs: {first}");
    assert_eq!(first["model"], "fake");

    // The recorded answer is taken whole.
    let w = &a["theta_r"]["window"];
    assert_eq!(w["semantic_attributes"]["family"], "timber_mullioned_casement");
    assert_eq!(w["procedural_params_theta_r"]["head_profile"], "pointed");
    assert_eq!(w["procedural_params_theta_r"]["mullion_grid"], serde_json::json!([3, 4]));
    let slot = a["slots"].as_array().unwrap().iter().find(|s| s["id"] == 3 && s["role"] == "window").unwrap();
    assert_eq!(slot["theta_i"]["head_profile"], "pointed", "θ_i follows the LLM's θ_r");
    // The malformed one: the family taken, the enum from the rules, the thickness clamped.
    let wall = &a["theta_r"]["empty_wall"];
    assert_eq!(wall["semantic_attributes"]["family"], "wattle and daub");
    assert_ne!(wall["procedural_params_theta_r"]["finish"], "marble");
    assert_eq!(wall["procedural_params_theta_r"]["thickness_m"].as_f64(), Some(0.8), "clamped to the range's top");
    for want in [
        "warning[llm-fallback]: empty_wall: text around the JSON was ignored",
        "empty_wall.finish: 'marble'",
        "empty_wall.thickness_m: 9 is outside",
        "sloped_roof: the model 'fake'",
        "floor: the model 'fake'",
        "no answer within",
        "holds no JSON object",
    ] {
        assert!(err.contains(want), "no diagnostic with {want:?}:\n{err}");
    }
    assert!(err.contains("r.proxy:2:7: warning[llm-fallback]"), "on the style line:\n{err}");
    // Failed roles keep the rules' attributes.
    assert!(roles.contains(&"sloped_roof".to_string()));

    // Cached: the same attributes with no server at all (answers that failed are asked again).
    let before = fake.requests.load(Ordering::SeqCst);
    let (again, _) = attributes(&r);
    assert_eq!(again["theta_r"]["window"], a["theta_r"]["window"]);
    assert_eq!(again["theta_r"]["empty_wall"], a["theta_r"]["empty_wall"]);
    let asked = fake.requests.load(Ordering::SeqCst) - before;
    assert!(asked <= 3, "the cached roles are not asked again ({asked} requests)");
    // The roles asked depend on what the shipped model finds in the house; all but window,
    // empty_wall, sloped_roof (an error) and floor (a timeout) get a refusal.
    let asked_roles: std::collections::BTreeSet<String> = fake
        .bodies
        .lock()
        .unwrap()
        .iter()
        .filter_map(|b| {
            b["prompt"]
                .as_str()
                .and_then(|p| p.split("Predicted Role: \"").nth(1))
                .and_then(|x| x.split('"').next())
                .map(str::to_string)
        })
        .collect();
    let refused =
        asked_roles.iter().filter(|r| !["window", "empty_wall", "sloped_roof", "floor"].contains(&r.as_str())).count();
    assert!(refused >= 1, "some role is refused: {asked_roles:?}");
    let cached: Vec<_> = std::fs::read_dir(dir.path().join("llm-cache")).unwrap().collect();
    assert_eq!(
        cached.len(),
        2 + refused,
        "window, empty_wall and the refusals are cached; the error and the timeout are not ({asked_roles:?})"
    );
}

#[test]
fn off_without_a_config_and_only_loopback_from_a_project_file() {
    let fake = fake_ollama();
    let dir = tempfile::tempdir().unwrap();
    let r = project(dir.path(), "");
    let (a, err) = attributes(&r);
    assert_eq!(fake.requests.load(Ordering::SeqCst), 0);
    assert!(!err.contains("llm"), "{err}");
    assert_eq!(a["theta_r"]["window"]["style"], "medieval half-timbered");

    // A project file naming another machine: refused, the rules used.
    let dir2 = tempfile::tempdir().unwrap();
    let r2 = project(dir2.path(), "[llm]\nhost = \"http://192.0.2.7:11434\"\nmodel = \"fake\"\n");
    let (a2, err) = attributes(&r2);
    assert!(err.contains("warning[llm-host-refused]") && err.contains("192.0.2.7"), "{err}");
    assert_eq!(a2["theta_r"], a["theta_r"]);
    // The user's own setting may name a host (here the loopback fake, standing in for another machine).
    let o =
        run(&["attributes", r2.to_str().unwrap(), "--json", "--llm-host", &format!("http://127.0.0.1:{}", fake.port)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fake.requests.load(Ordering::SeqCst) > 0);
    assert!(!stderr(&o).contains("llm-host-refused"));
    // A broken config file is a diagnostic, not a failure.
    std::fs::write(dir.path().join("proxybuild.toml"), "[llm]\nmodle = 3\n").unwrap();
    let (_, err) = attributes(&r);
    assert!(err.contains("warning[llm-fallback]") && err.contains("proxybuild.toml"), "{err}");
}

/// Φ_text from dense embeddings (`embed_model`): the scores change against the lexical model,
/// the vectors are cached (the second build needs no server and gives the same bytes), and a
/// malformed answer falls back to the lexical model with a diagnostic.
#[test]
fn dense_embeddings_score_the_text_when_configured() {
    let fake = fake_ollama();
    let dir = tempfile::tempdir().unwrap();
    let r = project(dir.path(), "");
    let lexical = run(&["build", r.to_str().unwrap(), "--json", "-o", dir.path().join("lex.glb").to_str().unwrap()]);
    assert!(lexical.status.success(), "{}", stderr(&lexical));
    let lex: Value = serde_json::from_slice(&lexical.stdout).unwrap();
    std::fs::write(
        dir.path().join("proxybuild.toml"),
        format!("[llm]\nhost = \"http://127.0.0.1:{}\"\nembed_model = \"fake-embed\"\ncache = \"cache\"\n", fake.port),
    )
    .unwrap();
    let build = |out: &str| {
        let o = run(&["build", r.to_str().unwrap(), "--json", "-o", dir.path().join(out).to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        (serde_json::from_slice::<Value>(&o.stdout).unwrap(), stderr(&o))
    };
    let (dense, err) = build("dense.glb");
    assert!(!err.contains("llm-fallback"), "{err}");
    assert!(dense["timings_ms"]["embed"].as_f64().is_some());
    assert_eq!(fake.requests.load(Ordering::SeqCst), 1, "one batched embedding request");
    let scores =
        |v: &Value| -> Vec<f64> { v["slots"].as_array().unwrap().iter().filter_map(|s| s["score"].as_f64()).collect() };
    assert_ne!(scores(&dense), scores(&lex), "Φ_text comes from the dense vectors");
    assert!(
        std::fs::read_dir(dir.path().join("cache/embed")).unwrap().count() > 90,
        "every asset text and query is cached"
    );
    // Cached: no request, the same bytes.
    let (_, _) = build("dense2.glb");
    assert_eq!(fake.requests.load(Ordering::SeqCst), 1);
    assert!(
        std::fs::read(dir.path().join("dense.glb")).unwrap() == std::fs::read(dir.path().join("dense2.glb")).unwrap()
    );
    // A malformed answer (one vector short) for new texts: the lexical model, and a diagnostic.
    std::fs::remove_dir_all(dir.path().join("cache")).unwrap();
    fake.bad_embed.store(true, Ordering::SeqCst);
    let (fallback, err) = build("fallback.glb");
    assert!(err.contains("warning[llm-fallback]") && err.contains("Φ_text uses the lexical model"), "{err}");
    assert_eq!(scores(&fallback), scores(&lex));
}
