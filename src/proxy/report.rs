//! What `predict` and `eval` print: the proxy of a shell (a role and probabilities per face and
//! edge) and the grouped scores on real shells whose faces carry semantic surface types
//! (CityJSON `WallSurface`, `RoofSurface`, `GroundSurface`). Pure: shells and predictions in,
//! serialisable reports out.

use std::collections::BTreeMap;

use serde::Serialize;

use super::Prediction;
use crate::graph::Graph;
use crate::num::Clamp;
use crate::roles::RoleTable;
use crate::shell::Shell;

/// Probabilities are printed to six decimals, so outputs are byte-stable and readable.
fn r6(x: f32) -> f64 {
    crate::geom::round6(f64::from(x))
}

#[derive(Debug, Serialize)]
pub struct FaceSlot {
    pub id: usize,
    pub role: String,
    pub probs: BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<SlotSource>,
}

#[derive(Debug, Serialize)]
pub struct SlotSource {
    pub object: Option<String>,
    pub surface: Option<usize>,
}

#[derive(Debug, Serialize)]
pub struct EdgeSlot {
    pub id: usize,
    pub v: [u32; 2],
    pub role: String,
    pub probs: BTreeMap<String, f64>,
}

/// The proxy (MAPP) of one shell.
#[derive(Debug, Serialize)]
pub struct ShellProxy {
    pub object: Option<String>,
    pub faces: Vec<FaceSlot>,
    pub edges: Vec<EdgeSlot>,
}

fn probs(p: &[f32], names: &[String]) -> BTreeMap<String, f64> {
    names.iter().zip(p).map(|(n, &v)| (n.clone(), r6(v))).collect()
}

pub fn shell_proxy(shell: &Shell, pred: &Prediction, roles: &RoleTable) -> ShellProxy {
    let fnames: Vec<String> = roles.face.iter().map(|r| r.name.clone()).collect();
    let enames: Vec<String> = roles.edge.iter().map(|r| r.name.clone()).collect();
    let faces = shell
        .faces
        .iter()
        .zip(&pred.face)
        .enumerate()
        .map(|(id, (f, p))| FaceSlot {
            id,
            role: fnames[super::argmax(p)].clone(),
            probs: probs(p, &fnames),
            source: (f.source.object.is_some() || f.source.surface.is_some())
                .then(|| SlotSource { object: f.source.object.clone(), surface: f.source.surface }),
        })
        .collect();
    let edges = shell
        .edges
        .iter()
        .zip(&pred.edge)
        .enumerate()
        .map(|(id, (e, p))| EdgeSlot { id, v: e.v, role: enames[super::argmax(p)].clone(), probs: probs(p, &enames) })
        .collect();
    ShellProxy { object: shell.object.clone(), faces, edges }
}

/// One line per shell: how many faces and edges took each role.
pub fn human_summary(proxies: &[ShellProxy]) -> String {
    let mut out = String::new();
    for (k, s) in proxies.iter().enumerate() {
        let count = |roles: Vec<&str>| {
            let mut m: BTreeMap<&str, usize> = BTreeMap::new();
            for r in roles {
                *m.entry(r).or_default() += 1;
            }
            m.iter().map(|(r, n)| format!("{r} {n}")).collect::<Vec<_>>().join(", ")
        };
        let name = s.object.clone().unwrap_or_else(|| format!("shell {k}"));
        out += &format!(
            "{name}: {} faces ({}); {} edges ({})\n",
            s.faces.len(),
            count(s.faces.iter().map(|f| f.role.as_str()).collect()),
            s.edges.len(),
            count(s.edges.iter().map(|e| e.role.as_str()).collect())
        );
    }
    out
}

/// The role groups a semantic surface type allows, for a face of the given normal.
/// Walls: any wall role; roofs: flat under 5° of slope, sloped over 10°, either between;
/// ground: floor. Other types (closure, ceiling, none) are not scored.
pub fn allowed(label: &str, normal_z: f64, roles: &RoleTable) -> Option<Vec<usize>> {
    let ids = |names: &[&str]| names.iter().filter_map(|n| roles.face_index(n)).collect::<Vec<_>>();
    match label {
        "WallSurface" => Some(ids(&["empty_wall", "window", "opening"])),
        "RoofSurface" => {
            let slope = normal_z.clamped(-1.0, 1.0).acos().to_degrees();
            Some(if slope < 5.0 {
                ids(&["flat_roof"])
            } else if slope > 10.0 {
                ids(&["sloped_roof"])
            } else {
                ids(&["flat_roof", "sloped_roof"])
            })
        }
        "GroundSurface" => Some(ids(&["floor"])),
        _ => None,
    }
}

/// Grouped accuracy on real shells.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Grouped {
    pub faces: usize,
    pub correct: usize,
    pub accuracy: f64,
    /// Per surface type: faces, correct, accuracy, and what was predicted.
    pub per_type: BTreeMap<String, GroupScore>,
    /// Faces without a scored surface type.
    pub unscored: usize,
    /// Real openings (CityJSON LoD3 `Window`, `Door` surfaces): per type, how many the roles found
    /// (`accuracy` is the recall: a window face called `window`, a door face `opening`). Kept out
    /// of the grouped accuracy, which scores the LoD2 groups only.
    pub openings: BTreeMap<String, GroupScore>,
    /// Real openings counted per opening, not per polygon, where the file draws one in several
    /// polygons and says which (CityGML `Window` / `Door` elements): an opening is found when its
    /// largest polygon is called its role; `predicted` counts the roles of the largest polygons.
    pub per_opening: BTreeMap<String, GroupScore>,
    /// Reveals: `WallSurface` faces at a slope outside wall's own range (an LoD3 opening's
    /// sill, soffit or splayed side, which CityGML and CityJSON file under the wall). They are
    /// wall: `correct` counts those called a reveal role (`empty_wall`), and they count in the
    /// `WallSurface` group and the grouped accuracy as well ("walls with their reveals").
    pub reveals: GroupScore,
}

