//! SurfaceReplace (appendix C): serves the surface roles — `empty_wall`, `floor`, `flat_roof`,
//! `sloped_roof` — by the face itself in the chosen asset's material. The result is the shell's
//! own surface, so it is never tested for collisions; it hosts only its own face.

use std::collections::{BTreeMap, BTreeSet};

use glam::{Quat, Vec3};

use super::Component;
use super::placement::{Candidate, Ctx, Failure, commit};
use super::world::World;
use crate::attrs::SlotAttributes;
use crate::library::Asset;
use crate::params::ParamValue;

/// The face in the asset's `surface` material.
pub(super) fn surface_replace(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
) -> Result<Component, Failure> {
    let m = ctx.surface_mesh(s.id, &asset.material("surface"));
    commit(
        ctx,
        world,
        s,
        theta,
        Candidate { parts: vec![(None, m, Vec3::ZERO)], rot: Quat::IDENTITY, hosts: BTreeSet::from([s.id]) },
    )
}
