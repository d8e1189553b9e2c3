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
    /// `[network]` (SCENARIOS.md "Networks"); absent: the perfect network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkTable>,
    /// `[physics]`: opt-in physics for quadrotors (absent: the model of MATH.md §4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<PhysicsTable>,
    /// `[safety]`: the collision-avoidance layer (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<SafetyTable>,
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
    #[serde(
        default,
        deserialize_with = "agent_pairs",
        skip_serializing_if = "Option::is_none"
    )]
    pub edges: Option<Vec<[usize; 2]>>,
    /// Directed arcs `[i, j]`: i receives from j, 1-based.
    #[serde(
        default,
        deserialize_with = "agent_pairs",
        skip_serializing_if = "Option::is_none"
    )]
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

/// `[physics]`: every key optional; quadrotors only.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsTable {
    /// Linear drag per body axis (N·s/m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drag_linear: Option<Vec<f64>>,
    /// Quadratic drag per body axis (N·s²/m²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drag_quadratic: Option<Vec<f64>>,
    /// Inertia (kg·m²): `[ixx, iyy, izz]` or the nine entries of `J`, row by row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<Vec<f64>>,
    /// Inner rate-loop bandwidth ω_bw (rad/s); needs `inertia`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_bandwidth: Option<f64>,
    /// Integral gain k_I of the rate loop (1/s², default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_integral: Option<f64>,
    /// Thrust time constant τ_T (s; absent: thrust as commanded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust_lag: Option<f64>,
    /// A ground at altitude 0 (default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground: Option<bool>,
}

/// `[safety]`: the collision-avoidance layer.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyTable {
    /// The safe distance (m, required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d_safe: Option<f64>,
    /// The barrier gain α (1/s, default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    /// The quadrotor correction shaper's rate λ (1/s, default 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// Deadlock-breaking swerve (default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swerve: Option<f64>,
    /// Quadrotors: the rate at which the reference offset returns to the
    /// path (1/s, default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub return_rate: Option<f64>,
    /// Minimum altitude of drones (m; absent: no ground barrier).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_altitude: Option<f64>,
    /// `"filter"` (default: the layer changes the commands) or `"monitor"`
    /// (separation measured and logged, commands untouched).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<SafetyMode>,
}

/// `[safety] mode = …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SafetyMode {
    /// The layer filters the commands (the default).
    #[default]
    Filter,
    /// The layer only measures the separation: the commands are those of the
    /// scenario without `[safety]`, bit for bit.
    Monitor,
}

/// `[network] delay_mode = …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DelayModeKind {
    /// The neighbours' values are delayed.
    Neighbours,
    /// Everyone's values are delayed, the agent's own included.
    Uniform,
}

/// `[network] receive = …`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ReceiveKind {
    /// Use kept messages as they are.
    Hold,
    /// Advance kept `γ` by the kept `γ̇` times its age.
    Extrapolate,
}

/// `[network]`: every key optional (SCENARIOS.md "Networks").
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkTable {
    /// Delay τ (s), a whole multiple of `dt` (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<f64>,
    /// Whose values are delayed (default neighbours).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_mode: Option<DelayModeKind>,
    /// Hold or extrapolate on receipt (default hold).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub receive: Option<ReceiveKind>,
    /// Loss probability per message and link (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// Seed of the loss draws (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Event-triggered sending (absent: every step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<EventsTable>,
    /// Communication range (m; absent: unlimited).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
    /// `[[network.switch]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub switch: Vec<SwitchTable>,
    /// `[[network.leave]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leave: Vec<PresenceTable>,
    /// `[[network.join]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub join: Vec<PresenceTable>,
}

/// `events = { c0 = …, c1 = …, alpha = … }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EventsTable {
    /// Threshold floor.
    pub c0: f64,
    /// Initial excess of the threshold.
    pub c1: f64,
    /// Decay rate of the excess (1/s).
    pub alpha: f64,
}

/// One `[[network.switch]]`: from `at` on, this graph (one source, as in `[formation]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SwitchTable {
    /// Time of the switch (s).
    pub at: f64,
    /// Named topology.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph: Option<String>,
    /// Undirected edges, 1-based.
    #[serde(
        default,
        deserialize_with = "agent_pairs",
        skip_serializing_if = "Option::is_none"
    )]
    pub edges: Option<Vec<[usize; 2]>>,
    /// Directed arcs `[i, j]`: i receives from j, 1-based.
    #[serde(
        default,
        deserialize_with = "agent_pairs",
        skip_serializing_if = "Option::is_none"
    )]
    pub arcs: Option<Vec<[usize; 2]>>,
    /// Dense adjacency, row i = whom agent i receives from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adjacency: Option<Vec<Vec<f64>>>,
}

