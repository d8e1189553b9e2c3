//! Validated scenarios: built from files or directly in Rust.

use crate::error::{Invalid, ScenarioError, SimError};
use crate::file::{
    self, AgentTable, ControllerTable, KeyStep, Numbers, PathTable, ScenarioFile, TimingKind,
    VehicleKind, WeightsKind,
};
use flock_control::{
    ControlError, Path2, Path3, QuadrotorController, QuadrotorGains, Timing, UnicycleController,
    UnicycleGains,
};
use flock_dynamics::{Quadrotor, QuadrotorLimits, QuadrotorState, UnicycleLimits, UnicycleState};
use flock_graph::{Graph, GraphSpec, Weighting};
use nalgebra::{Vector2, Vector3};
use std::path::Path;

/// Default seconds between logged rows.
pub const DEFAULT_LOG_INTERVAL: f64 = 0.1;
/// Default formation speed `v_f`.
pub const DEFAULT_SPEED: f64 = 1.0;
/// Default gravity (m/s²).
pub const DEFAULT_GRAVITY: f64 = 9.81;

/// One agent of a vehicle fleet: its start, `γ(0)` and path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agent<S, P> {
    /// Initial vehicle state.
    pub start: S,
    /// Initial path parameter `γ(0)`.
    pub gamma0: f64,
    /// The path it follows.
    pub path: P,
}

/// The vehicles of a scenario, with what their kind needs.
#[derive(Debug, Clone, PartialEq)]
pub enum Fleet {
    /// Single integrators `ẋ = u` running the agreement protocol; the initial states.
    Integrator(Vec<f64>),
    /// Unicycles under the law of MATH.md §3.
    Unicycle {
        /// Controller gains (shared by all agents).
        gains: UnicycleGains,
        /// Input limits.
        limits: UnicycleLimits,
        /// The agents.
        agents: Vec<Agent<UnicycleState, Path2>>,
    },
    /// Quadrotors under the law of MATH.md §4.
    Quadrotor {
        /// Controller gains (shared by all agents).
        gains: QuadrotorGains,
        /// Vehicle parameters.
        model: Quadrotor,
        /// Input limits.
        limits: QuadrotorLimits,
        /// The agents.
        agents: Vec<Agent<QuadrotorState, Path3>>,
    },
}

impl Fleet {
    /// Number of agents.
    pub fn len(&self) -> usize {
        match self {
            Self::Integrator(x) => x.len(),
            Self::Unicycle { agents, .. } => agents.len(),
            Self::Quadrotor { agents, .. } => agents.len(),
        }
    }

    /// Whether there are no agents.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The vehicle kind.
    pub fn kind(&self) -> VehicleKind {
        match self {
            Self::Integrator(_) => VehicleKind::Integrator,
            Self::Unicycle { .. } => VehicleKind::Unicycle,
            Self::Quadrotor { .. } => VehicleKind::Quadrotor,
        }
    }
}

/// The communication graph of a formation and how its weights are made.
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    /// The adjacency (who receives from whom).
    pub graph: Graph,
    /// Degree or unit weights.
    pub weighting: Weighting,
    /// The overall gain `k_c`.
    pub gain: f64,
}

impl Formation {
    /// The weights actually used, `W = k_c · w` (MATH.md §1).
    ///
    /// # Errors
    /// [`Invalid::Graph`] for a non-positive or non-finite gain.
    pub fn weights(&self) -> Result<Graph, Invalid> {
        Ok(self.graph.weighted(self.weighting, self.gain)?)
    }
}

/// A validated scenario (SCENARIOS.md), ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Result folder name.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// Step `dt` (s).
    pub dt: f64,
    /// Number of steps `N = round(duration / dt)`.
    pub steps: usize,
    /// Rows are logged every `log_every` steps (and at step `N`).
    pub log_every: usize,
    /// How the virtual targets move.
    pub timing: Timing,
    /// Formation speed `v_f`.
    pub speed: f64,
    /// The communication graph (absent: every agent on its own).
    pub formation: Option<Formation>,
    /// The vehicles.
    pub fleet: Fleet,
}

