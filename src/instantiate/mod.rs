//! Instantiation (paper §3.3, appendix B–C): every active slot retrieves its Top-K assets by the
//! joint score, is placed under hard constraints and built by its role's operator; the result is a
//! [`Building`] of components with meshes (shared where repeated), ready for the glTF writer.
//!
//! Order (the paper's): surfaces (SurfaceReplace), openings and windows (InsetAttach), pillars
//! (SupportAttach), beams, braces and pipes (EdgeAttach / Sweep), railings (RepeatAlong). Per slot
//! the candidates are tried best first; the first that satisfies every constraint is placed, else
//! the role's default asset (also at a reduced size), else the slot is reported infeasible. Pure.

pub mod bench;
mod chimney;
pub mod cityjson;
mod door_steps;
mod edge_attach;
pub mod glb;
mod inset_attach;
mod placement;
mod repeat_along;
mod retrieval;
pub mod score;
mod support_attach;
mod surface_replace;
mod surface_trim;
pub mod texture;
pub mod world;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use glam::{DVec3, Quat, Vec3};
use serde::Serialize;

use crate::attrs::Attributes;
use crate::graph::Graph;
use crate::library::Library;
pub use crate::library::mesh::Detail;
use crate::library::mesh::{Mesh, Obb};
use crate::params::{ParamTable, ParamValue};
use crate::recipe::SlotKind;
use crate::roles::RoleTable;
use crate::shell::Shell;
pub use retrieval::role_text;
use score::{Scored, Weights};

/// ε_s: how far a support anchor may lie from its supporting surface (m).
pub const EPS_SUPPORT: f64 = 1e-3;
/// How far below a pillar's foot a support is looked for and the pillar extended to it (m).
pub const SUPPORT_REACH: f64 = 0.5;

#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// The hard constraints (containment, support, collisions). Off: the best candidate is placed
    /// at the slot's full size with no test — the paper's ablation.
    pub constraints: bool,
    pub top_k: usize,
    pub weights: Weights,
    /// How much of each component the generators draw (`detail` in a recipe).
    pub detail: Detail,
}