/// One `[[network.leave]]` or `[[network.join]]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PresenceTable {
    /// The agent, 1-based.
    #[serde(deserialize_with = "agent_number")]
    pub agent: usize,
    /// From when (s).
    pub at: f64,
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
///
/// Read through a flat table of every path key (so that the parser reports a
/// wrong type at the value itself, not at the whole inline table) and then
/// checked against the keys of its kind.
#[derive(Debug, Clone, PartialEq, Serialize)]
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

/// The `kind` of a path table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum PathKind {
    Circle,
    Line,
    Lemniscate,
    Helix,
}

/// Every key any path kind has, read with the values' own spans (so that a
/// wrong type is reported at the value, not at the whole inline table);
/// [`PathTable`]'s deserializer then checks them against the kind.
#[derive(Default)]
struct RawPath {
    kind: Option<PathKind>,
    center: Option<Vec<f64>>,
    radius: Option<f64>,
    scale: Option<f64>,
    phase: Option<f64>,
    direction: Option<Vec<f64>>,
    a: Option<f64>,
    climb: Option<f64>,
    /// The first key that no path kind has.
    unknown: Option<String>,
}

impl<'de> Deserialize<'de> for RawPath {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawPath;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "a path table { kind = \"circle\" | \"line\" | \"lemniscate\" | \"helix\", … }",
                )
            }
            fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<RawPath, A::Error> {
                let mut raw = RawPath::default();
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "kind" => raw.kind = Some(map.next_value()?),
                        "center" => raw.center = Some(map.next_value()?),
                        "radius" => raw.radius = Some(map.next_value()?),
                        "scale" => raw.scale = Some(map.next_value()?),
                        "phase" => raw.phase = Some(map.next_value()?),
                        "direction" => raw.direction = Some(map.next_value()?),
                        "a" => raw.a = Some(map.next_value()?),
                        "climb" => raw.climb = Some(map.next_value()?),
                        _ => {
                            map.next_value::<de::IgnoredAny>()?;
                            raw.unknown.get_or_insert(key);
                        }
                    }
                }
                Ok(raw)
            }
        }
        deserializer.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for PathTable {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let raw = RawPath::deserialize(deserializer)?;
        let kind = raw.kind.ok_or_else(|| de::Error::missing_field("kind"))?;
        let (name, allowed): (&str, &[&str]) = match kind {
            PathKind::Circle => ("circle", &["kind", "center", "radius", "scale", "phase"]),
            PathKind::Line => ("line", &["kind", "center", "direction"]),
            PathKind::Lemniscate => ("lemniscate", &["kind", "center", "a", "scale", "phase"]),
            PathKind::Helix => (
                "helix",
                &["kind", "center", "radius", "scale", "climb", "phase"],
            ),
        };
        let given = [
            ("center", raw.center.is_some()),
            ("radius", raw.radius.is_some()),
            ("scale", raw.scale.is_some()),
            ("phase", raw.phase.is_some()),
            ("direction", raw.direction.is_some()),
            ("a", raw.a.is_some()),
            ("climb", raw.climb.is_some()),
        ];
        let foreign = raw.unknown.as_deref().or_else(|| {
            given
                .iter()
                .find(|(key, set)| *set && !allowed.contains(key))
                .map(|(key, _)| *key)
        });
        if let Some(key) = foreign {
            // Worded like serde's message, so that the key is found for the message.
            return Err(de::Error::custom(format_args!(
                "unknown field `{key}` for kind = \"{name}\", expected one of {}",
                allowed
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        fn need<T, E: de::Error>(value: Option<T>, key: &'static str) -> Result<T, E> {
            value.ok_or_else(|| E::missing_field(key))
        }
        Ok(match kind {
            PathKind::Circle => Self::Circle {
                center: need(raw.center, "center")?,
                radius: need(raw.radius, "radius")?,
                scale: need(raw.scale, "scale")?,
                phase: raw.phase,
            },
            PathKind::Line => Self::Line {
                center: need(raw.center, "center")?,
                direction: need(raw.direction, "direction")?,
            },
            PathKind::Lemniscate => Self::Lemniscate {
                center: need(raw.center, "center")?,
                a: need(raw.a, "a")?,
                scale: need(raw.scale, "scale")?,
                phase: raw.phase,
            },
            PathKind::Helix => Self::Helix {
                center: need(raw.center, "center")?,
                radius: need(raw.radius, "radius")?,
                scale: need(raw.scale, "scale")?,
                climb: need(raw.climb, "climb")?,
                phase: raw.phase,
            },
        })
    }
}

/// A 1-based agent number as written in `edges` and `arcs` (range-checked
/// against the number of agents later, where that is known).
struct AgentNumber(usize);

impl<'de> Deserialize<'de> for AgentNumber {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = AgentNumber;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an agent number (an integer, agents are numbered from 1)")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<AgentNumber, E> {
                usize::try_from(v)
                    .map(AgentNumber)
                    .map_err(|_| E::invalid_value(de::Unexpected::Unsigned(v), &self))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<AgentNumber, E> {
                u64::try_from(v)
                    .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
                    .and_then(|v| self.visit_u64(v))
            }
        }
        deserializer.deserialize_any(V)
    }
}

/// `agent = …` of `[[network.leave]]` / `[[network.join]]`.
fn agent_number<'de, D: Deserializer<'de>>(deserializer: D) -> Result<usize, D::Error> {
    AgentNumber::deserialize(deserializer).map(|a| a.0)
}

/// `[i, j]`: exactly two agent numbers.
struct AgentPair([usize; 2]);

impl<'de> Deserialize<'de> for AgentPair {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = AgentPair;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a pair of agent numbers [i, j]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<AgentPair, A::Error> {
                let i = seq.next_element::<AgentNumber>()?;
                let j = match i {
                    Some(_) => seq.next_element::<AgentNumber>()?,
                    None => None,
                };
                let got = usize::from(i.is_some()) + usize::from(j.is_some());
                let (Some(i), Some(j)) = (i, j) else {
                    return Err(de::Error::invalid_length(got, &self));
                };
                let mut got = 2;
                while seq.next_element::<de::IgnoredAny>()?.is_some() {
                    got += 1;
                }
                if got != 2 {
                    return Err(de::Error::invalid_length(got, &self));
                }
                Ok(AgentPair([i.0, j.0]))
            }
        }
        deserializer.deserialize_seq(V)
    }
}

