//! The scenario file as written (SCENARIOS.md): serde structures that reject
//! unknown keys, and the lookup of a key's line and column for messages.

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;

/// `vehicle = …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    /// Single integrators running the agreement protocol.
    Integrator,
    /// Kinematic unicycles (MATH.md §3).
    Unicycle,
    /// Quadrotors with thrust and body-rate inputs (MATH.md §4).
    Quadrotor,
}

impl VehicleKind {
    /// The file name of the kind.
    pub fn name(self) -> &'static str {
        match self {
            Self::Integrator => "integrator",
            Self::Unicycle => "unicycle",
            Self::Quadrotor => "quadrotor",
        }
    }
}

/// `timing = …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
pub enum TimingKind {
    /// The double-integrator law for `γ`.
    #[serde(rename = "path-following")]
    PathFollowing,
    /// `γ = γ₀ + speed · t`.
    #[serde(rename = "tracking")]
    Tracking,
}

/// `[formation] weights = …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WeightsKind {
    /// `a_ij / d_i`.
    Degree,
    /// `a_ij`.
    Unit,
}

/// A number or a list of numbers (`ke = 5.0` or `ke = [10.0, 10.0]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Numbers {
    /// One number.
    Scalar(f64),
    /// A list.
    List(Vec<f64>),
}

impl<'de> Deserialize<'de> for Numbers {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct NumbersVisitor;
        impl<'de> Visitor<'de> for NumbersVisitor {
            type Value = Numbers;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or an array of numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Numbers, E> {
                Ok(Numbers::Scalar(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Numbers, E> {
                Ok(Numbers::Scalar(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Numbers, E> {
                Ok(Numbers::Scalar(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Numbers, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    out.push(x);
                }
                Ok(Numbers::List(out))
            }
        }
        deserializer.deserialize_any(NumbersVisitor)
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Result folder name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Vehicle kind.
    pub vehicle: VehicleKind,
    /// Step (s).
    pub dt: f64,
    /// Duration (s).
    pub duration: f64,
    /// Seconds between logged rows (default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_interval: Option<f64>,
    /// Timing (default path-following).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<TimingKind>,
    /// `v_f` (default 1.0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// `[formation]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub formation: Option<FormationTable>,
    /// `[controller]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerTable>,
    /// `[limits]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsTable>,
    /// `[vehicle_params]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle_params: Option<VehicleParamsTable>,
    /// `[[agents]]`.
    #[serde(default)]
    pub agents: Vec<AgentTable>,
}

/// `[formation]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FormationTable {
    /// `k_c` (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// Weights (default degree).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<WeightsKind>,
    /// Named topology.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph: Option<String>,
    /// Undirected edges, 1-based.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edges: Option<Vec<[usize; 2]>>,
    /// Directed arcs `[i, j]`: i receives from j, 1-based.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arcs: Option<Vec<[usize; 2]>>,
    /// Dense adjacency, row i = whom agent i receives from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adjacency: Option<Vec<Vec<f64>>>,
}

/// `[controller]`: the union of the unicycle and quadrotor keys; which ones are
/// allowed depends on the vehicle.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerTable {
    /// `K_e` diagonal (unicycle: scalar or 2 entries) or `k_e` (quadrotor).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ke: Option<Numbers>,
    /// `k_γ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kgamma: Option<f64>,
    /// Unicycle offset `ε`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<Vec<f64>>,
    /// Quadrotor `k_Φ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kphi: Option<f64>,
    /// Quadrotor `k_ψ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kpsi: Option<f64>,
    /// Quadrotor design vector `δ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delta: Option<Vec<f64>>,
    /// Quadrotor yaw reference `ψ_d`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw: Option<f64>,
}

/// `[limits]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsTable {
    /// Unicycle `|v|`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Unicycle `|ω|`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn_rate: Option<f64>,
    /// Quadrotor thrust range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust: Option<Vec<f64>>,
    /// Quadrotor `|ω_i|`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rates: Option<Numbers>,
}

/// `[vehicle_params]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParamsTable {
    /// Quadrotor mass (kg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Gravity (m/s², default 9.81).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<f64>,
}

/// One `[[agents]]` table.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AgentTable {
    /// Initial state.
    pub start: Vec<f64>,
    /// `γ(0)` (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma0: Option<f64>,
    /// The agent's path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<PathTable>,
}

/// `path = { kind = …, … }`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum PathTable {
    /// `radius (sin s, cos s [, 0])`.
    Circle {
        /// Centre.
        center: Vec<f64>,
        /// Radius.
        radius: f64,
        /// Parameter scale ρ.
        scale: f64,
        /// Phase (default 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        phase: Option<f64>,
    },
    /// `γ · direction`.
    Line {
        /// Centre (the point at γ = 0).
        center: Vec<f64>,
        /// Direction (not normalised).
        direction: Vec<f64>,
    },
    /// `a (sin s, sin s cos s [, 0])`.
    Lemniscate {
        /// Centre.
        center: Vec<f64>,
        /// Size.
        a: f64,
        /// Parameter scale.
        scale: f64,
        /// Phase (default 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        phase: Option<f64>,
    },
    /// `(radius sin s, radius cos s, −climb s)`.
    Helix {
        /// Centre.
        center: Vec<f64>,
        /// Radius.
        radius: f64,
        /// Parameter scale.
        scale: f64,
        /// Climb (m per rad, upward).
        climb: f64,
        /// Phase (default 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        phase: Option<f64>,
    },
}

impl PathTable {
    /// The `kind` string.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Circle { .. } => "circle",
            Self::Line { .. } => "line",
            Self::Lemniscate { .. } => "lemniscate",
            Self::Helix { .. } => "helix",
        }
    }
}

