//! The opt-in LLM attribute source (paper §3.3, appendix B): per role present among the active
//! slots, the paper's system prompt with the style text and a representative slot's measured
//! geometry, sent to a local Ollama (ollama-rs, plain HTTP) asking for JSON in the schema. Every
//! answer is validated field by field against `rules/params.toml`: a field that is missing, of
//! the wrong type or unknown falls back to the rules' value, a number out of range is clamped,
//! and each such repair is a note that becomes an `llm-fallback` diagnostic. Answers are cached
//! on disk keyed by model and prompt, so rebuilds are deterministic and offline after the first.
//!
//! Off unless a `proxybuild.toml` with an `[llm]` table is found (the recipe's folder, then its
//! parents up to the workspace root). Its host must be loopback; another host can only come from
//! the user's own settings (`--llm-host`, the editor setting `proxybuild.llmHost`), never from a
//! file in the repository.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;
use serde_json::{Value as Json, json};

use super::RoleAttributes;
#[cfg(test)]
use super::SemanticAttributes;
use crate::num::Clamp;
use crate::params::{ParamKind, ParamTable, ParamValue, ValueError};

/// The `[llm]` table of `proxybuild.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LlmConfig {
    /// `http://127.0.0.1:11434` by default.
    #[serde(default = "default_host")]
    pub host: String,
    /// The model that answers the attribute prompts (none: the rules give the attributes).
    #[serde(default)]
    pub model: Option<String>,
    /// The embedding model for Φ_text (none: the lexical model).
    #[serde(default)]
    pub embed_model: Option<String>,
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// The answer cache, relative to the config file (default `.proxybuild/llm-cache`).
    #[serde(default)]
    pub cache: Option<PathBuf>,
}

fn default_host() -> String {
    "http://127.0.0.1:11434".into()
}
fn default_timeout() -> f64 {
    60.0
}

#[derive(Deserialize)]
struct ConfigFile {
    llm: Option<LlmConfig>,
}

/// The configuration that applies to a recipe in `dir`: the nearest `proxybuild.toml` from `dir`
/// up to `root`, with its cache folder made absolute. `Ok(None)`: no file, or no `[llm]` table.
pub fn find_config(dir: &Path, root: &Path) -> Result<Option<(PathBuf, LlmConfig)>, String> {
    let root = crate::io::normalize(root);
    let mut d = crate::io::normalize(dir);
    loop {
        let f = d.join("proxybuild.toml");
        if f.is_file() {
            let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
            let file: ConfigFile = toml::from_str(&text).map_err(|e| format!("{}: {}", f.display(), e.message()))?;
            let Some(mut c) = file.llm else { return Ok(None) };
            let cache = c.cache.take().unwrap_or_else(|| PathBuf::from(".proxybuild/llm-cache"));
            c.cache = Some(d.join(cache));
            if !(c.timeout_s > 0.0 && c.timeout_s <= 3600.0) {
                return Err(format!("{}: llm.timeout_s must be in (0, 3600]", f.display()));
            }
            return Ok(Some((f, c)));
        }
        if d == root || !d.pop() || !d.starts_with(&root) {
            return Ok(None);
        }
    }
}

/// Whether a URL's host is this machine (`localhost`, 127.0.0.0/8, `::1`).
pub fn is_loopback(url: &str) -> bool {
    let rest = url.split_once("://").map_or(url, |x| x.1);
    let host = rest.split(['/', '?']).next().unwrap_or("");
    let host = if let Some(h) = host.strip_prefix('[') {
        h.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |x| x.0)
    };
    host == "localhost" || host == "::1" || host.parse::<std::net::Ipv4Addr>().is_ok_and(|ip| ip.is_loopback())
}