/// `edges`/`arcs`: a list of agent pairs, each exactly two agent numbers
/// (`[usize; 2]` alone would silently drop a third entry).
fn agent_pairs<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<Vec<[usize; 2]>>, D::Error> {
    let pairs = Vec::<AgentPair>::deserialize(deserializer)?;
    Ok(Some(pairs.into_iter().map(|p| p.0).collect()))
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
    /// A table key.
    Key(&'static str),
    /// An array index, shown in the key (`controller.epsilon[0]`; agent tables
    /// are shown from 1, `agents[2]`).
    Index(usize),
    /// An array index that only locates the value and is not shown in the key
    /// (the offending pair of `formation.edges`, whose agent numbers say more
    /// than its position).
    At(usize),
}

/// The key of `path` as shown in messages: `agents[3].path.radius` (agent
/// tables counted from 1, like agents), `controller.epsilon[0]` (vector
/// entries from 0).
pub(crate) fn key_string(path: &[KeyStep]) -> String {
    let mut out = String::new();
    let mut previous: Option<&str> = None;
    for step in path {
        match step {
            KeyStep::Key(k) => push_key(&mut out, k),
            KeyStep::Index(i) => push_index(&mut out, previous, *i),
            KeyStep::At(_) => {}
        }
        previous = match step {
            KeyStep::Key(k) => Some(k),
            _ => None,
        };
    }
    out
}

fn push_key(out: &mut String, key: &str) {
    if !out.is_empty() {
        out.push('.');
    }
    out.push_str(key);
}

fn push_index(out: &mut String, previous: Option<&str>, i: usize) {
    use fmt::Write;
    // Agent tables are numbered like agents (from 1); vector entries from 0.
    let shown = if previous == Some("agents") && !out.contains('.') {
        i + 1
    } else {
        i
    };
    let _ = write!(out, "[{shown}]");
}

/// Finds the line and column of the value at `path` (the deepest step that
/// exists), reparsing `source` with spans. Only called on the error path: it
/// costs a parse of the whole file.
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
            (KeyStep::Index(i) | KeyStep::At(i), _, Some(DeValue::Array(items))) => items.get(*i),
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

/// A parser error of a scenario file, made readable: the key it is about
/// (where one can be found), its line and column, and the reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ParseProblem {
    pub(crate) key: Option<String>,
    pub(crate) location: Option<Location>,
    pub(crate) message: String,
}