impl Default for Options {
    fn default() -> Self {
        Options { constraints: true, top_k: 5, weights: Weights::default(), detail: Detail::Medium }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum State {
    Placed,
    Fallback,
    Infeasible,
}

/// One mesh placed by a transform (in the building's local frame, Z up).
#[derive(Debug, Clone)]
pub struct Instance {
    pub mesh: usize,
    pub rot: Quat,
    pub t: Vec3,
}

/// A built component: what made it and where its geometry is.
#[derive(Debug, Clone)]
pub struct Component {
    /// `face_042_window`, `edge_017_beam`.
    pub name: String,
    pub kind: SlotKind,
    pub slot: usize,
    pub role: String,
    pub prob: f64,
    pub asset: String,
    pub scored: Scored,
    /// Shared (with the next incremental build's copy of the component, among others).
    pub theta: Arc<BTreeMap<String, ParamValue>>,
    pub fallback: bool,
    /// The component's own geometry (one instance, or one per railing unit).
    pub instances: Vec<Instance>,
    /// Geometry in the building frame that belongs to this slot alone (a wall left around an
    /// inset window).
    pub surround: Option<usize>,
    /// The part boxes in the building frame (for the collision report).
    pub boxes: Arc<[Obb]>,
    /// Faces it may touch: its host, the faces at its ends.
    pub hosts: Arc<BTreeSet<usize>>,
}

impl Component {
    /// A component on face `slot` that no slot's asset made (the shell left as it is, trim,
    /// steps, a chimney): no asset, score or θ, its geometry in the building frame.
    pub(crate) fn unslotted(
        name: String,
        slot: usize,
        role: &str,
        instances: Vec<Instance>,
        boxes: Arc<[Obb]>,
        hosts: BTreeSet<usize>,
    ) -> Component {
        Component {
            name,
            kind: SlotKind::Face,
            slot,
            role: role.to_string(),
            prob: 0.0,
            asset: String::new(),
            scored: score::Scored { score: 0.0, phi_text: 0.0, phi_geom: 0.0, phi_param: 0.0 },
            theta: Default::default(),
            fallback: false,
            instances,
            surround: None,
            boxes,
            hosts: Arc::new(hosts),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct SlotReport {
    pub id: usize,
    pub kind: SlotKind,
    pub role: String,
    pub asset: Option<String>,
    pub score: Option<f64>,
    pub state: State,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    pub code: &'static str,
    pub severity: &'static str,
    /// `face 12`, `edge 40`.
    pub slot: Option<String>,
    pub message: String,
}

/// The built building.
#[derive(Debug, Clone)]
pub struct Building {
    /// Shared with the next incremental build, which keeps the meshes it reuses without a copy.
    pub meshes: Vec<std::sync::Arc<Mesh>>,
    pub components: Vec<Component>,
    pub slots: Vec<SlotReport>,
    pub diagnostics: Vec<Diagnostic>,
    /// Non-Collision Rate: share of placed (non-surface) components with no illegal intersection.
    pub ncr: f64,
    pub colliding: Vec<String>,
    pub timings_ms: BTreeMap<String, f64>,
    pub origin: DVec3,
    /// The level of detail it was built at (a build at another level reuses nothing of it).
    pub detail: Detail,
    /// Each mesh's sharing key, a 128-bit hash of its operator's text key (a mesh with a key is
    /// fully determined by it).
    pub mesh_keys: Vec<Option<u128>>,
    /// Per slot, what its placement depended on and how it ended: the next build of the same
    /// shell reuses it when nothing it depends on changed (see [`build_with`]).
    pub records: BTreeMap<(SlotKind, usize), SlotRecord>,
    /// The shell's triangles behind their BVH, shared with the next build of the same shell.
    pub shell_world: Option<std::sync::Arc<world::ShellPart>>,
    /// Slots placed afresh in this build and slots whose record was reused.
    pub recomputed: usize,
    pub reused: usize,
}

/// What one slot's placement read, and its outcome: shared with the next build that reuses it
/// (only the component's index is the build's own).
#[derive(Debug, Clone)]
pub struct SlotRecord {
    recorded: Arc<Recorded>,
    /// Its component's index in the building (none when `recorded.failure` says why).
    component: Option<usize>,
}

#[derive(Debug)]
struct Recorded {
    /// Everything the slot's retrieval and operators read besides the occupancy: its role, θ_i,
    /// pin, the role's text, the options, the wall finish and the active members at its vertices.
    key: u128,
    /// The union of the boxes of every candidate tested against the occupancy.
    probe: Option<(Vec3, Vec3)>,
    /// The components placed before it whose boxes reach into `probe`: fingerprints of their
    /// names and boxes.
    seen: Vec<u64>,
    report: SlotReport,
    /// The fingerprint of its component, or the diagnostic that says why there is none.
    outcome: Result<u64, Diagnostic>,
}

impl Building {
    pub fn triangle_count(&self) -> usize {
        self.components
            .iter()
            .flat_map(|c| c.instances.iter().map(|i| i.mesh).chain(c.surround))
            .map(|m| self.meshes[m].triangle_count())
            .sum()
    }
}

/// What every build reads besides the shell and its attributes: the asset library, the role and
/// parameter tables, and the options. They travel together from the engine, `build` and the
/// benchmarks.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    pub lib: &'a Library,
    pub roles: &'a RoleTable,
    pub params: &'a ParamTable,
    pub opts: Options,
}

/// Builds the building. `attrs` holds every active slot with θ_i (from [`crate::attrs::resolve`]).
pub fn build(shell: &Shell, g: &Graph, attrs: &Attributes, cx: &Context) -> Building {
    build_with(shell, g, attrs, cx, None)
}

/// [`build`], reusing the slots of `prev` — an earlier build of the same shell, graph and
/// library — whose placement cannot have changed: a slot is placed afresh only when its key
/// (role, θ_i, pin, the role's text, the options, the wall finish, the active members at its
/// vertices) differs, or when the components placed before it that reach into the region its
/// candidates were tested in differ. Otherwise its component (or its diagnostic) is taken as it
/// was. The result equals a fresh build exactly: placement is a function of the slot's key and
/// of the occupancy inside that region.
pub fn build_with(shell: &Shell, g: &Graph, attrs: &Attributes, cx: &Context, prev: Option<&Building>) -> Building {
    placement::build_with(shell, g, attrs, cx, prev)
}

/// How many slots ended in each state, for the human output.
pub fn summary(b: &Building) -> BTreeMap<&'static str, usize> {
    let mut m = BTreeMap::new();
    for s in &b.slots {
        *m.entry(match s.state {
            State::Placed => "placed",
            State::Fallback => "fallback",
            State::Infeasible => "infeasible",
        })
        .or_default() += 1;
    }
    m
}