/// Steps for a duration: `round(value / dt)`, accepted within `1e-9` relative.
fn whole_steps(value: f64, dt: f64) -> Result<usize, Invalid> {
    if !value.is_finite() || value <= 0.0 {
        return Err(Invalid::NotPositive { value });
    }
    let n = (value / dt).round();
    if n < 1.0 || (n * dt - value).abs() > 1e-9 * value || n > 1e15 {
        return Err(Invalid::NotMultipleOfDt { value, dt });
    }
    Ok(n as usize)
}

fn positive(value: f64) -> Result<f64, Invalid> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Invalid::NotPositive { value })
    }
}

fn finite(value: f64) -> Result<f64, Invalid> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Invalid::NotFinite { value })
    }
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name.len() <= 200
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

impl Scenario {
    /// A scenario with the defaults of SCENARIOS.md (path-following timing,
    /// speed 1, rows every 0.1 s, no formation).
    ///
    /// # Errors
    /// [`SimError::Invalid`] for a bad name, `dt` or `duration`.
    pub fn new(
        name: impl Into<String>,
        dt: f64,
        duration: f64,
        fleet: Fleet,
    ) -> Result<Self, SimError> {
        let dt = positive(dt).map_err(|reason| SimError::Invalid {
            key: "dt".into(),
            reason,
        })?;
        let steps = whole_steps(duration, dt).map_err(|reason| SimError::Invalid {
            key: "duration".into(),
            reason,
        })?;
        let log_every = whole_steps(DEFAULT_LOG_INTERVAL, dt).unwrap_or(1);
        let scenario = Self {
            name: name.into(),
            description: None,
            dt,
            steps,
            log_every,
            timing: Timing::PathFollowing,
            speed: DEFAULT_SPEED,
            formation: None,
            fleet,
        };
        scenario.check()?;
        Ok(scenario)
    }

    /// Sets the seconds between logged rows (a whole multiple of `dt`).
    ///
    /// # Errors
    /// [`SimError::Invalid`] if it is not a positive multiple of `dt`.
    pub fn with_log_interval(mut self, seconds: f64) -> Result<Self, SimError> {
        self.log_every = whole_steps(seconds, self.dt).map_err(|reason| SimError::Invalid {
            key: "log_interval".into(),
            reason,
        })?;
        Ok(self)
    }

    /// Sets the formation (graph, weights, gain).
    pub fn with_formation(mut self, formation: Formation) -> Self {
        self.formation = Some(formation);
        self
    }

    /// Sets the formation speed `v_f`.
    pub fn with_speed(mut self, speed: f64) -> Self {
        self.speed = speed;
        self
    }

