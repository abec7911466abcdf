//! The role table (`rules/roles.toml`): face and edge role names in the encoder's output order,
//! the construction operator of each, and the structural cost matrices C_fe and C_ff. The
//! shipped table is compiled in; [`RoleTable::from_toml`] reads another. Pure.

use crate::num::Clamp;
use serde::Deserialize;

/// The shipped table, `rules/roles.toml`.
pub const DEFAULT_TOML: &str = include_str!("../rules/roles.toml");

/// Which construction operator builds a role (paper, appendix C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Operator {
    SurfaceReplace,
    MaterialOverlay,
    InsetAttach,
    SupportAttach,
    EdgeAttach,
    Sweep,
    RepeatAlong,
    Skip,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
pub struct Role {
    pub name: String,
    pub operator: Operator,
    #[serde(default)]
    pub description: String,
    /// Face roles only: the slopes (degrees between the face's normal and straight up: 0 faces
    /// up, 90 is vertical, 180 faces down) the role can take, as `[low, high]` ranges; empty
    /// means any. Applied to the encoder's probabilities through [`RoleTable::admissible`].
    #[serde(default)]
    pub slope: Vec<[f64; 2]>,
    /// Face roles only: also admitted at any slope on a reveal, a face at most
    /// [`REVEAL_DEPTH_M`] deep that joins an opening (a face the encoder reads as a role of
    /// operator `inset_attach`) to its wall: a recessed window's sill, soffit, or a round
    /// window's splayed slivers.
    #[serde(default)]
    pub reveal: bool,
    /// Face roles only: never taken by a reveal, whatever its slope: a window's sill or soffit
    /// is neither a walkable slab (`floor`) nor a roof, though it lies flat.
    #[serde(default)]
    pub not_on_reveal: bool,
}

/// How deep a reveal may be, metres: a thick masonry wall's window recess.
pub const REVEAL_DEPTH_M: f64 = 0.6;

#[derive(Debug, Deserialize)]
struct Costs {
    face_edge: toml::Table,
    face_face: toml::Table,
}

#[derive(Debug, Deserialize)]
struct File {
    version: u32,
    face: Vec<Role>,
    edge: Vec<Role>,
    costs: Costs,
}

#[derive(Debug, Clone)]
pub struct RoleTable {
    pub face: Vec<Role>,
    pub edge: Vec<Role>,
    /// `c_fe[f][e]`, face roles × edge roles.
    pub c_fe: Vec<Vec<f32>>,
    /// `c_ff[f][g]`, symmetric.
    pub c_ff: Vec<Vec<f32>>,
}

#[derive(Debug, thiserror::Error)]
pub enum RoleTableError {
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    #[error("unsupported role table version {0} (this proxybuild reads version 1)")]
    Version(u32),
    #[error("{0}")]
    Invalid(String),
}

impl RoleTable {
    /// The shipped table. It is validated by the tests, so failing here is a build defect.
    pub fn shipped() -> RoleTable {
        RoleTable::from_toml(DEFAULT_TOML).expect("rules/roles.toml is valid (checked by tests)")
    }

    pub fn from_toml(text: &str) -> Result<RoleTable, RoleTableError> {
        let file: File = toml::from_str(text)?;
        if file.version != 1 {
            return Err(RoleTableError::Version(file.version));
        }
        let invalid = |m: String| Err(RoleTableError::Invalid(m));
        for (kind, roles) in [("face", &file.face), ("edge", &file.edge)] {
            if roles.is_empty() {
                return invalid(format!("no {kind} roles"));
            }
            for (i, r) in roles.iter().enumerate() {
                if roles[..i].iter().any(|o| o.name == r.name) {
                    return invalid(format!("{kind} role '{}' is listed twice", r.name));
                }
            }
        }
        for r in file.face.iter().chain(&file.edge) {
            if let Some([lo, hi]) =
                r.slope.iter().find(|[lo, hi]| !(0.0..=180.0).contains(lo) || !(0.0..=180.0).contains(hi) || lo > hi)
            {
                return invalid(format!(
                    "role '{}': slope range [{lo}, {hi}] must lie within [0, 180] with low ≤ high",
                    r.name
                ));
            }
        }
        if let Some(r) = file.edge.iter().find(|r| !r.slope.is_empty()) {
            return invalid(format!("edge role '{}': slope ranges are for face roles", r.name));
        }
        if let Some(r) = file.face.iter().find(|r| r.reveal && r.not_on_reveal) {
            return invalid(format!("face role '{}': reveal and not_on_reveal contradict each other", r.name));
        }
        if let Some(r) = file.edge.iter().find(|r| r.reveal || r.not_on_reveal) {
            return invalid(format!("edge role '{}': reveal is for face roles", r.name));
        }
        let c_fe = matrix(&file.costs.face_edge, &file.face, file.edge.len(), "costs.face_edge")?;
        let c_ff = matrix(&file.costs.face_face, &file.face, file.face.len(), "costs.face_face")?;
        for (i, row) in c_ff.iter().enumerate() {
            for (j, &x) in row.iter().enumerate().take(i) {
                if x != c_ff[j][i] {
                    return invalid(format!(
                        "costs.face_face must be symmetric: {}/{} is {} but {}/{} is {}",
                        file.face[i].name, file.face[j].name, x, file.face[j].name, file.face[i].name, c_ff[j][i]
                    ));
                }
            }
        }
        if let Some(n) = file.edge.iter().position(|r| r.operator == Operator::Skip)
            && c_fe.iter().any(|row| row[n] != 0.0)
        {
            return invalid(format!(
                "costs.face_edge: the column of '{}' (operator skip) must be 0",
                file.edge[n].name
            ));
        }
        Ok(RoleTable { face: file.face, edge: file.edge, c_fe, c_ff })
    }