/// One step of a key path found in the file itself.
#[derive(Debug, Clone, Copy)]
enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

type Span = std::ops::Range<usize>;
type Node<'i> = toml::Spanned<toml::de::DeValue<'i>>;

fn contains(span: &Span, at: usize) -> bool {
    span.start <= at && at < span.end
}

/// The deepest entry of `table` whose key or value holds byte `at`.
fn table_path_at<'a>(table: &'a toml::de::DeTable<'_>, at: usize, out: &mut Vec<Seg<'a>>) -> bool {
    for (key, value) in table.iter() {
        out.push(Seg::Key(key.get_ref().as_ref()));
        if contains(&key.span(), at) || value_path_at(value, at, out) {
            return true;
        }
        out.pop();
    }
    false
}

fn value_path_at<'a>(value: &'a Node<'_>, at: usize, out: &mut Vec<Seg<'a>>) -> bool {
    use toml::de::DeValue;
    // Children first (deeper is better). A `[table]`'s own span is its header
    // only, so its entries are searched whether or not it holds `at`.
    let inner = match value.get_ref() {
        DeValue::Table(t) => table_path_at(t, at, out),
        DeValue::Array(items) => items.iter().enumerate().any(|(i, item)| {
            out.push(Seg::Index(i));
            let found = value_path_at(item, at, out);
            if !found {
                out.pop();
            }
            found
        }),
        _ => false,
    };
    inner || contains(&value.span(), at)
}

/// The table whose span is exactly `span` (where the parser reports a key
/// missing from it).
fn table_path_with_span<'a>(
    table: &'a toml::de::DeTable<'_>,
    span: &Span,
    out: &mut Vec<Seg<'a>>,
) -> bool {
    for (key, value) in table.iter() {
        out.push(Seg::Key(key.get_ref().as_ref()));
        if value_path_with_span(value, span, out) {
            return true;
        }
        out.pop();
    }
    false
}

fn value_path_with_span<'a>(value: &'a Node<'_>, span: &Span, out: &mut Vec<Seg<'a>>) -> bool {
    use toml::de::DeValue;
    match value.get_ref() {
        DeValue::Table(t) => value.span() == *span || table_path_with_span(t, span, out),
        DeValue::Array(items) => items.iter().enumerate().any(|(i, item)| {
            out.push(Seg::Index(i));
            let found = value_path_with_span(item, span, out);
            if !found {
                out.pop();
            }
            found
        }),
        _ => false,
    }
}