    /// Sets the timing.
    pub fn with_timing(mut self, timing: Timing) -> Self {
        self.timing = timing;
        self
    }

    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.fleet.len()
    }

    /// The simulated duration `N · dt`.
    pub fn duration(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// Checks the conditions that the Rust types do not enforce by
    /// construction (the simulator calls it before running).
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the key as in a scenario file.
    pub fn check(&self) -> Result<(), SimError> {
        let fail = |key: &str, reason: Invalid| {
            Err(SimError::Invalid {
                key: key.into(),
                reason,
            })
        };
        if !valid_name(&self.name) {
            return fail(
                "name",
                Invalid::BadName {
                    name: self.name.clone(),
                },
            );
        }
        if let Err(reason) = positive(self.dt) {
            return fail("dt", reason);
        }
        if self.steps == 0 {
            return fail("duration", Invalid::NotPositive { value: 0.0 });
        }
        if self.log_every == 0 {
            return fail("log_interval", Invalid::NotPositive { value: 0.0 });
        }
        if let Err(reason) = finite(self.speed) {
            return fail("speed", reason);
        }
        if self.fleet.is_empty() {
            return fail("agents", Invalid::NoAgents);
        }
        if let Some(formation) = &self.formation {
            if self.timing == Timing::Tracking && self.fleet.kind() != VehicleKind::Integrator {
                return fail("formation", Invalid::FormationInTracking);
            }
            if formation.graph.agents() != self.agents() {
                return fail(
                    "formation",
                    Invalid::GraphSize {
                        graph: formation.graph.agents(),
                        agents: self.agents(),
                    },
                );
            }
            if let Err(reason) = formation.weights() {
                return fail("formation.gain", reason);
            }
        }
        match &self.fleet {
            Fleet::Integrator(x) => {
                for (i, xi) in x.iter().enumerate() {
                    if let Err(reason) = finite(*xi) {
                        return fail(&format!("agents[{}].start", i + 1), reason);
                    }
                }
            }
            Fleet::Unicycle {
                gains,
                limits,
                agents,
            } => {
                UnicycleController::new(*gains, self.timing).map_err(|e| SimError::Invalid {
                    key: control_key("controller", &e),
                    reason: e.into(),
                })?;
                limits.validate().map_err(|e| SimError::Invalid {
                    key: "limits".into(),
                    reason: e.into(),
                })?;
                for (i, a) in agents.iter().enumerate() {
                    if !a.start.is_finite() {
                        return fail(
                            &format!("agents[{}].start", i + 1),
                            Invalid::NotFinite { value: f64::NAN },
                        );
                    }
                    if let Err(reason) = finite(a.gamma0) {
                        return fail(&format!("agents[{}].gamma0", i + 1), reason);
                    }
                }
            }
            Fleet::Quadrotor {
                gains,
                model,
                limits,
                agents,
            } => {
                QuadrotorController::new(*gains, model.mass(), model.gravity(), self.timing)
                    .map_err(|e| SimError::Invalid {
                        key: control_key("controller", &e),
                        reason: e.into(),
                    })?;
                limits.validate().map_err(|e| SimError::Invalid {
                    key: "limits".into(),
                    reason: e.into(),
                })?;
                for (i, a) in agents.iter().enumerate() {
                    if !a.start.is_finite() {
                        return fail(
                            &format!("agents[{}].start", i + 1),
                            Invalid::NotFinite { value: f64::NAN },
                        );
                    }
                    if let Err(reason) = finite(a.gamma0) {
                        return fail(&format!("agents[{}].gamma0", i + 1), reason);
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads and validates a scenario file.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the file, the key and the reason.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let source = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_toml(&source, &file)
    }

    /// Parses and validates scenario text; `file` names it in messages.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the file, the key and the reason.
    pub fn from_toml(source: &str, file: &str) -> Result<Self, ScenarioError> {
        let parsed: ScenarioFile = toml::from_str(source).map_err(|e| ScenarioError::Parse {
            file: file.to_owned(),
            location: e.span().map(|s| file::location_of(source, s.start)),
            message: e.message().trim_end().to_owned(),
        })?;
        Self::from_parsed(&parsed).map_err(|(path, reason)| ScenarioError::Invalid {
            file: file.to_owned(),
            key: key_string(&path),
            location: file::locate(source, &path),
            reason,
        })
    }

    /// Validates a parsed file. The error carries the key path of the offending value.
    pub(crate) fn from_parsed(f: &ScenarioFile) -> Result<Self, (Vec<KeyStep>, Invalid)> {
        use KeyStep::{Index, Key};
        let top = |k: &'static str| vec![Key(k)];
        if !valid_name(&f.name) {
            return Err((
                top("name"),
                Invalid::BadName {
                    name: f.name.clone(),
                },
            ));
        }
        let dt = positive(f.dt).map_err(|r| (top("dt"), r))?;
        let steps = whole_steps(f.duration, dt).map_err(|r| (top("duration"), r))?;
        let log_every = whole_steps(f.log_interval.unwrap_or(DEFAULT_LOG_INTERVAL), dt)
            .map_err(|r| (top("log_interval"), r))?;
        let speed = finite(f.speed.unwrap_or(DEFAULT_SPEED)).map_err(|r| (top("speed"), r))?;
        let timing = match f.timing.unwrap_or(TimingKind::PathFollowing) {
            TimingKind::PathFollowing => Timing::PathFollowing,
            TimingKind::Tracking => Timing::Tracking,
        };
        if f.agents.is_empty() {
            return Err((top("agents"), Invalid::NoAgents));
        }
        let n = f.agents.len();
        let vehicle = f.vehicle.name();

        let formation = match &f.formation {
            None => None,
            Some(table) => {
                if timing == Timing::Tracking && f.vehicle != VehicleKind::Integrator {
                    return Err((top("formation"), Invalid::FormationInTracking));
                }
                let gain = positive(table.gain.unwrap_or(1.0))
                    .map_err(|r| (vec![Key("formation"), Key("gain")], r))?;
                let weighting = match table.weights.unwrap_or(WeightsKind::Degree) {
                    WeightsKind::Degree => Weighting::Degree,
                    WeightsKind::Unit => Weighting::Unit,
                };
                let spec = GraphSpec {
                    graph: table.graph.clone(),
                    edges: table.edges.clone(),
                    arcs: table.arcs.clone(),
                    adjacency: table.adjacency.clone(),
                };
                let source_key = if table.graph.is_some() {
                    "graph"
                } else if table.edges.is_some() {
                    "edges"
                } else if table.arcs.is_some() {
                    "arcs"
                } else {
                    "adjacency"
                };
                let graph = spec.build(n).map_err(|e| {
                    let path = match e {
                        flock_graph::GraphError::NoSource => top("formation"),
                        flock_graph::GraphError::MultipleSources { .. } => top("formation"),
                        _ => vec![Key("formation"), Key(source_key)],
                    };
                    (path, Invalid::Graph(e))
                })?;
                Some(Formation {
                    graph,
                    weighting,
                    gain,
                })
            }
        };

        let empty = ControllerTable::default();
        let controller = f.controller.as_ref();
        let ctl = controller.unwrap_or(&empty);
        let limits = f.limits.clone().unwrap_or_default();
        let params = f.vehicle_params.clone().unwrap_or_default();
        let ctl_key = |k: &'static str| vec![Key("controller"), Key(k)];
        let not_for = |path: Vec<KeyStep>| (path, Invalid::NotForVehicle { vehicle });

        // Keys that belong to another vehicle are errors, not silently ignored.
        let foreign: &[(&'static str, bool, &'static str)] = &[
            ("kphi", ctl.kphi.is_some(), "controller"),
            ("kpsi", ctl.kpsi.is_some(), "controller"),
            ("delta", ctl.delta.is_some(), "controller"),
            ("yaw", ctl.yaw.is_some(), "controller"),
            ("epsilon", ctl.epsilon.is_some(), "controller"),
            ("speed", limits.speed.is_some(), "limits"),
            ("turn_rate", limits.turn_rate.is_some(), "limits"),
            ("thrust", limits.thrust.is_some(), "limits"),
            ("rates", limits.rates.is_some(), "limits"),
            ("mass", params.mass.is_some(), "vehicle_params"),
            ("gravity", params.gravity.is_some(), "vehicle_params"),
        ];
        let allowed: &[&str] = match f.vehicle {
            VehicleKind::Integrator => &[],
            VehicleKind::Unicycle => &["epsilon", "speed", "turn_rate"],
            VehicleKind::Quadrotor => &[
                "kphi", "kpsi", "delta", "yaw", "thrust", "rates", "mass", "gravity",
            ],
        };
        for &(key, set, table) in foreign {
            if set && !allowed.contains(&key) {
                return Err(not_for(vec![Key(table), Key(key)]));
            }
        }
        if f.vehicle == VehicleKind::Integrator && (ctl.ke.is_some() || ctl.kgamma.is_some()) {
            let key = if ctl.ke.is_some() { "ke" } else { "kgamma" };
            return Err(not_for(ctl_key(key)));
        }

        let agent_key = |i: usize, k: &'static str| vec![Key("agents"), Index(i), Key(k)];
        let gamma0 = |i: usize, a: &AgentTable| -> Result<f64, (Vec<KeyStep>, Invalid)> {
            finite(a.gamma0.unwrap_or(0.0)).map_err(|r| (agent_key(i, "gamma0"), r))
        };
        let finite_all =
            |values: &[f64], path: Vec<KeyStep>| -> Result<(), (Vec<KeyStep>, Invalid)> {
                for (j, v) in values.iter().enumerate() {
                    if let Err(r) = finite(*v) {
                        let mut p = path.clone();
                        p.push(Index(j));
                        return Err((p, r));
                    }
                }
                Ok(())
            };
        let kgamma = |required: bool| -> Result<f64, (Vec<KeyStep>, Invalid)> {
            match (ctl.kgamma, timing) {
                (Some(k), _) => Ok(k),
                (None, Timing::Tracking) => Ok(0.0),
                (None, Timing::PathFollowing) if required => Err((
                    ctl_key("kgamma"),
                    Invalid::Missing {
                        context: "timing = \"path-following\"",
                    },
                )),
                (None, Timing::PathFollowing) => Ok(0.0),
            }
        };

        let fleet = match f.vehicle {
            VehicleKind::Integrator => {
                let mut x = Vec::with_capacity(n);
                for (i, a) in f.agents.iter().enumerate() {
                    if a.path.is_some() {
                        return Err(not_for(agent_key(i, "path")));
                    }
                    if a.gamma0.is_some() {
                        return Err(not_for(agent_key(i, "gamma0")));
                    }
                    if a.start.len() != 1 {
                        return Err((
                            agent_key(i, "start"),
                            Invalid::WrongLength {
                                expected: "1",
                                got: a.start.len(),
                            },
                        ));
                    }
                    finite_all(&a.start, agent_key(i, "start"))?;
                    x.push(a.start[0]);
                }
                Fleet::Integrator(x)
            }
            VehicleKind::Unicycle => {
                let missing = |k| {
                    (
                        ctl_key(k),
                        Invalid::Missing {
                            context: "vehicle = \"unicycle\"",
                        },
                    )
                };
                if controller.is_none() {
                    return Err((
                        top("controller"),
                        Invalid::Missing {
                            context: "vehicle = \"unicycle\"",
                        },
                    ));
                }
                let ke = match &ctl.ke {
                    None => return Err(missing("ke")),
                    Some(Numbers::Scalar(k)) => [*k, *k],
                    Some(Numbers::List(v)) if v.len() == 2 => [v[0], v[1]],
                    Some(Numbers::List(v)) => {
                        return Err((
                            ctl_key("ke"),
                            Invalid::WrongLength {
                                expected: "1 or 2",
                                got: v.len(),
                            },
                        ));
                    }
                };
                let epsilon = match &ctl.epsilon {
                    None => return Err(missing("epsilon")),
                    Some(v) if v.len() == 2 => [v[0], v[1]],
                    Some(v) => {
                        return Err((
                            ctl_key("epsilon"),
                            Invalid::WrongLength {
                                expected: "2",
                                got: v.len(),
                            },
                        ));
                    }
                };
                let gains = UnicycleGains {
                    ke,
                    kgamma: kgamma(true)?,
                    epsilon,
                };
                UnicycleController::new(gains, timing)
                    .map_err(|e| (control_path("controller", &e), e.into()))?;
                let lim = UnicycleLimits::new(limits.speed, limits.turn_rate).map_err(|e| {
                    let key = if limits.speed.is_some_and(|s| !(s.is_finite() && s > 0.0)) {
                        "speed"
                    } else {
                        "turn_rate"
                    };
                    (vec![Key("limits"), Key(key)], Invalid::Dynamics(e))
                })?;
                let mut agents = Vec::with_capacity(n);
                for (i, a) in f.agents.iter().enumerate() {
                    if a.start.len() != 3 {
                        return Err((
                            agent_key(i, "start"),
                            Invalid::WrongLength {
                                expected: "3",
                                got: a.start.len(),
                            },
                        ));
                    }
                    finite_all(&a.start, agent_key(i, "start"))?;
                    let start = UnicycleState {
                        x: a.start[0],
                        y: a.start[1],
                        theta: a.start[2],
                    };
                    let path = path2(a.path.as_ref(), i)?;
                    agents.push(Agent {
                        start,
                        gamma0: gamma0(i, a)?,
                        path,
                    });
                }
                Fleet::Unicycle {
                    gains,
                    limits: lim,
                    agents,
                }
            }
            VehicleKind::Quadrotor => {
                let missing = |k| {
                    (
                        ctl_key(k),
                        Invalid::Missing {
                            context: "vehicle = \"quadrotor\"",
                        },
                    )
                };
                if controller.is_none() {
                    return Err((
                        top("controller"),
                        Invalid::Missing {
                            context: "vehicle = \"quadrotor\"",
                        },
                    ));
                }
                let ke = match &ctl.ke {
                    None => return Err(missing("ke")),
                    Some(Numbers::Scalar(k)) => *k,
                    Some(Numbers::List(v)) => {
                        return Err((
                            ctl_key("ke"),
                            Invalid::WrongLength {
                                expected: "1 (a scalar)",
                                got: v.len(),
                            },
                        ));
                    }
                };
                let kphi = ctl.kphi.ok_or_else(|| missing("kphi"))?;
                let kpsi = ctl.kpsi.ok_or_else(|| missing("kpsi"))?;
                let delta = match &ctl.delta {
                    None => return Err(missing("delta")),
                    Some(v) if v.len() == 3 => Vector3::new(v[0], v[1], v[2]),
                    Some(v) => {
                        return Err((
                            ctl_key("delta"),
                            Invalid::WrongLength {
                                expected: "3",
                                got: v.len(),
                            },
                        ));
                    }
                };
                let gains = QuadrotorGains {
                    ke,
                    kphi,
                    kgamma: kgamma(true)?,
                    kpsi,
                    delta,
                    yaw: ctl.yaw.unwrap_or(0.0),
                };
                let pkey = |k| vec![Key("vehicle_params"), Key(k)];
                let mass = params
                    .mass
                    .ok_or((
                        top("vehicle_params"),
                        Invalid::Missing {
                            context: "vehicle = \"quadrotor\" (mass)",
                        },
                    ))
                    .and_then(|m| positive(m).map_err(|r| (pkey("mass"), r)))?;
                let gravity = params.gravity.unwrap_or(DEFAULT_GRAVITY);
                let model = Quadrotor::new(mass, gravity)
                    .map_err(|e| (pkey("gravity"), Invalid::Dynamics(e)))?;
                QuadrotorController::new(gains, mass, gravity, timing)
                    .map_err(|e| (control_path("controller", &e), e.into()))?;
                let lim = quadrotor_limits(&limits)?;
                let mut agents = Vec::with_capacity(n);
                for (i, a) in f.agents.iter().enumerate() {
                    if a.start.len() != 3 && a.start.len() != 4 {
                        return Err((
                            agent_key(i, "start"),
                            Invalid::WrongLength {
                                expected: "3 or 4",
                                got: a.start.len(),
                            },
                        ));
                    }
                    finite_all(&a.start, agent_key(i, "start"))?;
                    let yaw = a.start.get(3).copied().unwrap_or(0.0);
                    let start = QuadrotorState::at_rest(
                        Vector3::new(a.start[0], a.start[1], a.start[2]),
                        yaw,
                    );
                    let path = path3(a.path.as_ref(), i)?;
                    agents.push(Agent {
                        start,
                        gamma0: gamma0(i, a)?,
                        path,
                    });
                }
                Fleet::Quadrotor {
                    gains,
                    model,
                    limits: lim,
                    agents,
                }
            }
        };
        Ok(Self {
            name: f.name.clone(),
            description: f.description.clone(),
            dt,
            steps,
            log_every,
            timing,
            speed,
            formation,
            fleet,
        })
    }
}

fn quadrotor_limits(
    limits: &file::LimitsTable,
) -> Result<QuadrotorLimits, (Vec<KeyStep>, Invalid)> {
    use KeyStep::Key;
    let (thrust_min, thrust_max) = match &limits.thrust {
        None => (0.0, None),
        Some(v) if v.len() == 2 => (v[0], Some(v[1])),
        Some(v) => {
            return Err((
                vec![Key("limits"), Key("thrust")],
                Invalid::WrongLength {
                    expected: "2",
                    got: v.len(),
                },
            ));
        }
    };
    let rates = match &limits.rates {
        None => None,
        Some(Numbers::Scalar(r)) => Some(Vector3::new(*r, *r, *r)),
        Some(Numbers::List(v)) if v.len() == 3 => Some(Vector3::new(v[0], v[1], v[2])),
        Some(Numbers::List(v)) => {
            return Err((
                vec![Key("limits"), Key("rates")],
                Invalid::WrongLength {
                    expected: "1 or 3",
                    got: v.len(),
                },
            ));
        }
    };
    QuadrotorLimits::new(thrust_min, thrust_max, rates).map_err(|e| {
        let key = if matches!(e, flock_dynamics::DynamicsError::InvalidRateLimit { .. }) {
            "rates"
        } else {
            "thrust"
        };
        (vec![Key("limits"), Key(key)], Invalid::Dynamics(e))
    })
}

/// The key of a control error inside `table` (`controller.ke[1]`, `agents[2].path.radius`).
fn control_key(table: &str, e: &ControlError) -> String {
    match e {
        ControlError::NotPositive { key, .. }
        | ControlError::Negative { key, .. }
        | ControlError::NotFinite { key, .. } => {
            format!("{table}.{key}")
        }
        ControlError::ZeroEpsilon => format!("{table}.epsilon[0]"),
        ControlError::ZeroDelta3 => format!("{table}.delta[2]"),
        ControlError::ZeroDirection => format!("{table}.direction"),
    }
}

/// The same as a key path (for line/column lookup): `controller` then the key
/// name without its index suffix.
fn control_path(table: &'static str, e: &ControlError) -> Vec<KeyStep> {
    let key: &'static str = match e {
        ControlError::NotPositive { key, .. }
        | ControlError::Negative { key, .. }
        | ControlError::NotFinite { key, .. } => key,
        ControlError::ZeroEpsilon => "epsilon[0]",
        ControlError::ZeroDelta3 => "delta[2]",
        ControlError::ZeroDirection => "direction",
    };
    let mut path = vec![KeyStep::Key(table)];
    match key.split_once('[') {
        Some((name, rest)) => {
            let name: &'static str = leak_known(name);
            path.push(KeyStep::Key(name));
            if let Ok(i) = rest.trim_end_matches(']').parse::<usize>() {
                path.push(KeyStep::Index(i));
            }
        }
        None => path.push(KeyStep::Key(key)),
    }
    path
}

/// Maps a key name back to a static string among the known control keys.
fn leak_known(name: &str) -> &'static str {
    const KNOWN: &[&str] = &[
        "ke",
        "kgamma",
        "epsilon",
        "kphi",
        "kpsi",
        "delta",
        "yaw",
        "center",
        "direction",
    ];
    KNOWN
        .iter()
        .copied()
        .find(|k| *k == name)
        .unwrap_or("controller")
}

fn center_and_path_key(i: usize, k: &'static str) -> Vec<KeyStep> {
    vec![
        KeyStep::Key("agents"),
        KeyStep::Index(i),
        KeyStep::Key("path"),
        KeyStep::Key(k),
    ]
}

fn path_error(i: usize, e: ControlError) -> (Vec<KeyStep>, Invalid) {
    let mut path = vec![
        KeyStep::Key("agents"),
        KeyStep::Index(i),
        KeyStep::Key("path"),
    ];
    let key = control_key("", &e);
    let key = key.trim_start_matches('.');
    let name = key.split('[').next().unwrap_or(key);
    const PATH_KEYS: &[&str] = &[
        "center",
        "radius",
        "scale",
        "phase",
        "a",
        "climb",
        "direction",
    ];
    if let Some(k) = PATH_KEYS.iter().copied().find(|k| *k == name) {
        path.push(KeyStep::Key(k));
        if let Some(idx) = key
            .split('[')
            .nth(1)
            .and_then(|r| r.trim_end_matches(']').parse::<usize>().ok())
        {
            path.push(KeyStep::Index(idx));
        }
    }
    (path, Invalid::Control(e))
}

fn vec_of<const D: usize>(
    v: &[f64],
    i: usize,
    key: &'static str,
    expected: &'static str,
) -> Result<[f64; D], (Vec<KeyStep>, Invalid)> {
    let arr: [f64; D] = v.try_into().map_err(|_| {
        (
            center_and_path_key(i, key),
            Invalid::WrongLength {
                expected,
                got: v.len(),
            },
        )
    })?;
    for (j, x) in arr.iter().enumerate() {
        if !x.is_finite() {
            let mut p = center_and_path_key(i, key);
            p.push(KeyStep::Index(j));
            return Err((p, Invalid::NotFinite { value: *x }));
        }
    }
    Ok(arr)
}

fn path2(table: Option<&PathTable>, i: usize) -> Result<Path2, (Vec<KeyStep>, Invalid)> {
    let Some(table) = table else {
        return Err((
            vec![
                KeyStep::Key("agents"),
                KeyStep::Index(i),
                KeyStep::Key("path"),
            ],
            Invalid::Missing {
                context: "vehicle = \"unicycle\"",
            },
        ));
    };
    let c2 = |c: &[f64]| {
        vec_of::<2>(c, i, "center", "2 (unicycle paths are planar)")
            .map(|[x, y]| Vector2::new(x, y))
    };
    match table {
        PathTable::Circle {
            center,
            radius,
            scale,
            phase,
        } => Path2::circle(c2(center)?, *radius, *scale, phase.unwrap_or(0.0))
            .map_err(|e| path_error(i, e)),
        PathTable::Line { center, direction } => {
            let d = vec_of::<2>(direction, i, "direction", "2").map(|[x, y]| Vector2::new(x, y))?;
            Path2::line(c2(center)?, d).map_err(|e| path_error(i, e))
        }
        PathTable::Lemniscate {
            center,
            a,
            scale,
            phase,
        } => Path2::lemniscate(c2(center)?, *a, *scale, phase.unwrap_or(0.0))
            .map_err(|e| path_error(i, e)),
        PathTable::Helix { .. } => Err((
            vec![
                KeyStep::Key("agents"),
                KeyStep::Index(i),
                KeyStep::Key("path"),
            ],
            Invalid::PathNotForVehicle {
                kind: "helix",
                vehicle: "unicycle",
            },
        )),
    }
}

fn path3(table: Option<&PathTable>, i: usize) -> Result<Path3, (Vec<KeyStep>, Invalid)> {
    let Some(table) = table else {
        return Err((
            vec![
                KeyStep::Key("agents"),
                KeyStep::Index(i),
                KeyStep::Key("path"),
            ],
            Invalid::Missing {
                context: "vehicle = \"quadrotor\"",
            },
        ));
    };
    let c3 = |c: &[f64]| {
        vec_of::<3>(c, i, "center", "3 (quadrotor paths are in NED space)").map(Vector3::from)
    };
    match table {
        PathTable::Circle {
            center,
            radius,
            scale,
            phase,
        } => Path3::circle(c3(center)?, *radius, *scale, phase.unwrap_or(0.0))
            .map_err(|e| path_error(i, e)),
        PathTable::Line { center, direction } => {
            let d = vec_of::<3>(direction, i, "direction", "3").map(Vector3::from)?;
            Path3::line(c3(center)?, d).map_err(|e| path_error(i, e))
        }
        PathTable::Lemniscate {
            center,
            a,
            scale,
            phase,
        } => Path3::lemniscate(c3(center)?, *a, *scale, phase.unwrap_or(0.0))
            .map_err(|e| path_error(i, e)),
        PathTable::Helix {
            center,
            radius,
            scale,
            climb,
            phase,
        } => Path3::helix(c3(center)?, *radius, *scale, *climb, phase.unwrap_or(0.0))
            .map_err(|e| path_error(i, e)),
    }
}

/// `agents[3].path.radius` (agent tables counted from 1).
fn key_string(path: &[KeyStep]) -> String {
    let mut out = String::new();
    let mut after_agents = false;
    for step in path {
        match step {
            KeyStep::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(k);
                after_agents = *k == "agents";
            }
            KeyStep::Index(i) => {
                // Agent tables are numbered like agents (from 1); vector entries from 0.
                let shown = if after_agents { i + 1 } else { *i };
                out.push_str(&format!("[{shown}]"));
                after_agents = false;
            }
        }
    }
    out
}
