//! The live preview of `watch --serve`: an HTTP/1.1 server (hyper, on its own thread and tokio
//! runtime) that serves the three.js viewer embedded in the binary, each watched recipe's last
//! good GLB from memory, its diagnostics and what made a slot, and a server-sent event stream
//! that tells the page after every rebuild. It serves nothing from the filesystem: a path is one
//! of a fixed set of routes or 404, so no request can reach outside the recipes' outputs.
//!
//! The watch loop publishes each computed [`Outcome`] to the [`Hub`]; the server only reads it.

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex, MutexGuard};
use std::task::{Context, Poll};

use bytes::Bytes;
use http_body_util::{BodyExt, Full, combinators::BoxBody};
use hyper::body::{Body, Frame};
use hyper::{Method, Request, Response, StatusCode};
use serde::Serialize;

use crate::attrs::Attributes;
use crate::engine::parse_slot;
use crate::engine::{Loaded, Outcome, statements_for};
use crate::recipe::{Recipe, SlotKind};
use crate::shell::Shell;

/// The most slots whose outlines the state carries (a recipe with thousands of infeasible slots
/// still answers quickly; the page marks the first ones).
const MAX_MARKS: usize = 2000;

/// A slot's outline in the building frame (Z up, metres, the frame of the GLB's root node's
/// children): line segments, six coordinates each. A face gives its rings, an edge itself.
pub fn slot_outline(shell: &Shell, kind: SlotKind, id: usize) -> Option<Vec<f32>> {
    let mut out = Vec::new();
    let mut seg = |a: u32, b: u32| {
        for v in [a, b] {
            let p = shell.vertices.get(v as usize).copied().unwrap_or_default();
            out.extend([p.x as f32, p.y as f32, p.z as f32]);
        }
    };
    match kind {
        SlotKind::Edge => {
            let e = shell.edges.get(id)?;
            seg(e.v[0], e.v[1]);
        }
        SlotKind::Face => {
            for ring in &shell.faces.get(id)?.rings {
                for (k, &a) in ring.iter().enumerate() {
                    seg(a, ring[(k + 1) % ring.len()]);
                }
            }
        }
    }
    Some(out)
}

/// The viewer page and its bundle (`viewer/`: `npm run build` writes `dist/viewer.js`).
const INDEX_HTML: &str = include_str!("../../viewer/index.html");
const VIEWER_JS: &str = include_str!("../../viewer/dist/viewer.js");

/// A diagnostic as the page shows it.
#[derive(Debug, Clone, Serialize)]
struct DiagView {
    code: &'static str,
    severity: String,
    line: usize,
    col: usize,
    message: String,
    slots: Vec<String>,
}

/// One watched recipe, as last computed.
struct View {
    name: String,
    output: Option<String>,
    /// The last good GLB (a failed rebuild keeps it) and the version that made it.
    glb: Option<Bytes>,
    model_version: u64,
    built: bool,
    slots: usize,
    diagnostics: Vec<DiagView>,
    /// The outline of every slot the diagnostics name, so the page can mark a slot that has no
    /// component to tint (an infeasible edge; a slot the last good build does not have).
    marks: BTreeMap<String, Vec<f32>>,
    /// The text the model was built from (the recipe lines a slot's panel quotes).
    text: String,
    recipe: Recipe,
    loaded: Option<Arc<Loaded>>,
    attrs: Option<Arc<Attributes>>,
}

impl View {
    fn new(name: String) -> View {
        View {
            name,
            output: None,
            glb: None,
            model_version: 0,
            built: false,
            slots: 0,
            diagnostics: Vec::new(),
            marks: BTreeMap::new(),
            text: String::new(),
            recipe: Recipe::default(),
            loaded: None,
            attrs: None,
        }
    }
}

struct State {
    version: u64,
    views: Vec<View>,
    listeners: Vec<tokio::sync::mpsc::Sender<Bytes>>,
}