/// The value reached by `path` from `root` (`None` for the root itself or a
/// path that does not exist).
fn node_at<'a, 'i>(root: &'a toml::de::DeTable<'i>, path: &[Seg<'_>]) -> Option<&'a Node<'i>> {
    use toml::de::DeValue;
    let mut current: Option<&'a Node<'i>> = None;
    for seg in path {
        current = Some(match (seg, current.map(|c| c.get_ref())) {
            (Seg::Key(k), None) => find_key(root, k)?,
            (Seg::Key(k), Some(DeValue::Table(t))) => find_key(t, k)?,
            (Seg::Index(i), Some(DeValue::Array(items))) => items.get(*i)?,
            _ => return None,
        });
    }
    current
}

fn find_key<'a, 'i>(table: &'a toml::de::DeTable<'i>, key: &str) -> Option<&'a Node<'i>> {
    table
        .iter()
        .find(|(k, _)| k.get_ref().as_ref() == key)
        .map(|(_, v)| v)
}

/// The table reached by `path` from `root`.
fn table_at<'a, 'i>(
    root: &'a toml::de::DeTable<'i>,
    path: &[Seg<'_>],
) -> Option<&'a toml::de::DeTable<'i>> {
    if path.is_empty() {
        return Some(root);
    }
    match node_at(root, path)?.get_ref() {
        toml::de::DeValue::Table(t) => Some(t),
        _ => None,
    }
}

/// The key named in a serde message that starts with `prefix` and a backquoted key.
fn field_in<'m>(message: &'m str, prefix: &str) -> Option<(&'m str, &'m str)> {
    let rest = message.strip_prefix(prefix)?.strip_prefix('`')?;
    let (field, rest) = rest.split_once('`')?;
    Some((field, rest))
}

/// The parser's message in the words of a scenario file ("key", "number",
/// "array") rather than serde's ("field", "f64", "sequence").
fn reword(message: &str) -> String {
    if let Some((_, rest)) = field_in(message, "missing field ") {
        return format!("is required but missing{rest}");
    }
    if let Some((_, rest)) = field_in(message, "unknown field ") {
        return format!("unknown key{rest}");
    }
    if let Some((value, rest)) = field_in(message, "unknown variant ") {
        return format!("unknown value \"{value}\"{rest}");
    }
    let mut out = message.to_owned();
    if let Some(rest) = message.strip_prefix("invalid length ")
        && let Some((n, rest)) = rest.split_once(',')
    {
        let entries = if n == "1" { "entry" } else { "entries" };
        out = format!("has {n} {entries},{rest}");
    }
    for (from, to) in [
        ("invalid type: sequence,", "invalid type: array,"),
        ("invalid type: map,", "invalid type: table,"),
    ] {
        if let Some(rest) = out.strip_prefix(from) {
            out = format!("{to}{rest}");
        }
    }
    for (from, to) in [
        ("expected f64", "expected a number"),
        ("expected usize", "expected a non-negative integer"),
        ("expected u64", "expected a non-negative integer"),
        ("expected a sequence", "expected an array"),
        ("expected a borrowed string", "expected a string"),
    ] {
        if let Some(head) = out.strip_suffix(from) {
            out = format!("{head}{to}");
        }
    }
    out
}

fn seg_key(path: &[Seg<'_>]) -> String {
    let mut out = String::new();
    let mut previous: Option<&str> = None;
    for seg in path {
        match seg {
            Seg::Key(k) => push_key(&mut out, k),
            Seg::Index(i) => push_index(&mut out, previous, *i),
        }
        previous = match seg {
            Seg::Key(k) => Some(k),
            Seg::Index(_) => None,
        };
    }
    out
}

/// Explains a parser error: a syntax error keeps the parser's location; a
/// schema error (unknown or missing key, wrong type) also gets the key it is
/// about, found by reparsing the file with spans. Only called on the error
/// path.
pub(crate) fn parse_problem(source: &str, span: Option<Span>, message: &str) -> ParseProblem {
    use toml::de::DeTable;
    let message = message.trim_end();
    let at = |offset: usize| Some(location_of(source, offset));
    let root = match DeTable::parse(source) {
        Ok(root) => root,
        Err(_) => {
            // The parser's "duplicate key" does not say which: its span does.
            let named = match span.as_ref().and_then(|s| source.get(s.clone())) {
                Some(text) if message == "duplicate key" && !text.contains('\n') => {
                    format!("{message} `{text}`")
                }
                _ => message.to_owned(),
            };
            return ParseProblem {
                key: None,
                location: span.and_then(|s| at(s.start)),
                message: format!("not valid TOML: {named}"),
            };
        }
    };
    let root = root.get_ref();
    let Some(span) = span else {
        return ParseProblem {
            key: None,
            location: None,
            message: reword(message),
        };
    };
    let missing = field_in(message, "missing field ").map(|(f, _)| f);
    let unknown = field_in(message, "unknown field ").map(|(f, _)| f);
    let mut path = Vec::new();
    let mut location = at(span.start);
    if let Some(field) = missing {
        // Reported at the table the key is missing from: the header of a
        // `[table]`, an inline table, or the whole file.
        if !table_path_with_span(root, &span, &mut path) {
            path.clear();
            location = None;
        }
        path.push(Seg::Key(field));
    } else {
        table_path_at(root, span.start, &mut path);
        if let Some(field) = unknown
            && !matches!(path.last(), Some(Seg::Key(k)) if *k == field)
        {
            // Reported at the enclosing table (a path checked after reading):
            // point at the key itself.
            if let Some((key, _)) = table_at(root, &path)
                .and_then(|t| t.iter().find(|(key, _)| key.get_ref().as_ref() == field))
            {
                location = at(key.span().start);
            }
            path.push(Seg::Key(field));
        }
    }
    let message = match node_at(root, &path) {
        // toml's words for a non-string where a name (`vehicle`, `kind`, …) is expected.
        Some(node) if message == "wanted string or table" => {
            format!(
                "invalid type: {}, expected a string",
                node.get_ref().type_str()
            )
        }
        _ => reword(message),
    };
    ParseProblem {
        key: (!path.is_empty()).then(|| seg_key(&path)),
        location,
        message,
    }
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