/// The measured geometry of the slot a role's prompt describes.
#[derive(Debug, Clone, PartialEq)]
pub struct SlotContext {
    /// `face_042`, `edge_017`.
    pub slot_id: String,
    pub center: [f64; 3],
    pub normal: [f64; 3],
    pub width_u: f64,
    pub height_v: f64,
}

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The supported keys of a role, as the prompt lists them.
fn keys_doc(role: &str, params: &ParamTable) -> String {
    let Some(ps) = params.roles.get(role) else { return "none".into() };
    ps.iter()
        .map(|(k, p)| {
            let t = match &p.kind {
                ParamKind::Enum(v) => v.join("/"),
                ParamKind::Number { min, max } => format!("float, {min}-{max}"),
                ParamKind::Int { min, max } => format!("int, {min}-{max}"),
                ParamKind::IntList { len, min, max } => format!("list of {len} ints, {min}-{max}"),
                ParamKind::Bool => "true/false".into(),
                ParamKind::Colour => "\"#rrggbb\" or \"none\"".into(),
            };
            format!("\"{k}\" ({t})")
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The paper's system prompt (appendix B, table "System prompt for inferring role-shared
/// parameters"), with the role's supported keys from the parameter table, and the user prompt.
pub fn prompt(style: &str, role: &str, ctx: &SlotContext, params: &ParamTable) -> (String, String) {
    let system = format!(
        "You are an expert architectural computational designer. Your task is to process a semantic-free building shell slot. \
You will use the User's Global Text Prompt and the provided measured Geometry Context to infer precise Semantic Attributes and Procedural Parameters.\n\n\
[ASSET LIBRARY CAPABILITIES & OUTPUT RULES]\n\
Analyze the input and output a strict JSON object. You must retain the \"slot_id\", \"role_label_r\", and \"geometry_context\". \
Generate the following two core structures based on our Asset Library limits:\n\
1. \"semantic_attributes\": \"family\": infer the specific architectural component family (e.g. \"timber_mullioned_casement\"); \
\"materials\": list 1-3 physical materials; \"style_tags\": list 2-3 visual keywords for asset retrieval.\n\
2. \"procedural_params_theta_r\": MUST be tailored to the Geometry Context metrics. All values MUST be in meters. \
For role \"{role}\" the supported keys are: {}.\n\n\
Output ONLY valid JSON matching the exact schema required. Do not include markdown formatting.",
        keys_doc(role, params)
    );
    let user = format!(
        "[INPUT CONTEXT]\n- Global Text Prompt: \"{style}\"\n- Slot ID: \"{}\"\n- Predicted Role: \"{role}\"\n- Geometry Context (real-world metrics of the target slot):\n  - polygon_center: [{}, {}, {}]\n  - normal_vector: [{}, {}, {}]\n  - bounding_box_2d: width_u={}, height_v={} (in meters)",
        ctx.slot_id,
        r3(ctx.center[0]),
        r3(ctx.center[1]),
        r3(ctx.center[2]),
        r3(ctx.normal[0]),
        r3(ctx.normal[1]),
        r3(ctx.normal[2]),
        r3(ctx.width_u),
        r3(ctx.height_v)
    );
    (system, user)
}

/// The JSON schema of the answer for a role (Ollama structured outputs).
pub fn schema(role: &str, params: &ParamTable) -> Json {
    let mut props = serde_json::Map::new();
    for (k, p) in params.roles.get(role).into_iter().flatten() {
        let s = match &p.kind {
            ParamKind::Enum(v) => json!({"type": "string", "enum": v}),
            ParamKind::Number { min, max } => json!({"type": "number", "minimum": min, "maximum": max}),
            ParamKind::Int { min, max } => json!({"type": "integer", "minimum": min, "maximum": max}),
            ParamKind::IntList { len, min, max } => {
                json!({"type": "array", "items": {"type": "integer", "minimum": min, "maximum": max}, "minItems": len, "maxItems": len})
            }
            ParamKind::Bool => json!({"type": "boolean"}),
            ParamKind::Colour => json!({"type": "string", "pattern": "^(#[0-9a-fA-F]{6}|none)$"}),
        };
        props.insert(k.clone(), s);
    }
    let keys: Vec<&String> = props.keys().collect();
    json!({
        "type": "object",
        "properties": {
            "slot_id": {"type": "string"},
            "role_label_r": {"type": "string"},
            "semantic_attributes": {
                "type": "object",
                "properties": {
                    "family": {"type": "string"},
                    "materials": {"type": "array", "items": {"type": "string"}, "minItems": 1, "maxItems": 3},
                    "style_tags": {"type": "array", "items": {"type": "string"}, "minItems": 1, "maxItems": 3}
                },
                "required": ["family", "materials", "style_tags"]
            },
            "procedural_params_theta_r": {"type": "object", "properties": props, "required": keys}
        },
        "required": ["semantic_attributes", "procedural_params_theta_r"]
    })
}

/// How answers are obtained: Ollama, or (in tests) anything else.
pub trait Generate {
    /// The raw text of the model's answer.
    fn generate(&self, model: &str, system: &str, prompt: &str, schema: &Json) -> Result<String, String>;
}

/// Ollama over plain HTTP (ollama-rs without TLS), with a timeout.
pub struct Ollama {
    client: ollama_rs::Ollama,
    timeout: Duration,
}

impl Ollama {
    pub fn new(host: &str, timeout_s: f64) -> Result<Ollama, String> {
        let client = ollama_rs::Ollama::try_new(host).map_err(|e| format!("llm host '{host}': {e}"))?;
        Ok(Ollama { client, timeout: Duration::from_secs_f64(timeout_s) })
    }
}

impl Generate for Ollama {
    fn generate(&self, model: &str, system: &str, prompt: &str, schema: &Json) -> Result<String, String> {
        use ollama_rs::generation::completion::request::GenerationRequest;
        use ollama_rs::generation::parameters::{FormatType, JsonStructure};
        let schema = schemars::Schema::try_from(schema.clone()).map_err(|e| format!("schema: {e}"))?;
        let req = GenerationRequest::new(model.to_string(), prompt)
            .system(system)
            .format(FormatType::StructuredJson(Box::new(JsonStructure::new_for_schema(schema))));
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
        let answer = rt.block_on(async { tokio::time::timeout(self.timeout, self.client.generate(req)).await });
        match answer {
            Err(_) => Err(format!("no answer within {:.0} s", self.timeout.as_secs_f64())),
            Ok(Err(e)) => Err(e.to_string()),
            Ok(Ok(r)) => Ok(r.response),
        }
    }
}

/// How text embeddings are obtained: Ollama's `/api/embed`, or (in tests) anything else.
pub trait Embed {
    /// One vector per input, in order.
    fn embed(&self, model: &str, inputs: &[String]) -> Result<Vec<Vec<f64>>, String>;
}

impl Embed for Ollama {
    fn embed(&self, model: &str, inputs: &[String]) -> Result<Vec<Vec<f64>>, String> {
        use ollama_rs::generation::embeddings::request::{EmbeddingsInput, GenerateEmbeddingsRequest};
        let req = GenerateEmbeddingsRequest::new(model.to_string(), EmbeddingsInput::Multiple(inputs.to_vec()));
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
        match rt.block_on(async { tokio::time::timeout(self.timeout, self.client.generate_embeddings(req)).await }) {
            Err(_) => Err(format!("no answer within {:.0} s", self.timeout.as_secs_f64())),
            Ok(Err(e)) => Err(e.to_string()),
            Ok(Ok(r)) => Ok(r.embeddings.into_iter().map(|v| v.into_iter().map(f64::from).collect()).collect()),
        }
    }
}

/// The dense table for Φ_text: every asset text and every query text embedded (from the cache,
/// the rest in one request), unit length. An error when the model does not answer, or answers
/// with the wrong count, empty, mixed-length or non-finite vectors.
pub fn dense_table(
    client: &dyn Embed,
    cfg: &LlmConfig,
    asset_texts: &[String],
    queries: &[String],
) -> Result<crate::library::text::Dense, String> {
    use crate::library::text::{Dense, unit};
    let model = cfg.embed_model.as_deref().ok_or("no embed_model")?;
    let cache = cfg.cache.clone().map(|dir| Cache { dir: dir.join("embed") });
    let mut all: Vec<String> = asset_texts.iter().chain(queries).cloned().collect();
    all.sort();
    all.dedup();
    let mut vecs: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut missing = Vec::new();
    for t in all {
        match cache
            .as_ref()
            .and_then(|c| c.get(model, "embed", &t))
            .and_then(|a| serde_json::from_str::<Vec<f64>>(&a).ok())
        {
            Some(v) => {
                vecs.insert(t, v);
            }
            None => missing.push(t),
        }
    }
    if !missing.is_empty() {
        let got = client.embed(model, &missing)?;
        if got.len() != missing.len() {
            return Err(format!("{} vectors for {} texts", got.len(), missing.len()));
        }
        for (t, v) in missing.into_iter().zip(got) {
            if let Some(c) = &cache {
                let _ = c.put(model, "embed", &t, &serde_json::to_string(&v).unwrap_or_default());
            }
            vecs.insert(t, v);
        }
    }
    let dim = vecs.values().next().map_or(0, Vec::len);
    if dim == 0 || vecs.values().any(|v| v.len() != dim || v.iter().any(|x| !x.is_finite())) {
        return Err(format!("the vectors are empty, of different lengths or not finite (dimension {dim})"));
    }
    let assets = asset_texts.iter().map(|t| unit(&vecs[t])).collect();
    let texts = queries.iter().map(|t| (t.clone(), unit(&vecs[t]))).collect();
    Ok(Dense { model: model.to_string(), assets, texts })
}

/// The answer cache: one JSON file per (model, system prompt, prompt), named by their hash and
/// holding them in full (a hash collision is detected, not trusted).
pub struct Cache {
    pub dir: PathBuf,
}

#[derive(serde::Serialize, Deserialize)]
struct Entry {
    model: String,
    system: String,
    prompt: String,
    answer: String,
}

impl Cache {
    fn path(&self, model: &str, system: &str, prompt: &str) -> PathBuf {
        use std::hash::{Hash, Hasher};
        #[allow(deprecated)]
        let mut h = std::hash::SipHasher::new();
        (model, system, prompt).hash(&mut h);
        self.dir.join(format!("{:016x}.json", h.finish()))
    }

    pub fn get(&self, model: &str, system: &str, prompt: &str) -> Option<String> {
        let text = std::fs::read_to_string(self.path(model, system, prompt)).ok()?;
        let e: Entry = serde_json::from_str(&text).ok()?;
        (e.model == model && e.system == system && e.prompt == prompt).then_some(e.answer)
    }

    pub fn put(&self, model: &str, system: &str, prompt: &str, answer: &str) -> std::io::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let e = Entry { model: model.into(), system: system.into(), prompt: prompt.into(), answer: answer.into() };
        crate::io::write_atomic(
            &self.path(model, system, prompt),
            (serde_json::to_string_pretty(&e).unwrap_or_default() + "\n").as_bytes(),
        )
    }
}

/// The JSON object in an answer, even with prose or a code fence around it.
fn extract_json(answer: &str) -> Option<Json> {
    if let Ok(v) = serde_json::from_str::<Json>(answer.trim()) {
        return v.is_object().then_some(v);
    }
    let (start, end) = (answer.find('{')?, answer.rfind('}')?);
    serde_json::from_str::<Json>(answer.get(start..=end)?).ok().filter(Json::is_object)
}

fn json_to_value(v: &Json) -> Option<crate::recipe::Value> {
    use crate::recipe::{Span, Spanned, Value};
    Some(match v {
        Json::Bool(b) => Value::Bool(*b),
        Json::Number(n) => Value::Number(n.as_f64()?),
        Json::String(s) => Value::Ident(s.clone()),
        Json::Array(a) => Value::List(
            a.iter()
                .map(|x| json_to_value(x).map(|node| Spanned { node, span: Span::default() }))
                .collect::<Option<Vec<_>>>()?,
        ),
        _ => return None,
    })
}

/// Clamps a value of the right kind into its range.
fn clamp(kind: &ParamKind, v: &Json) -> Option<ParamValue> {
    match (kind, v) {
        (ParamKind::Number { min, max }, Json::Number(n)) => Some(ParamValue::Number(n.as_f64()?.clamped(*min, *max))),
        (ParamKind::Int { min, max }, Json::Number(n)) => {
            Some(ParamValue::Int((n.as_f64()?.round() as i64).clamped(*min, *max)))
        }
        (ParamKind::IntList { len, min, max }, Json::Array(a)) if a.len() == *len => a
            .iter()
            .map(|x| x.as_f64().map(|f| (f.round() as i64).clamped(*min, *max)))
            .collect::<Option<Vec<_>>>()
            .map(ParamValue::IntList),
        _ => None,
    }
}

/// The role's attributes from an answer, field by field, the rules' value where the answer's
/// is unusable; and a note for every repair.
pub fn validate(
    answer: &str,
    role: &str,
    rules: &RoleAttributes,
    params: &ParamTable,
) -> (RoleAttributes, Vec<String>) {
    let mut out = rules.clone();
    let mut notes = Vec::new();
    let Some(v) = extract_json(answer) else {
        let shown: String = answer.chars().take(60).collect();
        notes.push(format!("{role}: the answer holds no JSON object ({:?}); the rules' attributes are used", shown));
        return (out, notes);
    };
    if serde_json::from_str::<Json>(answer.trim()).is_err() {
        notes.push(format!("{role}: text around the JSON was ignored"));
    }
    let sem = v.get("semantic_attributes");
    let strings = |x: Option<&Json>| -> Option<Vec<String>> {
        x?.as_array()?
            .iter()
            .map(|s| s.as_str().map(str::to_string))
            .collect::<Option<Vec<_>>>()
            .filter(|l| !l.is_empty())
    };
    match sem.and_then(|s| s.get("family")).and_then(Json::as_str).filter(|s| !s.trim().is_empty()) {
        Some(f) => out.semantic_attributes.family = f.to_string(),
        None => notes.push(format!(
            "{role}: semantic_attributes.family missing or not a string; the rules' \"{}\" is used",
            rules.semantic_attributes.family
        )),
    }
    for (key, field) in
        [("materials", &mut out.semantic_attributes.materials), ("style_tags", &mut out.semantic_attributes.style_tags)]
    {
        match strings(sem.and_then(|s| s.get(key))) {
            Some(mut l) => {
                if l.len() > 3 {
                    notes.push(format!(
                        "{role}: semantic_attributes.{key} has {} entries; the first 3 are kept",
                        l.len()
                    ));
                    l.truncate(3);
                }
                *field = l;
            }
            None => notes.push(format!(
                "{role}: semantic_attributes.{key} missing or not a list of strings; the rules' are used"
            )),
        }
    }
    let theta = v.get("procedural_params_theta_r").and_then(Json::as_object);
    let table = params.roles.get(role).cloned().unwrap_or_default();
    for (k, p) in &table {
        let Some(x) = theta.and_then(|t| t.get(k)) else {
            notes.push(format!("{role}.{k}: missing; the rules' value is used"));
            continue;
        };
        match json_to_value(x).map(|val| p.check(&val)) {
            Some(Ok(pv)) => {
                out.procedural_params_theta_r.insert(k.clone(), pv);
            }
            Some(Err(ValueError::OutOfRange(m))) => match clamp(&p.kind, x) {
                Some(c) => {
                    notes.push(format!("{role}.{k}: {m}; clamped"));
                    out.procedural_params_theta_r.insert(k.clone(), c);
                }
                None => notes.push(format!("{role}.{k}: {m}; the rules' value is used")),
            },
            Some(Err(ValueError::Bad(m))) => notes.push(format!("{role}.{k}: {m}; the rules' value is used")),
            None => notes.push(format!("{role}.{k}: {x} is not a plain value; the rules' value is used")),
        }
    }
    for k in theta.into_iter().flat_map(|t| t.keys()).filter(|k| !table.contains_key(*k)) {
        notes.push(format!("{role}.{k}: not a parameter of {role}; ignored"));
    }
    out.style = format!("llm ({})", rules.style);
    out.evidence.push("attributes from the LLM answer".into());
    (out, notes)
}

/// θ_r for every role in `roles` (each with the context of its representative slot) from the
/// model, over the rules' θ_r: cached answers first, then the model. Roles the model cannot
/// answer keep the rules' attributes. Returns the notes for `llm-fallback` diagnostics.
pub fn attributes(
    model_client: &dyn Generate,
    cfg: &LlmConfig,
    style: &str,
    roles: &[(String, SlotContext)],
    rules: &BTreeMap<String, RoleAttributes>,
    params: &ParamTable,
) -> (BTreeMap<String, RoleAttributes>, Vec<String>) {
    let mut out = rules.clone();
    let mut notes = Vec::new();
    let cache = cfg.cache.clone().map(|dir| Cache { dir });
    let Some(model) = cfg.model.as_deref() else { return (out, notes) };
    for (role, ctx) in roles {
        let Some(base) = rules.get(role) else { continue };
        let (system, user) = prompt(style, role, ctx, params);
        let cached = cache.as_ref().and_then(|c| c.get(model, &system, &user));
        let answer = match cached {
            Some(a) => a,
            None => match model_client.generate(model, &system, &user, &schema(role, params)) {
                Ok(a) => {
                    if let Some(c) = &cache
                        && let Err(e) = c.put(model, &system, &user, &a)
                    {
                        notes.push(format!("the answer cache {} cannot be written: {e}", c.dir.display()));
                    }
                    a
                }
                Err(e) => {
                    notes.push(format!(
                        "{role}: the model '{model}' at {} did not answer ({e}); the rules' attributes are used",
                        cfg.host
                    ));
                    continue;
                }
            },
        };
        let (ra, n) = validate(&answer, role, base, params);
        notes.extend(n);
        out.insert(role.clone(), RoleAttributes { active: base.active, ..ra });
    }
    (out, notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules_window() -> RoleAttributes {
        let params = ParamTable::shipped();
        RoleAttributes {
            role: "window".into(),
            style: "medieval".into(),
            semantic_attributes: SemanticAttributes {
                family: "casement".into(),
                materials: vec!["oak".into()],
                style_tags: vec!["medieval".into()],
            },
            procedural_params_theta_r: params.defaults("window"),
            active: true,
            evidence: vec![],
            style_colours: Default::default(),
        }
    }

    #[test]
    fn a_good_answer_is_taken_whole() {
        let p = ParamTable::shipped();
        let a = r##"{"slot_id":"face_042","role_label_r":"window","semantic_attributes":{"family":"timber_mullioned_casement","materials":["aged wood","glass"],"style_tags":["medieval","timbered"]},"procedural_params_theta_r":{"head_profile":"arched","recess_depth_m":0.15,"frame_thickness_m":0.08,"mullion_grid":[2,3],"shutters":false,"colour":"dark green","shutter_colour":"#2F5D8A"}}"##;
        let (ra, notes) = validate(a, "window", &rules_window(), &p);
        assert_eq!(notes, Vec::<String>::new());
        // Colours as the rules give them: a name or hex, stored as #rrggbb.
        assert_eq!(ra.procedural_params_theta_r["colour"], ParamValue::Text("#23402a".into()));
        assert_eq!(ra.procedural_params_theta_r["shutter_colour"], ParamValue::Text("#2f5d8a".into()));
        assert_eq!(ra.semantic_attributes.family, "timber_mullioned_casement");
        assert_eq!(ra.procedural_params_theta_r["head_profile"], ParamValue::Text("arched".into()));
        assert_eq!(ra.procedural_params_theta_r["mullion_grid"], ParamValue::IntList(vec![2, 3]));
    }

    #[test]
    fn bad_fields_fall_back_or_are_clamped_and_say_so() {
        let p = ParamTable::shipped();
        let r = rules_window();
        let a = "Sure! Here is the JSON:\n```json\n{\"semantic_attributes\":{\"family\":7,\"materials\":[\"oak\",\"glass\",\"lead\",\"iron\"]},\"procedural_params_theta_r\":{\"head_profile\":\"gothic\",\"recess_depth_m\":2.5,\"mullion_grid\":\"2x3\",\"glow\":\"red\",\"colour\":\"blurple\"}}\n```";
        let (ra, notes) = validate(a, "window", &r, &p);
        let all = notes.join("\n");
        for want in [
            "text around the JSON",
            "family missing",
            "first 3 are kept",
            "style_tags missing",
            "head_profile: 'gothic'",
            "recess_depth_m: 2.5 is outside",
            "clamped",
            "mullion_grid",
            "frame_thickness_m: missing",
            "glow: not a parameter",
            "'blurple' is not a colour",
        ] {
            assert!(all.contains(want), "no note with {want:?}:\n{all}");
        }
        assert_eq!(ra.semantic_attributes.family, r.semantic_attributes.family);
        assert_eq!(ra.semantic_attributes.materials.len(), 3);
        assert_eq!(ra.procedural_params_theta_r["recess_depth_m"], ParamValue::Number(0.4));
        assert_eq!(ra.procedural_params_theta_r["head_profile"], r.procedural_params_theta_r["head_profile"]);
        // A refusal: no JSON at all.
        let (ra, notes) = validate("I cannot help with that.", "window", &r, &p);
        assert_eq!(ra, r);
        assert!(notes[0].contains("no JSON object"));
    }

    #[test]
    fn loopback_hosts() {
        for h in ["http://127.0.0.1:11434", "http://localhost:11434/", "http://[::1]:11434", "127.0.0.2:80"] {
            assert!(is_loopback(h), "{h}");
        }
        for h in ["http://10.0.0.5:11434", "http://ollama.example.com", "http://localhost.evil.com:1", "http://[::2]:1"]
        {
            assert!(!is_loopback(h), "{h}");
        }
    }

    #[test]
    fn the_prompt_carries_style_geometry_and_keys() {
        let p = ParamTable::shipped();
        let ctx = SlotContext {
            slot_id: "face_042".into(),
            center: [12.4, 4.5, 3.2],
            normal: [1.0, 0.0, 0.0],
            width_u: 1.25,
            height_v: 1.8,
        };
        let (sys, user) = prompt("a medieval house", "window", &ctx, &p);
        assert!(
            sys.contains("expert architectural computational designer")
                && sys.contains("\"recess_depth_m\" (float, 0.05-0.4)"),
            "{sys}"
        );
        assert!(
            user.contains("\"a medieval house\"")
                && user.contains("width_u=1.25, height_v=1.8")
                && user.contains("face_042"),
            "{user}"
        );
        let s = schema("window", &p);
        assert_eq!(
            s["properties"]["procedural_params_theta_r"]["properties"]["head_profile"]["enum"],
            json!(["flat", "arched", "pointed"])
        );
    }
}
