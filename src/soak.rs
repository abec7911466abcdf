//! The soak of the whole build path (issue 40): shell → graph → proxy → attributes →
//! instantiation → GLB and CityJSON, on cases drawn from a seed. A case is a generated building
//! (`dataset::generator`), read through a reader or handed over raw, deformed by
//! [`crate::dataset::perturb`], with a recipe of any shipped style, random modifiers and words, pins
//! inside and outside their ranges, role overrides on random slots, facade sizes and a level of
//! detail. [`run`] builds it through the engine — as `build`, `watch`, `lsp` and `batch` do — and
//! checks what came out: a panic, a cancellation past the time limit, or a GLB or CityJSON that
//! does not parse or holds a coordinate that is not finite is a finding. `proxybuild bench --fuzz
//! N` runs N cases; each finding is replayed by its seed and index.

use std::path::Path;
use std::time::Instant;

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::attrs::rules::RuleBook;
use crate::dataset::perturb::{self, Perturbation};
use crate::engine::Engine;
use crate::fault::Fault;
use crate::params::{ParamKind, ParamTable};
use crate::shell::{self, LoadOptions, RawShell};

/// How many buildings the generator's cases come from (any index works; these cover every kind).
const BUILDINGS: usize = 5_000;

/// One drawn case.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    pub seed: u64,
    pub index: u64,
    /// The generator's building (seed 1).
    pub building: usize,
    /// Read through its file's reader (OBJ, or CityJSON where faces have holes) rather than handed
    /// over as a raw shell.
    pub via_reader: bool,
    pub perturbations: Vec<Perturbation>,
    /// The seed of the perturbations' own random choices.
    pub perturb_seed: u64,
    /// The recipe (its `shell` names a file that does not exist: the shell is handed over).
    pub recipe: String,
}

/// The object id every case's shell has.
pub const OBJECT: &str = "case";

impl Case {
    /// Case `index` of the soak seeded `seed`, its words and values from `book` and `params`.
    pub fn draw(seed: u64, index: u64, book: &RuleBook, params: &ParamTable) -> Case {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        Case::draw_with(seed, index, &mut rng, book, params)
    }

    /// A case whose every choice comes from `rng` (the fuzz target's reads the fuzzer's bytes,
    /// so coverage guides the choices).
    pub fn draw_with(seed: u64, index: u64, rng: &mut impl Rng, book: &RuleBook, params: &ParamTable) -> Case {
        let building = rng.random_range(0..BUILDINGS);
        let via_reader = rng.random_bool(0.3);
        let mut perturbations = Vec::new();
        for _ in 0..rng.random_range(0..4) {
            perturbations.push(draw_perturbation(rng));
        }
        let perturb_seed = rng.random();
        let recipe = draw_recipe(rng, book, params);
        Case { seed, index, building, via_reader, perturbations, perturb_seed, recipe }
    }

    /// The case's raw shell: the generated building, read back or raw, deformed.
    pub fn raw_shell(&self) -> Result<RawShell, String> {
        let (labelled, _) = crate::dataset::generator::generate(1, self.building);
        let mut raw = if self.via_reader {
            let opts = LoadOptions { up: shell::UpAxis::Z, ..Default::default() };
            let (name, text) = match labelled.has_holes() {
                true => ("case.city.json", labelled.cityjson_text().0),
                false => ("case.obj", labelled.obj_text()),
            };
            let raws = shell::parse_bytes(Path::new(name), text.as_bytes(), &opts).map_err(|e| e.to_string())?;
            raws.into_iter().next().ok_or("no shell in the file")?
        } else {
            perturb::raw_of(&labelled)
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.perturb_seed);
        for p in &self.perturbations {
            perturb::apply(&mut raw, p, &mut rng);
        }
        raw.object = Some(OBJECT.into());
        Ok(raw)
    }
}