/// What the watch loop has computed, shared with the server.
pub struct Hub {
    state: Mutex<State>,
}

impl Hub {
    /// A hub for these recipes (by the names watch prints).
    pub fn new(recipes: &[String]) -> Arc<Hub> {
        Arc::new(Hub {
            state: Mutex::new(State {
                version: 0,
                views: recipes.iter().cloned().map(View::new).collect(),
                listeners: Vec::new(),
            }),
        })
    }

    /// Add a recipe (the language server's, as the editor asks); its index.
    pub fn add(&self, name: String) -> usize {
        let mut st = self.lock();
        st.views.push(View::new(name));
        st.views.len() - 1
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Publish recipe `index`'s new outcome and tell every open page.
    pub fn publish(&self, index: usize, o: &Outcome) {
        let mut st = self.lock();
        st.version += 1;
        let version = st.version;
        let Some(v) = st.views.get_mut(index) else { return };
        v.output = o.output.as_ref().map(|p| p.display().to_string());
        v.diagnostics = o
            .diagnostics
            .iter()
            .map(|d| DiagView {
                code: d.code,
                severity: format!("{:?}", d.severity).to_lowercase(),
                line: d.span.line,
                col: d.span.col,
                message: d.message.clone(),
                slots: d.slots.clone(),
            })
            .collect();
        v.built = o.glb.is_some();
        if let (Some(glb), Some(b)) = (&o.glb, &o.building) {
            // Shared with the outcome (reference-counted): nothing large is copied here.
            v.glb = Some(glb.clone());
            v.model_version = version;
            v.slots = b.slots.len();
            v.text.clone_from(&o.text);
            v.recipe = o.recipe.clone();
            v.loaded = o.loaded.clone();
            v.attrs = o.attrs.clone();
        }
        // Only on the shell of the model the page shows (a failed rebuild on another shell names
        // slots the page does not have).
        v.marks.clear();
        if let Some(loaded) = v.loaded.as_ref().filter(|l| o.loaded.as_ref().is_some_and(|n| Arc::ptr_eq(l, n))) {
            for name in v.diagnostics.iter().flat_map(|d| d.slots.iter()) {
                if v.marks.len() >= MAX_MARKS {
                    break;
                }
                if v.marks.contains_key(name) {
                    continue;
                }
                if let Some(line) = parse_slot(name).and_then(|(k, id)| slot_outline(&loaded.shell, k, id)) {
                    v.marks.insert(name.clone(), line);
                }
            }
        }
        let msg = Bytes::from(format!("data: {{\"version\":{version},\"recipe\":{index}}}\n\n"));
        st.listeners
            .retain(|tx| !matches!(tx.try_send(msg.clone()), Err(tokio::sync::mpsc::error::TrySendError::Closed(_))));
    }

    fn state_json(&self) -> serde_json::Value {
        let st = self.lock();
        serde_json::json!({
            "version": st.version,
            "recipes": st.views.iter().enumerate().map(|(i, v)| serde_json::json!({
                "index": i,
                "name": v.name,
                "output": v.output,
                "built": v.built,
                "model": v.glb.as_ref().map(|_| format!("model/{i}.glb?v={}", v.model_version)),
                "model_version": v.model_version,
                "slots": v.slots,
                "diagnostics": v.diagnostics,
                "marks": v.marks,
            })).collect::<Vec<_>>(),
        })
    }

    /// What made slot `kind id` of recipe `index`: its role, probability, asset and θ_i, the
    /// recipe lines that set it (its own statements, then its role's pins) and its diagnostics.
    fn slot_json(&self, index: usize, kind: SlotKind, id: usize) -> Option<serde_json::Value> {
        let st = self.lock();
        let v = st.views.get(index)?;
        let attrs = v.attrs.as_ref()?;
        let loaded = v.loaded.as_ref()?;
        let name = format!("{} {id}", kind.name());
        let Some(a) = attrs.slots.iter().find(|s| s.kind == kind && s.id == id) else {
            // A slot of the shell that no role took (an edge the network left `null`): where it is.
            let outline = slot_outline(&loaded.shell, kind, id)?;
            return Some(
                serde_json::json!({ "slot": name, "role": "null", "outline": outline, "lines": [], "params": [], "diagnostics": [] }),
            );
        };
        let (own, pins) = statements_for(&v.recipe, kind, id, &a.role, loaded);
        // The style line sets every slot's θ_r under the pins.
        let style =
            v.recipe.statements.iter().filter(|s| matches!(s.stmt, crate::recipe::Stmt::Style(_))).map(|s| s.span);
        let line = |s: &crate::span::Span, own: bool| {
            serde_json::json!({
                "line": s.line,
                "text": v.text.split('\n').nth(s.line.wrapping_sub(1)).map(|l| l.trim_end_matches('\r')).unwrap_or_default(),
                "own": own,
            })
        };
        Some(serde_json::json!({
            "slot": name,
            "role": a.role,
            "prob": a.prob,
            "overridden": a.overridden,
            "asset": a.asset,
            "theta_i": a.theta_i,
            // What a recipe may pin on it (θ_i also holds measurements, such as area_m2).
            "params": attrs.theta_r.get(&a.role).map(|r| r.procedural_params_theta_r.keys().collect::<Vec<_>>()).unwrap_or_default(),
            "lines": own
                .iter()
                .map(|s| line(s, true))
                .chain(pins.iter().chain(style.collect::<Vec<_>>().iter()).map(|s| line(s, false)))
                .collect::<Vec<_>>(),
            "diagnostics": v.diagnostics.iter().filter(|d| d.slots.contains(&name)).collect::<Vec<_>>(),
            "outline": slot_outline(&loaded.shell, kind, id),
        }))
    }

    fn model(&self, index: usize) -> Option<Bytes> {
        self.lock().views.get(index).and_then(|v| v.glb.clone())
    }

    fn subscribe(&self) -> tokio::sync::mpsc::Receiver<Bytes> {
        let mut st = self.lock();
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        let _ = tx.try_send(Bytes::from(format!("retry: 500\ndata: {{\"version\":{}}}\n\n", st.version)));
        st.listeners.push(tx);
        rx
    }
}

/// The event stream's body: each published message as a chunk, as it comes.
struct Events(tokio::sync::mpsc::Receiver<Bytes>);

impl Body for Events {
    type Data = Bytes;
    type Error = Infallible;
    fn poll_frame(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, Infallible>>> {
        self.0.poll_recv(cx).map(|m| m.map(|b| Ok(Frame::data(b))))
    }
}

type Reply = Response<BoxBody<Bytes, Infallible>>;

fn reply(status: StatusCode, kind: &str, body: impl Into<Bytes>) -> Reply {
    Response::builder()
        .status(status)
        .header("content-type", kind)
        .header("cache-control", "no-store")
        .header("x-content-type-options", "nosniff")
        .body(Full::new(body.into()).boxed())
        .unwrap_or_else(|_| Response::new(Full::new(Bytes::new()).boxed()))
}

fn not_found() -> Reply {
    reply(StatusCode::NOT_FOUND, "text/plain; charset=utf-8", "not found\n")
}

/// Whether a Host header names this machine's loopback (a page on another site cannot then
/// reach the server through a name it controls: DNS rebinding).
fn loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(rest) => rest.split(']').next().unwrap_or(""),
        None => host.rsplit_once(':').map_or(host, |(h, _)| h),
    };
    matches!(name, "localhost" | "127.0.0.1" | "::1") || name.starts_with("127.")
}