    pub fn face_index(&self, name: &str) -> Option<usize> {
        self.face.iter().position(|r| r.name == name)
    }

    pub fn edge_index(&self, name: &str) -> Option<usize> {
        self.edge.iter().position(|r| r.name == name)
    }

    /// Which face roles a face with this normal can take, by the roles' slope ranges.
    pub fn admissible(&self, normal: glam::DVec3) -> Vec<bool> {
        let slope = normal.z.clamped(-1.0, 1.0).acos().to_degrees();
        self.face
            .iter()
            .map(|r| r.slope.is_empty() || r.slope.iter().any(|[lo, hi]| (*lo..=*hi).contains(&slope)))
            .collect()
    }

    /// The face roles admitted on a reveal whatever its slope (`reveal = true`).
    pub fn reveal_roles(&self) -> Vec<bool> {
        self.face.iter().map(|r| r.reveal).collect()
    }

    /// The face roles a reveal never takes (`not_on_reveal = true`).
    pub fn not_on_reveal_roles(&self) -> Vec<bool> {
        self.face.iter().map(|r| r.not_on_reveal).collect()
    }

    /// The face roles whose operator insets an opening into a wall (window, door).
    pub fn opening_roles(&self) -> Vec<bool> {
        self.face.iter().map(|r| r.operator == Operator::InsetAttach).collect()
    }

    /// The edge role that carries nothing (operator `skip`), if the table has one.
    pub fn null_edge(&self) -> Option<usize> {
        self.edge.iter().position(|r| r.operator == Operator::Skip)
    }

    /// A stable fingerprint of the role names and their order (FNV-1a), stored with trained
    /// models so that a model for another table is refused.
    pub fn fingerprint(&self) -> u64 {
        let mut h: u64 = 0xcbf29ce484222325;
        let face = self.face.iter().map(|r| r.name.as_bytes());
        let edge = self.edge.iter().map(|r| r.name.as_bytes());
        // Names end with 0; the kinds are separated by "|".
        for b in face.chain([&b"|"[..]]).chain(edge).flat_map(|n| n.iter().copied().chain([0])) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
        h
    }
}