/// Whether a `WallSurface` face of this normal is a reveal: its slope outside every range of the
/// role table's `empty_wall`.
pub fn is_reveal(normal_z: f64, roles: &RoleTable) -> bool {
    let slope = normal_z.clamped(-1.0, 1.0).acos().to_degrees();
    roles
        .face_index("empty_wall")
        .and_then(|k| roles.face.get(k))
        .is_some_and(|w| !w.slope.is_empty() && !w.slope.iter().any(|[lo, hi]| (*lo..=*hi).contains(&slope)))
}

/// The face role a real opening of this semantic type should get, if it is one.
pub fn opening_role(label: &str) -> Option<&'static str> {
    match label {
        "Window" => Some("window"),
        "Door" => Some("opening"),
        _ => None,
    }
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct GroupScore {
    pub faces: usize,
    pub correct: usize,
    pub accuracy: f64,
    pub predicted: BTreeMap<String, usize>,
}

impl Grouped {
    /// Add one shell's predicted face roles. Counts are the file's surfaces: a polygon merged
    /// from triangles (`shell::merge`, which merges only triangles of one semantic type) counts
    /// once per triangle, so a triangulated file is scored on the same surfaces as it has.
    pub fn add(&mut self, shell: &Shell, g: &Graph, face_roles: &[usize], roles: &RoleTable) {
        let reveal_roles = roles.reveal_roles();
        // Per opening (label, id): the area and the role of its largest polygon so far.
        let mut largest: BTreeMap<(String, String), (f64, String)> = BTreeMap::new();
        for ((f, m), &r) in shell.faces.iter().zip(&g.faces).zip(face_roles) {
            let w = 1 + f.merged.len();
            let Some(label) = f.source.label.as_deref() else {
                self.unscored += w;
                continue;
            };
            let name = roles.face.get(r).map(|x| x.name.clone()).unwrap_or_default();
            if let Some(want) = opening_role(label) {
                if let Some(id) = &f.source.opening {
                    let e =
                        largest.entry((label.to_string(), id.clone())).or_insert((f64::NEG_INFINITY, String::new()));
                    if m.area > e.0 {
                        *e = (m.area, name.clone());
                    }
                }
                let o = self.openings.entry(label.to_string()).or_default();
                o.faces += w;
                o.correct += w * usize::from(name == want);
                *o.predicted.entry(name).or_default() += w;
                continue;
            }
            let reveal = label == "WallSurface" && is_reveal(m.normal.z, roles);
            if reveal {
                let wall = reveal_roles.get(r).copied().unwrap_or(false);
                self.reveals.faces += w;
                self.reveals.correct += w * usize::from(wall);
                *self.reveals.predicted.entry(name.clone()).or_default() += w;
            }
            let ok = if reveal {
                Some(reveal_roles.iter().enumerate().filter(|(_, k)| **k).map(|(i, _)| i).collect())
            } else {
                allowed(label, m.normal.z, roles)
            };
            let Some(ok) = ok else {
                self.unscored += w;
                continue;
            };
            let hit = ok.contains(&r);
            let t = self.per_type.entry(label.to_string()).or_default();
            t.faces += w;
            t.correct += w * usize::from(hit);
            *t.predicted.entry(name).or_default() += w;
            self.faces += w;
            self.correct += w * usize::from(hit);
        }
        for ((label, _), (_, name)) in largest {
            let want = opening_role(&label).unwrap_or("");
            let o = self.per_opening.entry(label).or_default();
            o.faces += 1;
            o.correct += usize::from(name == want);
            *o.predicted.entry(name).or_default() += 1;
        }
        self.accuracy = ratio(self.correct, self.faces);
        self.reveals.accuracy = ratio(self.reveals.correct, self.reveals.faces);
        for t in self.per_type.values_mut().chain(self.openings.values_mut()).chain(self.per_opening.values_mut()) {
            t.accuracy = ratio(t.correct, t.faces);
        }
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roof_slopes_pick_the_group() {
        let roles = RoleTable::shipped();
        let flat = roles.face_index("flat_roof").unwrap();
        let sloped = roles.face_index("sloped_roof").unwrap();
        assert_eq!(allowed("RoofSurface", 1.0, &roles), Some(vec![flat]));
        assert_eq!(allowed("RoofSurface", 30f64.to_radians().cos(), &roles), Some(vec![sloped]));
        assert_eq!(allowed("RoofSurface", 7f64.to_radians().cos(), &roles), Some(vec![flat, sloped]));
        assert_eq!(allowed("WallSurface", 0.0, &roles).map(|v| v.len()), Some(3));
        assert_eq!(allowed("ClosureSurface", 0.0, &roles), None);
    }

    /// A wall's sill (facing up), soffit (down) and a 30° splay are reveals; a wall leaning 5°
    /// is not.
    #[test]
    fn non_vertical_wall_surfaces_are_reveals() {
        let roles = RoleTable::shipped();
        for (slope, reveal) in [(0.0, true), (180.0, true), (60.0, true), (90.0, false), (85.0, false)] {
            let z = f64::cos(f64::to_radians(slope));
            assert_eq!(is_reveal(z, &roles), reveal, "slope {slope}");
        }
    }
}
