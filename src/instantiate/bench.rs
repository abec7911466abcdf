//! `proxybuild bench --build`: instantiation measured. Over generated buildings (seed 1, the first
//! N, each in one of the eight shipped styles in turn): the Non-Collision Rate with the hard
//! constraints and without them (the paper's ablation), and how every slot ended; then the
//! building whose active slot count is closest to the target, built end to end (graph,
//! prediction, attributes, retrieval, placement, GLB bytes) — medians per stage.

use std::collections::BTreeMap;
use std::time::Instant;

use serde::Serialize;

use super::{Context, Detail, Options, State};
use crate::attrs::{self, AttributeSource};
use crate::library::Library;
use crate::params::ParamTable;
use crate::proxy::Model;
use crate::proxy::bench::{generated_shell, median};
use crate::roles::RoleTable;

pub const STYLES: [&str; 8] = [
    "a medieval house with half-timbered walls",
    "a gothic hall in limestone",
    "a neoclassical bank with columns",
    "a modern minimalist block with glass balconies",
    "an industrial loft in a converted warehouse",
    "a whitewashed mediterranean house",
    "a japanese machiya",
    "a brutalist housing block in beton brut",
];

#[derive(Debug, Serialize, Default)]
pub struct Ncr {
    pub components: usize,
    pub colliding: usize,
    pub ncr: f64,
    pub slots: usize,
    pub placed: usize,
    pub fallback: usize,
    pub infeasible: usize,
}

#[derive(Debug, Serialize)]
pub struct BuildBench {
    pub buildings: usize,
    pub with_constraints: Ncr,
    pub without_constraints: Ncr,
    pub single_building: String,
    pub single_faces: usize,
    pub single_slots: usize,
    pub reps: usize,
    /// Median milliseconds per stage and end to end (at medium detail).
    pub stages_ms: BTreeMap<String, f64>,
    /// Each level of detail: its budget over the generated buildings and the timed building.
    pub levels: Vec<Level>,
}

/// One level of detail measured: over the generated buildings (hard constraints on), the NCR,
/// the triangles drawn and stored and the GLB bytes, with textures; and the timed building's
/// triangles and median end-to-end milliseconds (graph to GLB bytes, textures baked).
#[derive(Debug, Serialize)]
pub struct Level {
    pub detail: Detail,
    pub ncr: f64,
    pub placed: usize,
    pub triangles_drawn: usize,
    pub triangles_stored: usize,
    pub glb_bytes: usize,
    pub textures: usize,
    pub texture_bytes: usize,
    pub single_triangles: usize,
    pub single_total_ms: f64,
}

impl BuildBench {
    pub fn human(&self) -> String {
        let line = |n: &Ncr| {
            format!(
                "NCR {:.2}% ({} of {} components collide); slots {} = {} placed + {} fallback + {} infeasible",
                n.ncr * 100.0,
                n.colliding,
                n.components,
                n.slots,
                n.placed,
                n.fallback,
                n.infeasible
            )
        };
        let mut s = format!(
            "{} generated buildings, eight styles in turn:\n  with hard constraints:    {}\n  without (ablation):       {}\n",
            self.buildings,
            line(&self.with_constraints),
            line(&self.without_constraints)
        );
        s += &format!(
            "building {} ({} faces, {} active slots), median of {} runs, end to end:\n",
            self.single_building, self.single_faces, self.single_slots, self.reps
        );
        for (k, v) in &self.stages_ms {
            s += &format!("  {k:<11} {v:>8.3} ms\n");
        }
        s += &format!(
            "levels of detail over the {} buildings (textures baked), and the timed building:\n",
            self.buildings
        );
        for l in &self.levels {
            s += &format!(
                "  {:<6} NCR {:.2}%  {:>9} triangles drawn, {:>8} stored  {:>7.1} MB GLB  {:>4} textures {:>6.1} MB  | {:>7} triangles {:>8.3} ms\n",
                l.detail.name(),
                l.ncr * 100.0,
                l.triangles_drawn,
                l.triangles_stored,
                l.glb_bytes as f64 / 1e6,
                l.textures,
                l.texture_bytes as f64 / 1e6,
                l.single_triangles,
                l.single_total_ms
            );
        }
        s
    }
}

/// How much `bench --build` measures: generated buildings for the NCR figures, the active slots
/// wanted of the timed building, and its timed repetitions.
#[derive(Debug, Clone, Copy)]
pub struct Workload {
    pub buildings: usize,
    pub target_slots: usize,
    pub reps: usize,
}