fn draw_perturbation<R: Rng>(rng: &mut R) -> Perturbation {
    let log_uniform = |rng: &mut R, lo: f64, hi: f64| (rng.random_range(lo.ln()..hi.ln())).exp();
    match rng.random_range(0..13) {
        0 => Perturbation::Fan,
        1 => Perturbation::Earcut,
        2 => Perturbation::BackToBack,
        3 => Perturbation::Scale { factor: log_uniform(rng, 0.01, 100.0) },
        // A 1 m shed, a 300 m block.
        4 => {
            let s = if rng.random_bool(0.5) { log_uniform(rng, 0.05, 0.3) } else { log_uniform(rng, 3.0, 15.0) };
            Perturbation::Stretch { x: s, y: if rng.random_bool(0.5) { s } else { 1.0 }, z: 1.0 }
        }
        // 0.3 m or 8 m storeys.
        5 => Perturbation::Stretch { x: 1.0, y: 1.0, z: *[0.1, 0.3, 2.0, 2.7].choose(rng).unwrap_or(&1.0) },
        // Walls a few centimetres apart.
        6 => Perturbation::Stretch { x: 1.0, y: log_uniform(rng, 0.002, 0.05), z: 1.0 },
        7 => Perturbation::DropFaces { share: rng.random_range(0.02..0.5) },
        8 => Perturbation::Slivers { count: rng.random_range(1..20), width: log_uniform(rng, 1e-6, 0.01) },
        9 => {
            Perturbation::DuplicateVertices { share: rng.random_range(0.01..0.5), offset: log_uniform(rng, 1e-9, 1e-3) }
        }
        10 => Perturbation::RepeatedVertices { share: rng.random_range(0.01..0.5) },
        11 => Perturbation::CollapsedFaces { count: rng.random_range(1..10) },
        _ => Perturbation::Jitter { amount: log_uniform(rng, 1e-5, 0.2) },
    }
}

/// A recipe a user could write: style words, pins and overrides, sizes and a level of detail.
fn draw_recipe<R: Rng>(rng: &mut R, book: &RuleBook, params: &ParamTable) -> String {
    let mut r = format!("shell \"case.obj\"\nobject \"{OBJECT}\"\n");
    let mut words = Vec::new();
    if let Some(style) = book.styles.choose(rng)
        && let Some(p) = style.phrases.choose(rng)
    {
        words.push(p.clone());
    }
    for _ in 0..rng.random_range(0..4) {
        if let Some(p) = book.modifiers.choose(rng).and_then(|m| m.phrases.choose(rng)) {
            words.push(if rng.random_bool(0.15) { format!("no {p}") } else { p.clone() });
        }
    }
    if rng.random_bool(0.2) {
        words.push(
            ["glass", "dark", "ornate", "tiny", "huge", "three-storey", "zigzag"]
                .choose(rng)
                .unwrap_or(&"")
                .to_string(),
        );
    }
    words.shuffle(rng);
    r += &format!("style \"{}\"\n", words.join(" with ").replace('"', ""));
    r += &format!("detail {}\n", ["low", "medium", "high"].choose(rng).unwrap_or(&"medium"));
    r += &format!("seed {}\n", rng.random_range(0..1000));
    match rng.random_range(0..10) {
        0 => r += "partition off\n",
        // At the ends of their ranges (2–10 m, 1–20 m), and now and then outside (refused).
        1..=3 => {
            let s = *[2.0, 2.0, 2.6, 4.5, 8.0, 10.0, 10.0, 0.3].choose(rng).unwrap_or(&3.0);
            let b = *[1.0, 1.0, 3.0, 7.5, 20.0, 20.0, 0.5].choose(rng).unwrap_or(&3.0);
            r += &format!("partition storey {s} bay {b}\n");
        }
        _ => {}
    }
    let roles: Vec<(&String, &std::collections::BTreeMap<String, crate::params::Param>)> =
        params.roles.iter().collect();
    for _ in 0..rng.random_range(0..6) {
        let Some((role, table)) = roles.choose(rng) else { break };
        let names: Vec<&String> = table.keys().collect();
        let Some(name) = names.choose(rng) else { continue };
        let value = draw_value(rng, &table[*name].kind);
        let kind = if EDGE_ROLES.contains(&role.as_str()) { "edge" } else { "face" };
        match rng.random_bool(0.3) {
            true => r += &format!("{kind} {} {role}.{name} = {value}\n", rng.random_range(0..40)),
            false => r += &format!("{role}.{name} = {value}\n"),
        }
    }
    for _ in 0..rng.random_range(0..3) {
        let (kind, roles) = match rng.random_bool(0.5) {
            true => ("faces", ["window", "opening", "empty_wall", "flat_roof", "sloped_roof", "floor"].as_slice()),
            false => ("edges", EDGE_ROLES.as_slice()),
        };
        let a = rng.random_range(0..40);
        r += &format!("{kind} {a}..{} = {}\n", a + rng.random_range(0..20), roles.choose(rng).unwrap_or(&"null"));
    }
    r += "output \"case.glb\"\n";
    r
}