/// Answer one request. Routes: `/`, `/viewer.js`, `/api/state`, `/events`, `/model/N.glb`,
/// `/api/slot/N/face|edge/ID`; nothing else.
fn route(hub: &Hub, loopback: bool, req: &Request<hyper::body::Incoming>) -> Reply {
    if req.method() != Method::GET && req.method() != Method::HEAD {
        return reply(StatusCode::METHOD_NOT_ALLOWED, "text/plain; charset=utf-8", "GET only\n");
    }
    if loopback {
        let host = req.headers().get("host").and_then(|h| h.to_str().ok()).unwrap_or("");
        if !loopback_host(host) {
            return reply(StatusCode::FORBIDDEN, "text/plain; charset=utf-8", "not a loopback host\n");
        }
    }
    let path = req.uri().path();
    let parts: Vec<&str> = path.split('/').skip(1).collect();
    match parts.as_slice() {
        [""] | ["index.html"] => reply(StatusCode::OK, "text/html; charset=utf-8", INDEX_HTML),
        ["viewer.js"] => reply(StatusCode::OK, "text/javascript; charset=utf-8", VIEWER_JS),
        ["api", "state"] => reply(StatusCode::OK, "application/json", hub.state_json().to_string()),
        ["events"] => Response::builder()
            .header("content-type", "text/event-stream")
            .header("cache-control", "no-store")
            .body(Events(hub.subscribe()).boxed())
            .unwrap_or_else(|_| not_found()),
        ["model", file] => {
            let Some(i) = file.strip_suffix(".glb").and_then(|n| n.parse::<usize>().ok()) else { return not_found() };
            match hub.model(i) {
                Some(b) => reply(StatusCode::OK, "model/gltf-binary", b),
                None => not_found(),
            }
        }
        ["api", "slot", i, kind, id] => {
            let kind = match *kind {
                "face" => SlotKind::Face,
                "edge" => SlotKind::Edge,
                _ => return not_found(),
            };
            let (Ok(i), Ok(id)) = (i.parse::<usize>(), id.parse::<usize>()) else { return not_found() };
            match hub.slot_json(i, kind, id) {
                Some(j) => reply(StatusCode::OK, "application/json", j.to_string()),
                None => not_found(),
            }
        }
        _ => not_found(),
    }
}