fn matrix(t: &toml::Table, rows: &[Role], cols: usize, what: &str) -> Result<Vec<Vec<f32>>, RoleTableError> {
    let invalid = |m: String| Err(RoleTableError::Invalid(m));
    for key in t.keys() {
        if !rows.iter().any(|r| &r.name == key) {
            return invalid(format!("{what}: '{key}' is not a face role"));
        }
    }
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        let Some(row) = t.get(&r.name) else { return invalid(format!("{what}: no row for '{}'", r.name)) };
        let Some(arr) = row.as_array() else {
            return invalid(format!("{what}.{}: must be an array of numbers", r.name));
        };
        if arr.len() != cols {
            return invalid(format!("{what}.{}: has {} values, expected {cols}", r.name, arr.len()));
        }
        let mut vals = Vec::with_capacity(cols);
        for v in arr {
            let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
            match x {
                Some(x) if x.is_finite() && x >= 0.0 => vals.push(x as f32),
                _ => return invalid(format!("{what}.{}: costs must be numbers ≥ 0, got {v}", r.name)),
            }
        }
        out.push(vals);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_table_has_the_papers_roles() {
        let t = RoleTable::shipped();
        let f: Vec<&str> = t.face.iter().map(|r| r.name.as_str()).collect();
        let e: Vec<&str> = t.edge.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(f, ["empty_wall", "floor", "flat_roof", "sloped_roof", "opening", "window"]);
        assert_eq!(e, ["pillar", "beam", "railing", "diagonal_brace", "pipe", "null"]);
        assert_eq!(t.null_edge(), Some(5));
        // The paper's examples: flat roof next to a pipe costs 1.0, next to a pillar 0.
        let (fr, pipe, pillar) =
            (t.face_index("flat_roof").unwrap(), t.edge_index("pipe").unwrap(), t.edge_index("pillar").unwrap());
        assert_eq!(t.c_fe[fr][pipe], 1.0);
        assert_eq!(t.c_fe[fr][pillar], 0.0);
        let (w, o) = (t.face_index("window").unwrap(), t.face_index("opening").unwrap());
        assert!(t.c_ff[w][o] >= 1.0);
        assert_eq!(t.face[w].operator, Operator::InsetAttach);
    }

    #[test]
    fn slope_ranges_rule_roles_out() {
        let t = RoleTable::shipped();
        let names = |ok: Vec<bool>| -> Vec<&str> {
            t.face.iter().zip(ok).filter(|(_, k)| *k).map(|(r, _)| r.name.as_str()).collect()
        };
        let at = |deg: f64| glam::DVec3::new(deg.to_radians().sin(), 0.0, deg.to_radians().cos());
        assert_eq!(names(t.admissible(at(0.0))), ["floor", "flat_roof"]);
        assert_eq!(names(t.admissible(at(2.0))), ["floor", "flat_roof"]);
        assert_eq!(names(t.admissible(at(7.0))), ["floor", "flat_roof", "sloped_roof", "window"]);
        assert_eq!(names(t.admissible(at(30.0))), ["sloped_roof", "window"]);
        assert_eq!(names(t.admissible(at(75.0))), ["sloped_roof", "window"]);
        assert_eq!(names(t.admissible(at(90.0))), ["empty_wall", "opening", "window"]);
        assert_eq!(names(t.admissible(at(86.0))), ["empty_wall", "sloped_roof", "opening", "window"]);
        assert_eq!(names(t.admissible(at(180.0))), ["floor"]);
        // Facing down at a slant: no role admits it.
        assert!(names(t.admissible(at(120.0))).is_empty());
        let bad = DEFAULT_TOML.replace("slope = [[0, 10]]", "slope = [[10, 0]]");
        let e = RoleTable::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("role 'flat_roof': slope range [10, 0]"), "{e}");
    }

    #[test]
    fn bad_tables_are_refused_with_a_reason() {
        let asym = DEFAULT_TOML
            .replace("floor       = [0.0, 0.3, 0.3, 0.5, 0.0, 0.3]", "floor       = [0.0, 0.3, 0.3, 0.9, 0.0, 0.3]");
        let e = RoleTable::from_toml(&asym).unwrap_err().to_string();
        assert!(e.contains("symmetric"), "{e}");
        let short = DEFAULT_TOML.replace("window      = [0.5, 0.0, 0.5, 0.5, 1.0, 0.0]", "window      = [0.5, 0.0]");
        let e = RoleTable::from_toml(&short).unwrap_err().to_string();
        assert!(e.contains("costs.face_edge.window: has 2 values, expected 6"), "{e}");
        let null_cost = DEFAULT_TOML
            .replace("empty_wall  = [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]", "empty_wall  = [0.0, 0.0, 0.3, 0.0, 0.0, 0.4]");
        let e = RoleTable::from_toml(&null_cost).unwrap_err().to_string();
        assert!(e.contains("'null' (operator skip) must be 0"), "{e}");
        let edge_reveal =
            DEFAULT_TOML.replace("operator = \"support_attach\"", "operator = \"support_attach\"\nreveal = true");
        let e = RoleTable::from_toml(&edge_reveal).unwrap_err().to_string();
        assert!(e.contains("edge role 'pillar': reveal is for face roles"), "{e}");
        assert!(RoleTable::from_toml("version = 2\nface=[]\nedge=[]\n[costs]\nface_edge={}\nface_face={}").is_err());
    }

    /// Wall lines an opening at any slope; the opening roles are the inset ones.
    #[test]
    fn wall_is_the_reveal_role_and_windows_and_doors_the_openings() {
        let t = RoleTable::shipped();
        let names = |m: Vec<bool>| -> Vec<String> {
            t.face.iter().zip(m).filter(|(_, k)| *k).map(|(r, _)| r.name.clone()).collect()
        };
        assert_eq!(names(t.reveal_roles()), ["empty_wall"]);
        assert_eq!(names(t.not_on_reveal_roles()), ["floor", "flat_roof"], "a sill is no slab and no roof");
        assert_eq!(names(t.opening_roles()), ["opening", "window"]);
    }

    #[test]
    fn fingerprint_follows_names_and_order() {
        let t = RoleTable::shipped();
        let mut u = t.clone();
        u.edge.swap(0, 1);
        assert_ne!(t.fingerprint(), u.fingerprint());
        assert_eq!(t.fingerprint(), RoleTable::shipped().fingerprint());
    }
}