/// The edge roles (the rest are face roles), and `null`, an edge's no-role.
const EDGE_ROLES: [&str; 6] = ["pillar", "beam", "railing", "diagonal_brace", "pipe", "null"];

/// A value for a parameter of `kind`: mostly in range (its ends often: where real sizes meet
/// their limits), a few out of range, a few of the wrong kind (which the checker refuses).
fn draw_value<R: Rng>(rng: &mut R, kind: &ParamKind) -> String {
    let wrong = ["-1", "1e9", "\"text\"", "[1, 2]", "true", "nonsense"];
    if rng.random_bool(0.04) {
        return wrong.choose(rng).unwrap_or(&"0").to_string();
    }
    let number = |rng: &mut R, lo: f64, hi: f64| -> f64 {
        match rng.random_range(0..40) {
            0..=9 => lo,
            10..=19 => hi,
            20 => lo - (hi - lo).abs().max(1.0),
            21 => hi * 10.0 + 1.0,
            _ if lo < hi => rng.random_range(lo..hi),
            _ => lo,
        }
    };
    match kind {
        ParamKind::Enum(values) => values.choose(rng).cloned().unwrap_or_default(),
        ParamKind::Number { min, max } => format!("{}", crate::geom::round6(number(rng, *min, *max))),
        ParamKind::Int { min, max } => format!("{}", number(rng, *min as f64, *max as f64).round() as i64),
        ParamKind::IntList { len, min, max } => {
            let n = if rng.random_bool(0.9) { *len } else { rng.random_range(0..4) };
            let v: Vec<String> =
                (0..n).map(|_| format!("{}", number(rng, *min as f64, *max as f64).round() as i64)).collect();
            format!("[{}]", v.join(", "))
        }
        ParamKind::Bool => ["true", "false"].choose(rng).unwrap_or(&"true").to_string(),
        ParamKind::Colour => {
            ["red", "navy_blue", "\"#112233\"", "none", "ochre"].choose(rng).unwrap_or(&"red").to_string()
        }
    }
}

/// How a case ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum Verdict {
    /// Built, its GLB and CityJSON whole.
    Built { slots: usize, infeasible: usize, triangles: usize },
    /// Refused with an error a user can act on (the shell, or the recipe: an out-of-range pin).
    Refused { reason: String },
    /// A finding: a panic (our bug), or past the time limit.
    Fault { fault: String },
    /// A finding: an output that does not parse or is not finite.
    BadOutput { reason: String },
}

impl Verdict {
    pub fn is_finding(&self) -> bool {
        matches!(self, Verdict::Fault { .. } | Verdict::BadOutput { .. })
    }
}

/// Builds `case` with `engine` (recipe and outputs named inside `dir`, nothing written) and
/// checks its outputs. Never panics: a panic anywhere is the verdict.
pub fn run(engine: &mut Engine, case: &Case, dir: &Path) -> (Verdict, f64) {
    let t = Instant::now();
    let v = crate::fault::catch_mut(|| run_unguarded(engine, case, dir)).unwrap_or_else(|f| fault_verdict(&f));
    (v, t.elapsed().as_secs_f64() * 1e3)
}

fn fault_verdict(f: &Fault) -> Verdict {
    Verdict::Fault { fault: f.to_string() }
}