pub fn run(
    model: &Model,
    roles: &RoleTable,
    params: &ParamTable,
    lib: &Library,
    book: &attrs::rules::RuleBook,
    Workload { buildings, target_slots, reps }: Workload,
) -> BuildBench {
    let (recipe, _) = crate::recipe::parse("");
    let mut on = Ncr::default();
    let mut off = Ncr::default();
    let mut best: Option<(usize, usize)> = None;
    let mut levels: Vec<Level> = Detail::ALL
        .iter()
        .map(|&detail| Level {
            detail,
            ncr: 1.0,
            placed: 0,
            triangles_drawn: 0,
            triangles_stored: 0,
            glb_bytes: 0,
            textures: 0,
            texture_bytes: 0,
            single_triangles: 0,
            single_total_ms: 0.0,
        })
        .collect();
    let mut level_colliding = [0usize; 3];
    for i in 0..buildings {
        let Some(shell) = generated_shell(i) else { continue };
        let g = crate::graph::build(&shell);
        let pred = model.predict(&g);
        let style = STYLES[i % STYLES.len()];
        let at = attrs::resolve(
            &recipe,
            attrs::Proxied { shell: &shell, graph: &g, pred: &pred },
            roles,
            params,
            book.role_attributes(style, params),
            style,
        );
        if best.is_none_or(|(_, n)| at.slots.len().abs_diff(target_slots) < n.abs_diff(target_slots)) {
            best = Some((i, at.slots.len()));
        }
        for (k, level) in levels.iter_mut().enumerate() {
            let opts = Options { detail: level.detail, ..Default::default() };
            let b = super::build(&shell, &g, &at, &Context { lib, roles, params, opts });
            let (_, budget) = super::glb::write_counted(&b, lib, "bench", true);
            level.placed += b.components.iter().filter(|c| !c.boxes.is_empty()).count();
            level_colliding[k] += b.colliding.len();
            level.triangles_drawn += budget.triangles_drawn;
            level.triangles_stored += budget.triangles_stored;
            level.glb_bytes += budget.bytes;
            level.textures += budget.textures;
            level.texture_bytes += budget.texture_bytes;
        }
        for (acc, constraints) in [(&mut on, true), (&mut off, false)] {
            let b = super::build(
                &shell,
                &g,
                &at,
                &Context { lib, roles, params, opts: Options { constraints, ..Default::default() } },
            );
            let placed = b.components.iter().filter(|c| !c.boxes.is_empty()).count();
            acc.components += placed;
            acc.colliding += b.colliding.len();
            acc.slots += at.slots.len();
            for s in &b.slots {
                match s.state {
                    State::Placed => acc.placed += 1,
                    State::Fallback => acc.fallback += 1,
                    State::Infeasible => acc.infeasible += 1,
                }
            }
        }
    }
    for n in [&mut on, &mut off] {
        n.ncr = if n.components == 0 { 1.0 } else { 1.0 - n.colliding as f64 / n.components as f64 };
    }
    for (l, c) in levels.iter_mut().zip(level_colliding) {
        l.ncr = if l.placed == 0 { 1.0 } else { 1.0 - c as f64 / l.placed as f64 };
    }
    let (bi, _) = best.unwrap_or((0, 0));
    let shell = generated_shell(bi).unwrap_or_else(|| generated_shell(0).expect("a generated building"));
    let style = STYLES[bi % STYLES.len()];
    let mut stages: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut slots = 0;
    let mut totals: BTreeMap<Detail, Vec<f64>> = BTreeMap::new();
    // Rounds alternate the levels, so a slow spell of the machine falls on all three alike.
    for (rep, detail) in (0..=reps).flat_map(|r| Detail::ALL.map(|d| (r, d))) {
        let t0 = Instant::now();
        let g = crate::graph::build(&shell);
        let t1 = Instant::now();
        let pred = model.predict(&g);
        let t2 = Instant::now();
        let at = attrs::resolve(
            &recipe,
            attrs::Proxied { shell: &shell, graph: &g, pred: &pred },
            roles,
            params,
            book.role_attributes(style, params),
            style,
        );
        let t3 = Instant::now();
        let opts = Options { detail, ..Default::default() };
        let b = super::build(&shell, &g, &at, &Context { lib, roles, params, opts });
        let t4 = Instant::now();
        let bytes = super::glb::write(&b, lib, "bench", true);
        let t5 = Instant::now();
        std::hint::black_box(bytes);
        slots = at.slots.len();
        if rep == 0 {
            continue; // warm-up
        }
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        totals.entry(detail).or_default().push(ms(t0, t5));
        if let Some(l) = levels.iter_mut().find(|l| l.detail == detail) {
            l.single_triangles = b.triangle_count();
        }
        if detail != Detail::Medium {
            continue;
        }
        for (k, v) in [
            ("1 graph", ms(t0, t1)),
            ("2 predict", ms(t1, t2)),
            ("3 attributes", ms(t2, t3)),
            ("4 build", ms(t3, t4)),
            ("5 glb", ms(t4, t5)),
            ("total", ms(t0, t5)),
        ] {
            stages.entry(k.into()).or_default().push(v);
        }
        for (k, v) in &b.timings_ms {
            stages.entry(format!("4.{k}")).or_default().push(*v);
        }
    }
    BuildBench {
        buildings,
        with_constraints: on,
        without_constraints: off,
        single_building: format!("b{bi:05}"),
        single_faces: shell.faces.len(),
        single_slots: slots,
        reps,
        stages_ms: stages.into_iter().map(|(k, v)| (k, crate::geom::round6(median(v)))).collect(),
        levels: levels
            .into_iter()
            .map(|l| Level {
                single_total_ms: crate::geom::round6(median(totals.get(&l.detail).cloned().unwrap_or_default())),
                ..l
            })
            .collect(),
    }
}