/// A 1-based line and column in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// Line, 1-based.
    pub line: usize,
    /// Column, 1-based (in characters).
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// The location of byte `offset` of `source`.
pub(crate) fn location_of(source: &str, offset: usize) -> Location {
    let offset = offset.min(source.len());
    let before = source.get(..offset).unwrap_or(source);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before.get(line_start..).map_or(0, |s| s.chars().count()) + 1;
    Location { line, column }
}

/// One step of a key path: a table key or an array index (0-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum KeyStep {
    Key(&'static str),
    Index(usize),
}

/// Finds the line and column of the value at `path` (the deepest step that
/// exists), reparsing `source` with spans.
pub(crate) fn locate(source: &str, path: &[KeyStep]) -> Option<Location> {
    use toml::de::{DeTable, DeValue};
    let root = DeTable::parse(source).ok()?;
    let mut span = None;
    let mut current: Option<&DeValue<'_>> = None;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    for step in path {
        let next = match (step, table, current) {
            (KeyStep::Key(k), Some(t), _) => t
                .iter()
                .find(|(key, _)| key.get_ref().as_ref() == *k)
                .map(|(_, v)| v),
            (KeyStep::Index(i), _, Some(DeValue::Array(items))) => items.get(*i),
            _ => None,
        };
        let Some(value) = next else { break };
        span = Some(value.span());
        current = Some(value.get_ref());
        table = match value.get_ref() {
            DeValue::Table(t) => Some(t),
            _ => None,
        };
    }
    span.map(|s| location_of(source, s.start))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_are_one_based() {
        let src = "a = 1\nb = [1, 2]\n";
        assert_eq!(location_of(src, 0), Location { line: 1, column: 1 });
        assert_eq!(location_of(src, 10), Location { line: 2, column: 5 });
    }

    #[test]
    fn locate_finds_nested_values() {
        let src = "dt = 0.1\n[[agents]]\nstart = [0.0]\n[[agents]]\nstart = [1.0]\npath = { kind = \"circle\", radius = -1.0 }\n";
        let loc = locate(src, &[KeyStep::Key("dt")]).unwrap();
        assert_eq!(loc, Location { line: 1, column: 6 });
        let loc = locate(
            src,
            &[
                KeyStep::Key("agents"),
                KeyStep::Index(1),
                KeyStep::Key("path"),
                KeyStep::Key("radius"),
            ],
        )
        .unwrap();
        assert_eq!(loc.line, 6);
        assert_eq!(locate(src, &[KeyStep::Key("missing")]), None);
    }

    #[test]
    fn numbers_take_scalars_and_lists() {
        #[derive(Deserialize)]
        struct T {
            ke: Numbers,
        }
        let t: T = toml::from_str("ke = 5").unwrap();
        assert_eq!(t.ke, Numbers::Scalar(5.0));
        let t: T = toml::from_str("ke = [1, 2.5]").unwrap();
        assert_eq!(t.ke, Numbers::List(vec![1.0, 2.5]));
        assert!(toml::from_str::<T>("ke = \"x\"").is_err());
    }
}