/// The running server.
pub struct Server {
    pub addr: SocketAddr,
}

/// Bind `addr` (port 0: any free port) and serve `hub` on a thread of its own until the process
/// ends. Binding errors come back at once.
pub fn serve(addr: &str, hub: Arc<Hub>) -> std::io::Result<Server> {
    let listener = std::net::TcpListener::bind(addr)?;
    listener.set_nonblocking(true)?;
    let bound = listener.local_addr()?;
    let loopback = bound.ip().is_loopback();
    let rt = tokio::runtime::Builder::new_current_thread().enable_io().build()?;
    std::thread::Builder::new().name("preview".into()).spawn(move || {
        rt.block_on(async move {
            let Ok(listener) = tokio::net::TcpListener::from_std(listener) else { return };
            loop {
                let Ok((stream, _)) = listener.accept().await else { continue };
                let hub = hub.clone();
                tokio::spawn(async move {
                    let service = hyper::service::service_fn(move |req| {
                        let r = route(&hub, loopback, &req);
                        async move { Ok::<_, Infallible>(r) }
                    });
                    let io = hyper_util::rt::TokioIo::new(stream);
                    if let Err(e) = hyper::server::conn::http1::Builder::new().serve_connection(io, service).await {
                        tracing::debug!("preview connection: {e}");
                    }
                });
            }
        })
    })?;
    Ok(Server { addr: bound })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_loopback_names_pass_the_host_check() {
        for h in ["127.0.0.1:8765", "localhost:1", "[::1]:80", "localhost", "127.0.0.2:9"] {
            assert!(loopback_host(h), "{h}");
        }
        for h in ["evil.example:8765", "", "192.168.1.2:8765", "[fe80::1]:80", "localhost.evil.example"] {
            assert!(!loopback_host(h), "{h}");
        }
    }
}