fn run_unguarded(engine: &mut Engine, case: &Case, dir: &Path) -> Verdict {
    let raw = match case.raw_shell() {
        Ok(r) => r,
        Err(reason) => return Verdict::Refused { reason },
    };
    let shell = match shell::topology::build_shell(raw, LoadOptions::default().weld_relative) {
        Ok(s) => s,
        Err(e) => return Verdict::Refused { reason: e.to_string() },
    };
    let provenance = shell.provenance.clone();
    let origin = shell.origin;
    let recipe = dir.join("case.proxy");
    engine.provide_shell(&dir.join("case.obj"), OBJECT, shell);
    let o = engine.compute(&recipe, &case.recipe);
    engine.forget(&recipe);
    engine.drop_unused_shells();
    if let Some(f) = &o.fault {
        return fault_verdict(f);
    }
    let Some(b) = o.building.clone() else {
        let errors: Vec<String> = o
            .diagnostics
            .iter()
            .filter(|d| d.severity == crate::recipe::check::Severity::Error)
            .map(|d| format!("{}: {}", d.code, d.message))
            .collect();
        return Verdict::Refused { reason: errors.join("; ") };
    };
    if let Some(reason) = o.glb.as_deref().map_or(Some("no GLB".into()), glb_problem) {
        return Verdict::BadOutput { reason };
    }
    let frame = crate::instantiate::cityjson::Frame::of(&provenance, origin);
    let mut doc = crate::instantiate::cityjson::Document::new(frame, provenance.crs.clone());
    doc.add(crate::instantiate::cityjson::feature(&b, &provenance, OBJECT, frame));
    if let Some(reason) = cityjson_problem(&doc.to_bytes()) {
        return Verdict::BadOutput { reason };
    }
    let counts = crate::instantiate::summary(&b);
    Verdict::Built {
        slots: b.slots.len(),
        infeasible: counts.get("infeasible").copied().unwrap_or(0),
        triangles: b.triangle_count(),
    }
}

/// Why a GLB is not whole: it does not parse, or an accessor's bounds are not finite.
pub fn glb_problem(bytes: &[u8]) -> Option<String> {
    let g = match gltf::Gltf::from_slice(bytes) {
        Ok(g) => g,
        Err(e) => return Some(format!("the GLB does not parse: {e}")),
    };
    for a in g.accessors() {
        let finite = |v: Option<gltf::json::Value>| {
            v.is_none_or(|v| v.as_array().is_some_and(|xs| xs.iter().all(|x| x.as_f64().is_some_and(f64::is_finite))))
        };
        if !finite(a.min()) || !finite(a.max()) {
            return Some(format!("accessor {} has bounds that are not finite", a.index()));
        }
    }
    None
}

/// Why a CityJSON document is not whole: it does not parse, or a vertex is not three integers.
pub fn cityjson_problem(bytes: &[u8]) -> Option<String> {
    let v: serde_json::Value = match serde_json::from_slice(bytes) {
        Ok(v) => v,
        Err(e) => return Some(format!("the CityJSON does not parse: {e}")),
    };
    let vertices = v.get("vertices").and_then(|x| x.as_array())?;
    let bad = vertices
        .iter()
        .position(|p| !p.as_array().is_some_and(|c| c.len() == 3 && c.iter().all(|x| x.is_i64() || x.is_u64())));
    bad.map(|i| format!("CityJSON vertex {i} is not three integers: {}", vertices[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tables() -> (RuleBook, ParamTable) {
        let params = ParamTable::shipped();
        (RuleBook::shipped(&params).unwrap(), params)
    }

    #[test]
    fn cases_are_drawn_alike_from_the_same_seed_and_index() {
        let (book, params) = tables();
        let a = Case::draw(7, 12, &book, &params);
        let b = Case::draw(7, 12, &book, &params);
        assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
        let c = Case::draw(7, 13, &book, &params);
        assert_ne!(a.recipe, c.recipe);
        assert!(a.recipe.contains("style \"") && a.recipe.contains("object \"case\""), "{}", a.recipe);
    }

    #[test]
    fn a_handful_of_cases_build_or_are_refused_without_a_finding() {
        let (book, params) = tables();
        let mut engine = Engine::shipped(crate::engine::Settings {
            allow_outside_shells: true,
            textures: false,
            ..Default::default()
        })
        .unwrap();
        let dir = std::env::temp_dir().join("proxybuild-soak-test");
        let mut built = 0;
        for i in 0..6 {
            let case = Case::draw(3, i, &book, &params);
            let (v, _) = run(&mut engine, &case, &dir);
            assert!(!v.is_finding(), "case {i}: {v:?}\n{}", case.recipe);
            built += usize::from(matches!(v, Verdict::Built { .. }));
        }
        assert!(built >= 1, "some cases build");
    }

    #[test]
    fn broken_outputs_are_findings() {
        assert!(glb_problem(b"not a glb").is_some());
        assert!(cityjson_problem(b"{").is_some());
        assert!(cityjson_problem(br#"{"vertices":[[1,2,null]]}"#).is_some());
        assert_eq!(cityjson_problem(br#"{"vertices":[[1,2,3]]}"#), None);
    }
}
