//! Validated scenarios: built from files or directly in Rust.

use crate::error::{Invalid, ScenarioError, SimError};
use crate::file::{
    self, AgentTable, ControllerTable, DelayModeKind, FormationTable, KeyStep, NetworkTable,
    Numbers, PathTable, PhysicsTable, ReceiveKind, SafetyMode, SafetyTable, ScenarioFile,
    TimingKind, VehicleKind, WeightsKind,
};
use KeyStep::{At, Index, Key};
use flock_consensus::{DelayMode, EventTrigger, NetworkConfig, Presence, Receive, Switch};
use flock_control::{
    ControlError, Path2, Path3, QuadrotorController, QuadrotorGains, Timing, UnicycleController,
    UnicycleGains,
};
use flock_dynamics::{
    Drag, DynamicsError, Inertia, Quadrotor, QuadrotorLimits, QuadrotorState, Realism,
    RealismError, RigidQuadrotor, RotorDynamics, UnicycleLimits, UnicycleState,
};
use flock_graph::{Graph, GraphError, Topology, Weighting};
use nalgebra::{Vector2, Vector3};
use std::path::Path;

/// Default seconds between logged rows.
pub const DEFAULT_LOG_INTERVAL: f64 = 0.1;
/// Default formation speed `v_f`.
pub const DEFAULT_SPEED: f64 = 1.0;
/// Default gravity (m/s²).
pub const DEFAULT_GRAVITY: f64 = 9.81;

/// The `[safety]` table (SCENARIOS.md extension): the collision-avoidance
/// layer of flock-safety in the stepping loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safety {
    /// The safe distance between controlled points (m; drones: `p`,
    /// unicycles: the offset point).
    pub d_safe: f64,
    /// The barrier gain `α` (1/s, default ½).
    pub alpha: f64,
    /// The quadrotor correction shaper's rate `λ` (1/s, default 10; `λ dt ≤ 1`).
    pub lambda: f64,
    /// Deadlock-breaking swerve (≥ 0, default ½).
    pub swerve: f64,
    /// Quadrotors: the rate `k_q` (1/s, default 1) at which the reference
    /// offset returns to the path after a conflict.
    pub return_rate: f64,
    /// A minimum altitude for drones (m), or none.
    pub ground_altitude: Option<f64>,
    /// Filter the commands, or only measure the separation.
    pub mode: SafetyMode,
}

impl Safety {
    /// `[safety]` with the defaults for a safe distance `d_safe`.
    pub fn new(d_safe: f64) -> Self {
        Self {
            d_safe,
            alpha: 0.5,
            lambda: 10.0,
            swerve: 0.5,
            return_rate: 1.0,
            ground_altitude: None,
            mode: SafetyMode::Filter,
        }
    }
}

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
    /// [`Invalid::Graph`] for a non-positive or non-finite gain,
    /// [`Invalid::WeightOverflow`] when finite adjacency values overflow
    /// (a row sum, or `gain · a_ij`, is not finite).
    pub fn weights(&self) -> Result<Graph, Invalid> {
        let weights = self.graph.weighted(self.weighting, self.gain)?;
        if let Some(agent) = overflowing_row(&self.graph).or_else(|| overflowing_row(&weights)) {
            return Err(Invalid::WeightOverflow { agent: agent + 1 });
        }
        Ok(weights)
    }
}

/// The first agent whose row of `graph` has a non-finite weight or sum
/// (with degree weights an infinite `d_i` would silently zero the row).
fn overflowing_row(graph: &Graph) -> Option<usize> {
    (0..graph.agents()).find(|&i| {
        let mut sum = 0.0;
        for (_, w) in graph.in_neighbours(i) {
            if !w.is_finite() {
                return true;
            }
            sum += w;
        }
        !sum.is_finite()
    })
}

/// From `at` on, the formation graph is `graph` (SCENARIOS.md `[[network.switch]]`).
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkSwitch {
    /// Time of the switch (s): it applies from step `round(at / dt)` on.
    pub at: f64,
    /// The adjacency; weights are made from it as for the formation.
    pub graph: Graph,
}

/// An agent leaving or re-joining at `at` (SCENARIOS.md `[[network.leave]]`,
/// `[[network.join]]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Membership {
    /// The agent, 0-based (1-based in files).
    pub agent: usize,
    /// From when (s): from step `round(at / dt)` on.
    pub at: f64,
}

/// The `[network]` of a scenario (SCENARIOS.md "Networks"). [`Default`] is
/// the perfect network: the simulator then runs the exchange of MATH.md §5
/// directly, exactly as without a `[network]` table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Network {
    /// Delay τ (s), a whole multiple of `dt`.
    pub delay: f64,
    /// Whose values are delayed.
    pub delay_mode: DelayMode,
    /// Hold or extrapolate kept messages.
    pub receive: Receive,
    /// Loss probability per message and link, in `[0, 1]`.
    pub loss: f64,
    /// Seed of the loss draws.
    pub seed: u64,
    /// Event-triggered sending (`None`: every step).
    pub events: Option<EventTrigger>,
    /// Communication range (m; `None`: unlimited).
    pub range: Option<f64>,
    /// The switching schedule.
    pub switches: Vec<NetworkSwitch>,
    /// Agents leaving.
    pub leave: Vec<Membership>,
    /// Agents re-joining.
    pub join: Vec<Membership>,
}

/// The step of a time: `round(at / dt)`.
fn step_of(at: f64, dt: f64) -> usize {
    (at / dt).round() as usize
}

impl Network {
    /// Whether this is the perfect network (every key at its default).
    pub fn is_perfect(&self) -> bool {
        *self == Self::default()
    }

    /// The delay in steps, `round(delay / dt)`.
    pub fn delay_steps(&self, dt: f64) -> usize {
        step_of(self.delay, dt)
    }

    /// The message model's configuration for steps of `dt` (times rounded to steps).
    pub fn config(&self, dt: f64) -> NetworkConfig {
        let presence = |m: &Membership| Presence {
            step: step_of(m.at, dt),
            agent: m.agent,
        };
        NetworkConfig {
            delay_steps: self.delay_steps(dt),
            delay_mode: self.delay_mode,
            receive: self.receive,
            loss: self.loss,
            seed: self.seed,
            events: self.events,
            range: self.range,
            switches: self
                .switches
                .iter()
                .map(|s| Switch {
                    step: step_of(s.at, dt),
                    graph: s.graph.clone(),
                })
                .collect(),
            leave: self.leave.iter().map(presence).collect(),
            join: self.join.iter().map(presence).collect(),
        }
    }

    /// The conditions the types do not enforce, for a scenario of `n` agents,
    /// steps of `dt` and this formation; failures name the file key.
    fn check(&self, n: usize, dt: f64, formation: Option<&Formation>) -> Result<(), Fail> {
        let key = |k: &'static str| vec![Key("network"), Key(k)];
        let Some(formation) = formation else {
            return Err((vec![Key("network")], Invalid::NetworkWithoutFormation));
        };
        if self.delay != 0.0 {
            if !(self.delay.is_finite() && self.delay > 0.0) {
                return Err((key("delay"), Invalid::Negative { value: self.delay }));
            }
            let steps = whole_steps(self.delay, dt).map_err(|r| (key("delay"), r))?;
            // The message model keeps every agent's values of the last D + 1 steps.
            if steps
                .checked_add(1)
                .and_then(|slots| slots.checked_mul(n))
                .is_none_or(|entries| entries > flock_consensus::MAX_DELAY_ENTRIES)
            {
                return Err((
                    key("delay"),
                    Invalid::Network(flock_consensus::ConsensusError::DelayTooLong {
                        steps,
                        agents: n,
                    }),
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.loss) {
            return Err((key("loss"), Invalid::NotProbability { value: self.loss }));
        }
        if let Some(range) = self.range {
            positive(range).map_err(|r| (key("range"), r))?;
        }
        if let Some(e) = self.events {
            let at = |k: &'static str| vec![Key("network"), Key("events"), Key(k)];
            positive(e.c0).map_err(|r| (at("c0"), r))?;
            non_negative(e.c1).map_err(|r| (at("c1"), r))?;
            positive(e.alpha).map_err(|r| (at("alpha"), r))?;
        }
        let time = |list: &'static str, i: usize, at: f64| {
            non_negative(at)
                .and_then(|at| {
                    if at / dt > 1e15 {
                        Err(Invalid::TooManySteps { value: at, dt })
                    } else {
                        Ok(at)
                    }
                })
                .map_err(|r| (vec![Key("network"), Key(list), Index(i), Key("at")], r))
        };
        for (i, s) in self.switches.iter().enumerate() {
            time("switch", i, s.at)?;
            let here = vec![Key("network"), Key("switch"), Index(i)];
            if s.graph.agents() != n {
                return Err((
                    here,
                    Invalid::GraphSize {
                        graph: s.graph.agents(),
                        agents: n,
                    },
                ));
            }
            let switched = Formation {
                graph: s.graph.clone(),
                ..formation.clone()
            };
            switched.weights().map_err(|r| (here, r))?;
        }
        for (list, members) in [("leave", &self.leave), ("join", &self.join)] {
            for (i, m) in members.iter().enumerate() {
                time(list, i, m.at)?;
                if m.agent >= n {
                    return Err((
                        vec![Key("network"), Key(list), Index(i), Key("agent")],
                        Invalid::Graph(GraphError::AgentOutOfRange {
                            agent: m.agent + 1,
                            n,
                        }),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// `|value| ≤ bound`: starts and `γ(0)` within the simulator's divergence
/// bounds ([`SimError::POSITION_BOUND`], [`SimError::GAMMA_BOUND`]).
fn within(value: f64, bound: f64) -> Result<f64, Invalid> {
    if value.abs() <= bound {
        Ok(value)
    } else {
        Err(Invalid::TooLarge { value, bound })
    }
}

/// A start attitude that is a rotation: `‖RᵀR − I‖ ≤ 1e-9`, `det R > 0`
/// (MATH.md §6 keeps it on SO(3); a file start always is one).
fn rotation(start: &QuadrotorState) -> Result<(), Invalid> {
    let orthonormality = start.orthonormality_error();
    let det = start.attitude.determinant();
    if orthonormality <= 1e-9 && det > 0.0 {
        Ok(())
    } else {
        Err(Invalid::NotRotation {
            orthonormality,
            det,
        })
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
    /// The `[network]` table (absent: the perfect network, and no message
    /// counts in the summary).
    pub network: Option<Network>,
    /// The `[physics]` table: opt-in physics of quadrotors (absent: the model
    /// of MATH.md §4, on its own code path).
    pub physics: Option<Realism>,
    /// The `[safety]` table (absent: no layer, on its own code path).
    pub safety: Option<Safety>,
    /// The vehicles.
    pub fleet: Fleet,
}

/// Steps for a duration: `round(value / dt)`, accepted within `1e-9` relative.
fn whole_steps(value: f64, dt: f64) -> Result<usize, Invalid> {
    if !value.is_finite() || value <= 0.0 {
        return Err(Invalid::NotPositive { value });
    }
    let n = (value / dt).round();
    // NaN (from an infinite dt ratio) is caught here too.
    if n.is_nan() || n > 1e15 {
        return Err(Invalid::TooManySteps { value, dt });
    }
    if n < 1.0 || (n * dt - value).abs() > 1e-9 * value {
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

fn non_negative(value: f64) -> Result<f64, Invalid> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Invalid::Negative { value })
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
            network: None,
            physics: None,
            safety: None,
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

    /// Sets the network (SCENARIOS.md "Networks"); it needs a formation.
    pub fn with_network(mut self, network: Network) -> Self {
        self.network = Some(network);
        self
    }

    /// Sets the opt-in physics (quadrotors only).
    pub fn with_physics(mut self, physics: Realism) -> Self {
        self.physics = Some(physics);
        self
    }

    /// Sets the safety layer.
    pub fn with_safety(mut self, safety: Safety) -> Self {
        self.safety = Some(safety);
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
        if let Some(network) = &self.network {
            network
                .check(self.agents(), self.dt, self.formation.as_ref())
                .map_err(sim_error)?;
        }
        if let Some(physics) = &self.physics {
            let Fleet::Quadrotor { model, .. } = &self.fleet else {
                return fail(
                    "physics",
                    Invalid::NotForVehicle {
                        vehicle: self.fleet.kind().name(),
                    },
                );
            };
            RigidQuadrotor::new(*model, *physics)
                .check_step(self.dt)
                .map_err(|e| sim_error((vec![Key("dt")], Invalid::Realism(e))))?;
        }
        if let Some(safety) = &self.safety {
            check_safety(safety, self.fleet.kind(), self.dt).map_err(sim_error)?;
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
                UnicycleController::new(*gains, self.timing).map_err(|e| {
                    sim_error(control_fail(vec![KeyStep::Key("controller")], e, &[]))
                })?;
                limits
                    .validate()
                    .map_err(|e| sim_error(dynamics_fail(e, false)))?;
                for (i, a) in agents.iter().enumerate() {
                    if !a.start.is_finite() {
                        return fail(
                            &format!("agents[{}].start", i + 1),
                            Invalid::NotFinite { value: f64::NAN },
                        );
                    }
                    for (j, p) in [a.start.x, a.start.y].into_iter().enumerate() {
                        if let Err(reason) = within(p, SimError::POSITION_BOUND) {
                            return fail(&format!("agents[{}].start[{j}]", i + 1), reason);
                        }
                    }
                    if let Err(reason) =
                        finite(a.gamma0).and_then(|g| within(g, SimError::GAMMA_BOUND))
                    {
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
                    .map_err(|e| {
                        sim_error(control_fail(vec![KeyStep::Key("controller")], e, &[]))
                    })?;
                limits
                    .validate()
                    .map_err(|e| sim_error(dynamics_fail(e, false)))?;
                for (i, a) in agents.iter().enumerate() {
                    if !a.start.is_finite() {
                        return fail(
                            &format!("agents[{}].start", i + 1),
                            Invalid::NotFinite { value: f64::NAN },
                        );
                    }
                    for (j, p) in a.start.position.iter().enumerate() {
                        if let Err(reason) = within(*p, SimError::POSITION_BOUND) {
                            return fail(&format!("agents[{}].start[{j}]", i + 1), reason);
                        }
                    }
                    if let Err(reason) = rotation(&a.start) {
                        return fail(&format!("agents[{}].start", i + 1), reason);
                    }
                    if let Err(reason) =
                        finite(a.gamma0).and_then(|g| within(g, SimError::GAMMA_BOUND))
                    {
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
        // The file is parsed once; it is parsed again with spans (for the key,
        // line and column of the message) only when something is wrong.
        let parsed: ScenarioFile = toml::from_str(source).map_err(|e| {
            let problem = file::parse_problem(source, e.span(), e.message());
            ScenarioError::Parse {
                file: file.to_owned(),
                key: problem.key,
                location: problem.location,
                message: problem.message,
            }
        })?;
        Self::from_parsed(&parsed).map_err(|(path, reason)| ScenarioError::Invalid {
            file: file.to_owned(),
            key: file::key_string(&path),
            location: file::locate(source, &path),
            reason,
        })
    }

    /// Validates a parsed file. The error carries the key path of the
    /// offending value. Linear in the number of agents (graph sources:
    /// `O(E log E)` in the number of links).
    pub(crate) fn from_parsed(f: &ScenarioFile) -> Result<Self, Fail> {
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
        foreign_keys(f)?;
        let formation = match &f.formation {
            None => None,
            Some(table) => Some(formation(table, f.agents.len(), timing, f.vehicle)?),
        };
        let network = match &f.network {
            None => None,
            Some(table) => {
                let network = network(table, f.agents.len())?;
                network.check(f.agents.len(), dt, formation.as_ref())?;
                Some(network)
            }
        };
        let fleet = match f.vehicle {
            VehicleKind::Integrator => integrators(&f.agents)?,
            VehicleKind::Unicycle => unicycles(f, timing)?,
            VehicleKind::Quadrotor => quadrotors(f, timing)?,
        };
        let physics = match (&f.physics, &fleet) {
            (None, _) => None,
            (Some(table), Fleet::Quadrotor { model, .. }) => {
                let realism = physics(table)?;
                RigidQuadrotor::new(*model, realism)
                    .check_step(dt)
                    .map_err(|e| (top("dt"), Invalid::Realism(e)))?;
                Some(realism)
            }
            (Some(_), _) => {
                return Err((
                    top("physics"),
                    Invalid::NotForVehicle {
                        vehicle: f.vehicle.name(),
                    },
                ));
            }
        };
        let safety = match &f.safety {
            None => None,
            Some(table) => {
                let safety = safety(table)?;
                check_safety(&safety, f.vehicle, dt)?;
                Some(safety)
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
            network,
            physics,
            safety,
            fleet,
        })
    }
}

/// `[physics]` as written, validated (quadrotors; the step is checked by the caller).
fn physics(t: &PhysicsTable) -> Result<Realism, Fail> {
    let key = |k: &'static str| vec![Key("physics"), Key(k)];
    let three = |k: &'static str, v: &Option<Vec<f64>>| -> Result<Option<Vector3<f64>>, Fail> {
        match v.as_deref() {
            None => Ok(None),
            Some(&[a, b, c]) => Ok(Some(Vector3::new(a, b, c))),
            Some(v) => Err((
                key(k),
                Invalid::WrongLength {
                    expected: "3 (one per body axis x, y, z)",
                    got: v.len(),
                },
            )),
        }
    };
    let realism_fail = |e: RealismError| -> Fail {
        match e {
            RealismError::InvalidDrag { kind, axis, value } => {
                let k = if kind == "linear" {
                    "drag_linear"
                } else {
                    "drag_quadratic"
                };
                let mut path = key(k);
                path.push(Index(axis));
                (path, Invalid::Negative { value })
            }
            RealismError::InvalidRateBandwidth(value) => {
                (key("rate_bandwidth"), Invalid::NotPositive { value })
            }
            RealismError::InvalidRateIntegral(value) => {
                (key("rate_integral"), Invalid::Negative { value })
            }
            RealismError::InvalidThrustLag(value) => {
                (key("thrust_lag"), Invalid::NotPositive { value })
            }
            other => (key("inertia"), Invalid::Realism(other)),
        }
    };
    let linear = three("drag_linear", &t.drag_linear)?;
    let quadratic = three("drag_quadratic", &t.drag_quadratic)?;
    let drag = match (linear, quadratic) {
        (None, None) => None,
        (l, q) => Some(
            Drag::new(
                l.unwrap_or_else(Vector3::zeros),
                q.unwrap_or_else(Vector3::zeros),
            )
            .map_err(realism_fail)?,
        ),
    };
    let inertia = match t.inertia.as_deref() {
        None => None,
        Some(&[ixx, iyy, izz]) => Some(Inertia::diagonal(ixx, iyy, izz).map_err(realism_fail)?),
        Some(v) if v.len() == 9 => {
            Some(Inertia::new(nalgebra::Matrix3::from_row_slice(v)).map_err(realism_fail)?)
        }
        Some(v) => {
            return Err((
                key("inertia"),
                Invalid::WrongLength {
                    expected: "3 ([ixx, iyy, izz]) or 9 (J row by row)",
                    got: v.len(),
                },
            ));
        }
    };
    let rotation = match (inertia, t.rate_bandwidth) {
        (None, None) => {
            for (k, set) in [
                ("rate_integral", t.rate_integral.is_some()),
                ("thrust_lag", t.thrust_lag.is_some()),
            ] {
                if set {
                    return Err((
                        key(k),
                        Invalid::Requires {
                            other: "inertia and rate_bandwidth",
                        },
                    ));
                }
            }
            None
        }
        (Some(_), None) => {
            return Err((
                key("inertia"),
                Invalid::Requires {
                    other: "rate_bandwidth",
                },
            ));
        }
        (None, Some(_)) => {
            return Err((
                key("rate_bandwidth"),
                Invalid::Requires { other: "inertia" },
            ));
        }
        (Some(j), Some(bandwidth)) => Some(
            RotorDynamics::new(j, bandwidth, t.rate_integral.unwrap_or(0.0), t.thrust_lag)
                .map_err(realism_fail)?,
        ),
    };
    Ok(Realism {
        drag,
        rotation,
        ground: t.ground.unwrap_or(false),
    })
}

/// `[safety]` as written (checked by [`check_safety`]).
fn safety(t: &SafetyTable) -> Result<Safety, Fail> {
    let d_safe = t.d_safe.ok_or((
        vec![Key("safety"), Key("d_safe")],
        Invalid::Missing {
            context: "a [safety] table",
        },
    ))?;
    let defaults = Safety::new(d_safe);
    Ok(Safety {
        d_safe,
        alpha: t.alpha.unwrap_or(defaults.alpha),
        lambda: t.lambda.unwrap_or(defaults.lambda),
        swerve: t.swerve.unwrap_or(defaults.swerve),
        return_rate: t.return_rate.unwrap_or(defaults.return_rate),
        ground_altitude: t.ground_altitude,
        mode: t.mode.unwrap_or_default(),
    })
}

/// The `[safety]` values: positive `d_safe`, `α`, `λ` with `λ dt ≤ 1`,
/// non-negative `swerve`, a finite `ground_altitude` for quadrotors only; not
/// for integrators.
fn check_safety(s: &Safety, vehicle: VehicleKind, dt: f64) -> Result<(), Fail> {
    let key = |k: &'static str| vec![Key("safety"), Key(k)];
    if vehicle == VehicleKind::Integrator {
        return Err((
            vec![Key("safety")],
            Invalid::NotForVehicle {
                vehicle: vehicle.name(),
            },
        ));
    }
    positive(s.d_safe).map_err(|r| (key("d_safe"), r))?;
    positive(s.alpha).map_err(|r| (key("alpha"), r))?;
    positive(s.lambda).map_err(|r| (key("lambda"), r))?;
    if s.lambda * dt > 1.0 {
        return Err((
            key("lambda"),
            Invalid::ShaperTooFast {
                lambda: s.lambda,
                dt,
            },
        ));
    }
    non_negative(s.swerve).map_err(|r| (key("swerve"), r))?;
    positive(s.return_rate).map_err(|r| (key("return_rate"), r))?;
    if let Some(z) = s.ground_altitude {
        if vehicle != VehicleKind::Quadrotor {
            return Err((
                key("ground_altitude"),
                Invalid::NotForVehicle {
                    vehicle: vehicle.name(),
                },
            ));
        }
        finite(z).map_err(|r| (key("ground_altitude"), r))?;
    }
    Ok(())
}

/// A rejected value: its key path in the file and why.
pub(crate) type Fail = (Vec<KeyStep>, Invalid);

fn sim_error((path, reason): Fail) -> SimError {
    SimError::Invalid {
        key: file::key_string(&path),
        reason,
    }
}

fn agent_key(i: usize, k: &'static str) -> Vec<KeyStep> {
    vec![Key("agents"), Index(i), Key(k)]
}

fn controller_key(k: &'static str) -> Vec<KeyStep> {
    vec![Key("controller"), Key(k)]
}

/// Keys that belong to another vehicle are errors, not silently ignored.
fn foreign_keys(f: &ScenarioFile) -> Result<(), Fail> {
    let vehicle = f.vehicle.name();
    let empty_ctl = ControllerTable::default();
    let ctl = f.controller.as_ref().unwrap_or(&empty_ctl);
    let empty_limits = file::LimitsTable::default();
    let limits = f.limits.as_ref().unwrap_or(&empty_limits);
    let empty_params = file::VehicleParamsTable::default();
    let params = f.vehicle_params.as_ref().unwrap_or(&empty_params);
    let keys: [(&'static str, &'static str, bool); 13] = [
        ("controller", "ke", ctl.ke.is_some()),
        ("controller", "kgamma", ctl.kgamma.is_some()),
        ("controller", "epsilon", ctl.epsilon.is_some()),
        ("controller", "kphi", ctl.kphi.is_some()),
        ("controller", "kpsi", ctl.kpsi.is_some()),
        ("controller", "delta", ctl.delta.is_some()),
        ("controller", "yaw", ctl.yaw.is_some()),
        ("limits", "speed", limits.speed.is_some()),
        ("limits", "turn_rate", limits.turn_rate.is_some()),
        ("limits", "thrust", limits.thrust.is_some()),
        ("limits", "rates", limits.rates.is_some()),
        ("vehicle_params", "mass", params.mass.is_some()),
        ("vehicle_params", "gravity", params.gravity.is_some()),
    ];
    let allowed: &[&str] = match f.vehicle {
        VehicleKind::Integrator => &[],
        VehicleKind::Unicycle => &["ke", "kgamma", "epsilon", "speed", "turn_rate"],
        VehicleKind::Quadrotor => &[
            "ke", "kgamma", "kphi", "kpsi", "delta", "yaw", "thrust", "rates", "mass", "gravity",
        ],
    };
    for (table, key, set) in keys {
        if set && !allowed.contains(&key) {
            return Err((
                vec![Key(table), Key(key)],
                Invalid::NotForVehicle { vehicle },
            ));
        }
    }
    Ok(())
}

/// `[formation]`: the gain, the weighting and the one graph source.
fn formation(
    table: &FormationTable,
    n: usize,
    timing: Timing,
    vehicle: VehicleKind,
) -> Result<Formation, Fail> {
    let key = |k: &'static str| vec![Key("formation"), Key(k)];
    if timing == Timing::Tracking && vehicle != VehicleKind::Integrator {
        return Err((vec![Key("formation")], Invalid::FormationInTracking));
    }
    let gain = positive(table.gain.unwrap_or(1.0)).map_err(|r| (key("gain"), r))?;
    let weighting = match table.weights.unwrap_or(WeightsKind::Degree) {
        WeightsKind::Degree => Weighting::Degree,
        WeightsKind::Unit => Weighting::Unit,
    };
    let graph = graph_from(
        GraphSource {
            graph: table.graph.as_ref(),
            edges: table.edges.as_deref(),
            arcs: table.arcs.as_deref(),
            adjacency: table.adjacency.as_deref(),
        },
        n,
        &[Key("formation")],
    )?;
    let formation = Formation {
        graph,
        weighting,
        gain,
    };
    // A huge gain, or huge adjacency values, can overflow the weights.
    if let Err(reason) = formation.weights() {
        let path = match (&reason, table.adjacency.is_some()) {
            (Invalid::WeightOverflow { agent }, true) => {
                let mut path = key("adjacency");
                path.push(At(agent.saturating_sub(1)));
                path
            }
            _ => key("gain"),
        };
        return Err((path, reason));
    }
    Ok(formation)
}

/// The one graph source of a `[formation]` or `[[network.switch]]` table.
struct GraphSource<'a> {
    graph: Option<&'a String>,
    edges: Option<&'a [[usize; 2]]>,
    arcs: Option<&'a [[usize; 2]]>,
    adjacency: Option<&'a [Vec<f64>]>,
}

/// The graph over `n` agents of the one source given in the table at `base`.
fn graph_from(source: GraphSource<'_>, n: usize, base: &[KeyStep]) -> Result<Graph, Fail> {
    let key = |k: &'static str| {
        let mut path = base.to_vec();
        path.push(Key(k));
        path
    };
    let given: Vec<&'static str> = [
        ("graph", source.graph.is_some()),
        ("edges", source.edges.is_some()),
        ("arcs", source.arcs.is_some()),
        ("adjacency", source.adjacency.is_some()),
    ]
    .into_iter()
    .filter_map(|(name, set)| set.then_some(name))
    .collect();
    if let Some(second) = given.get(1) {
        return Err((
            key(second),
            Invalid::Graph(GraphError::MultipleSources {
                sources: given.join(", "),
            }),
        ));
    }
    if let Some(name) = source.graph {
        Topology::from_name(name)
            .and_then(|t| Graph::topology(t, n))
            .map_err(|e| (key("graph"), Invalid::Graph(e)))
    } else if let Some(edges) = source.edges {
        let pairs = zero_based(edges, key("edges"), n)?;
        Graph::from_edges(n, &pairs).map_err(|e| pair_fail(edges, key("edges"), true, e))
    } else if let Some(arcs) = source.arcs {
        let pairs = zero_based(arcs, key("arcs"), n)?;
        Graph::from_arcs(n, &pairs).map_err(|e| pair_fail(arcs, key("arcs"), false, e))
    } else if let Some(rows) = source.adjacency {
        if rows.len() != n {
            return Err((
                key("adjacency"),
                Invalid::Graph(GraphError::WrongRowCount {
                    rows: rows.len(),
                    n,
                }),
            ));
        }
        Graph::from_adjacency(rows).map_err(|e| adjacency_fail(key("adjacency"), e))
    } else {
        Err((base.to_vec(), Invalid::Graph(GraphError::NoSource)))
    }
}

/// 1-based agent pairs to 0-based ones, each number checked against `1..=n`
/// (`path`: the key of the list).
fn zero_based(
    pairs: &[[usize; 2]],
    path: Vec<KeyStep>,
    n: usize,
) -> Result<Vec<(usize, usize)>, Fail> {
    let mut out = Vec::with_capacity(pairs.len());
    for (k, &[i, j]) in pairs.iter().enumerate() {
        for (m, agent) in [i, j].into_iter().enumerate() {
            if agent == 0 || agent > n {
                let mut at = path;
                at.extend([At(k), At(m)]);
                return Err((at, Invalid::Graph(GraphError::AgentOutOfRange { agent, n })));
            }
        }
        out.push((i - 1, j - 1));
    }
    Ok(out)
}

/// Locates the pair of `edges`/`arcs` (at `path`) behind a graph error
/// (error path only: one scan).
fn pair_fail(
    pairs: &[[usize; 2]],
    mut path: Vec<KeyStep>,
    undirected: bool,
    e: GraphError,
) -> Fail {
    match e {
        GraphError::SelfLoop { agent } => {
            if let Some(k) = pairs.iter().position(|&p| p == [agent, agent]) {
                path.push(At(k));
            }
        }
        GraphError::DuplicateLink { i, j } => {
            let same = |p: &[usize; 2]| *p == [i, j] || (undirected && *p == [j, i]);
            let mut matching = pairs.iter().enumerate().filter(|(_, p)| same(p));
            if let (Some((_, first)), Some((k, again))) = (matching.next(), matching.next()) {
                path.push(At(k));
                if undirected {
                    return (
                        path,
                        Invalid::RepeatedEdge {
                            edge: *again,
                            earlier: *first,
                        },
                    );
                }
            }
        }
        _ => {}
    }
    (path, Invalid::Graph(e))
}

/// Locates the entry of `adjacency` (at `path`) behind a graph error.
fn adjacency_fail(mut path: Vec<KeyStep>, e: GraphError) -> Fail {
    match e {
        GraphError::NotSquare { row, .. } => path.push(At(row.saturating_sub(1))),
        GraphError::InvalidWeight { i, j, .. } => {
            path.extend([At(i.saturating_sub(1)), At(j.saturating_sub(1))]);
        }
        GraphError::SelfLoop { agent } => {
            path.extend([At(agent.saturating_sub(1)), At(agent.saturating_sub(1))]);
        }
        _ => {}
    }
    (path, Invalid::Graph(e))
}

/// `[network]` as written: the graph sources of its switches built, agent
/// numbers made 0-based. The values are checked by [`Network::check`].
fn network(table: &NetworkTable, n: usize) -> Result<Network, Fail> {
    let mut switches = Vec::with_capacity(table.switch.len());
    for (i, s) in table.switch.iter().enumerate() {
        let graph = graph_from(
            GraphSource {
                graph: s.graph.as_ref(),
                edges: s.edges.as_deref(),
                arcs: s.arcs.as_deref(),
                adjacency: s.adjacency.as_deref(),
            },
            n,
            &[Key("network"), Key("switch"), Index(i)],
        )?;
        switches.push(NetworkSwitch { at: s.at, graph });
    }
    let members = |list: &'static str, tables: &[file::PresenceTable]| {
        tables
            .iter()
            .enumerate()
            .map(|(i, m)| {
                if m.agent == 0 || m.agent > n {
                    Err((
                        vec![Key("network"), Key(list), Index(i), Key("agent")],
                        Invalid::Graph(GraphError::AgentOutOfRange { agent: m.agent, n }),
                    ))
                } else {
                    Ok(Membership {
                        agent: m.agent - 1,
                        at: m.at,
                    })
                }
            })
            .collect::<Result<Vec<_>, Fail>>()
    };
    Ok(Network {
        delay: table.delay.unwrap_or(0.0),
        delay_mode: match table.delay_mode.unwrap_or(DelayModeKind::Neighbours) {
            DelayModeKind::Neighbours => DelayMode::Neighbours,
            DelayModeKind::Uniform => DelayMode::Uniform,
        },
        receive: match table.receive.unwrap_or(ReceiveKind::Hold) {
            ReceiveKind::Hold => Receive::Hold,
            ReceiveKind::Extrapolate => Receive::Extrapolate,
        },
        loss: table.loss.unwrap_or(0.0),
        seed: table.seed.unwrap_or(0),
        events: table.events.map(|e| EventTrigger {
            c0: e.c0,
            c1: e.c1,
            alpha: e.alpha,
        }),
        range: table.range,
        switches,
        leave: members("leave", &table.leave)?,
        join: members("join", &table.join)?,
    })
}

/// The name and entry of a control error's key (`"ke[1]"` → `("ke", Some(1))`).
fn control_steps(e: &ControlError) -> (&'static str, Option<usize>) {
    let key: &'static str = match e {
        ControlError::NotPositive { key, .. }
        | ControlError::Negative { key, .. }
        | ControlError::NotFinite { key, .. } => key,
        ControlError::ZeroEpsilon => "epsilon[0]",
        ControlError::ZeroDelta3 => "delta[2]",
        ControlError::ZeroDirection => "direction",
    };
    match key.split_once('[') {
        Some((name, rest)) => (name, rest.trim_end_matches(']').parse().ok()),
        None => (key, None),
    }
}

/// A control error as a failure of the values under `table` (`controller`,
/// `agents[i].path`). Plain number conditions become [`Invalid`]'s own (the
/// key already names the value); `scalar` lists keys written as one number
/// for several entries (a scalar `ke`), which are shown without an entry.
fn control_fail(mut table: Vec<KeyStep>, e: ControlError, scalar: &[&str]) -> Fail {
    let (name, index) = control_steps(&e);
    if matches!(name, "mass" | "gravity") {
        table = vec![Key("vehicle_params")];
    }
    table.push(Key(name));
    if let Some(i) = index
        && !scalar.contains(&name)
    {
        table.push(Index(i));
    }
    let reason = match e {
        ControlError::NotPositive { value, .. } => Invalid::NotPositive { value },
        ControlError::Negative { value, .. } => Invalid::Negative { value },
        ControlError::NotFinite { value, .. } => Invalid::NotFinite { value },
        other => Invalid::Control(other),
    };
    (table, reason)
}

/// A dynamics error (limits, vehicle parameters) as a failure of its key;
/// `rates_scalar`: `rates` was one number for the three axes.
fn dynamics_fail(e: DynamicsError, rates_scalar: bool) -> Fail {
    let key = |table: &'static str, k: &'static str| vec![Key(table), Key(k)];
    let entry = |k: &'static str, i: usize| vec![Key("limits"), Key(k), Index(i)];
    match e {
        DynamicsError::InvalidMass(value) => (
            key("vehicle_params", "mass"),
            Invalid::NotPositive { value },
        ),
        DynamicsError::InvalidGravity(value) => (
            key("vehicle_params", "gravity"),
            Invalid::Negative { value },
        ),
        DynamicsError::InvalidSpeedLimit(value) => {
            (key("limits", "speed"), Invalid::NotPositive { value })
        }
        DynamicsError::InvalidTurnRateLimit(value) => {
            (key("limits", "turn_rate"), Invalid::NotPositive { value })
        }
        DynamicsError::InvalidMinThrust(value) => (entry("thrust", 0), Invalid::Negative { value }),
        DynamicsError::InvalidMaxThrust(value) => (entry("thrust", 1), Invalid::Negative { value }),
        DynamicsError::InvertedThrustRange { .. } => {
            (key("limits", "thrust"), Invalid::Dynamics(e))
        }
        DynamicsError::InvalidRateLimit { axis, value } if rates_scalar => {
            let _ = axis;
            (key("limits", "rates"), Invalid::NotPositive { value })
        }
        DynamicsError::InvalidRateLimit { axis, value } => {
            (entry("rates", axis), Invalid::NotPositive { value })
        }
    }
}

/// Every entry of `values` finite; the failure names the entry under `path`.
fn finite_entries(values: &[f64], path: impl FnOnce() -> Vec<KeyStep>) -> Result<(), Fail> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(j) => {
            let mut p = path();
            p.push(Index(j));
            let value = values.get(j).copied().unwrap_or(f64::NAN);
            Err((p, Invalid::NotFinite { value }))
        }
    }
}

fn gamma0(i: usize, a: &AgentTable) -> Result<f64, Fail> {
    finite(a.gamma0.unwrap_or(0.0))
        .and_then(|g| within(g, SimError::GAMMA_BOUND))
        .map_err(|r| (agent_key(i, "gamma0"), r))
}

/// The position entries `start[..dims]` within [`SimError::POSITION_BOUND`].
fn start_within(i: usize, start: &[f64], dims: usize) -> Result<(), Fail> {
    for (j, p) in start.iter().take(dims).enumerate() {
        within(*p, SimError::POSITION_BOUND).map_err(|r| {
            let mut key = agent_key(i, "start");
            key.push(Index(j));
            (key, r)
        })?;
    }
    Ok(())
}

/// `kgamma`: required in path-following timing, unused (0 when absent) in tracking.
fn kgamma(ctl: &ControllerTable, timing: Timing) -> Result<f64, Fail> {
    match (ctl.kgamma, timing) {
        (Some(k), _) => Ok(k),
        (None, Timing::Tracking) => Ok(0.0),
        (None, Timing::PathFollowing) => Err((
            controller_key("kgamma"),
            Invalid::Missing {
                context: "timing = \"path-following\"",
            },
        )),
    }
}

fn integrators(agents: &[AgentTable]) -> Result<Fleet, Fail> {
    let not_for = |path| {
        (
            path,
            Invalid::NotForVehicle {
                vehicle: "integrator",
            },
        )
    };
    let mut x = Vec::with_capacity(agents.len());
    for (i, a) in agents.iter().enumerate() {
        if a.path.is_some() {
            return Err(not_for(agent_key(i, "path")));
        }
        if a.gamma0.is_some() {
            return Err(not_for(agent_key(i, "gamma0")));
        }
        let [x0] = a.start.as_slice() else {
            return Err((
                agent_key(i, "start"),
                Invalid::WrongLength {
                    expected: "1 ([x])",
                    got: a.start.len(),
                },
            ));
        };
        finite_entries(&a.start, || agent_key(i, "start"))?;
        x.push(*x0);
    }
    Ok(Fleet::Integrator(x))
}

fn unicycles(f: &ScenarioFile, timing: Timing) -> Result<Fleet, Fail> {
    const VEHICLE: &str = "vehicle = \"unicycle\"";
    let missing = |k| (controller_key(k), Invalid::Missing { context: VEHICLE });
    let empty = ControllerTable::default();
    let ctl = f.controller.as_ref().unwrap_or(&empty);
    let (ke, ke_scalar) = match &ctl.ke {
        None => return Err(missing("ke")),
        Some(Numbers::Scalar(k)) => ([*k, *k], true),
        Some(Numbers::List(v)) => match v.as_slice() {
            [k1, k2] => ([*k1, *k2], false),
            _ => {
                return Err((
                    controller_key("ke"),
                    Invalid::WrongLength {
                        expected: "2 ([ke1, ke2]), or a single number for both",
                        got: v.len(),
                    },
                ));
            }
        },
    };
    let epsilon = match ctl.epsilon.as_deref() {
        None => return Err(missing("epsilon")),
        Some([e1, e2]) => [*e1, *e2],
        Some(v) => {
            return Err((
                controller_key("epsilon"),
                Invalid::WrongLength {
                    expected: "2 ([epsilon1, epsilon2])",
                    got: v.len(),
                },
            ));
        }
    };
    let gains = UnicycleGains {
        ke,
        kgamma: kgamma(ctl, timing)?,
        epsilon,
    };
    let scalar: &[&str] = if ke_scalar { &["ke"] } else { &[] };
    UnicycleController::new(gains, timing)
        .map_err(|e| control_fail(vec![Key("controller")], e, scalar))?;
    let (speed, turn_rate) = f
        .limits
        .as_ref()
        .map_or((None, None), |l| (l.speed, l.turn_rate));
    let limits = UnicycleLimits::new(speed, turn_rate).map_err(|e| dynamics_fail(e, false))?;
    let mut agents = Vec::with_capacity(f.agents.len());
    for (i, a) in f.agents.iter().enumerate() {
        let &[x, y, theta] = a.start.as_slice() else {
            return Err((
                agent_key(i, "start"),
                Invalid::WrongLength {
                    expected: "3 ([x, y, theta])",
                    got: a.start.len(),
                },
            ));
        };
        finite_entries(&a.start, || agent_key(i, "start"))?;
        start_within(i, &a.start, 2)?;
        agents.push(Agent {
            start: UnicycleState { x, y, theta },
            gamma0: gamma0(i, a)?,
            path: path2(a.path.as_ref(), i)?,
        });
    }
    Ok(Fleet::Unicycle {
        gains,
        limits,
        agents,
    })
}

fn quadrotors(f: &ScenarioFile, timing: Timing) -> Result<Fleet, Fail> {
    const VEHICLE: &str = "vehicle = \"quadrotor\"";
    let missing = |path| (path, Invalid::Missing { context: VEHICLE });
    let empty = ControllerTable::default();
    let ctl = f.controller.as_ref().unwrap_or(&empty);
    let ke = match &ctl.ke {
        None => return Err(missing(controller_key("ke"))),
        Some(Numbers::Scalar(k)) => *k,
        Some(Numbers::List(v)) => {
            return Err((controller_key("ke"), Invalid::NotScalar { got: v.len() }));
        }
    };
    let kphi = ctl.kphi.ok_or_else(|| missing(controller_key("kphi")))?;
    let kpsi = ctl.kpsi.ok_or_else(|| missing(controller_key("kpsi")))?;
    let delta = match ctl.delta.as_deref() {
        None => return Err(missing(controller_key("delta"))),
        Some(&[d1, d2, d3]) => Vector3::new(d1, d2, d3),
        Some(v) => {
            return Err((
                controller_key("delta"),
                Invalid::WrongLength {
                    expected: "3 ([delta1, delta2, delta3])",
                    got: v.len(),
                },
            ));
        }
    };
    let gains = QuadrotorGains {
        ke,
        kphi,
        kgamma: kgamma(ctl, timing)?,
        kpsi,
        delta,
        yaw: ctl.yaw.unwrap_or(0.0),
    };
    let params = f.vehicle_params.as_ref();
    let mass = params
        .and_then(|p| p.mass)
        .ok_or_else(|| missing(vec![Key("vehicle_params"), Key("mass")]))?;
    let gravity = params.and_then(|p| p.gravity).unwrap_or(DEFAULT_GRAVITY);
    let model = Quadrotor::new(mass, gravity).map_err(|e| dynamics_fail(e, false))?;
    QuadrotorController::new(gains, mass, gravity, timing)
        .map_err(|e| control_fail(vec![Key("controller")], e, &[]))?;
    let limits = quadrotor_limits(f.limits.as_ref())?;
    let mut agents = Vec::with_capacity(f.agents.len());
    for (i, a) in f.agents.iter().enumerate() {
        let (position, yaw) = match *a.start.as_slice() {
            [x, y, z] => (Vector3::new(x, y, z), 0.0),
            [x, y, z, yaw] => (Vector3::new(x, y, z), yaw),
            _ => {
                return Err((
                    agent_key(i, "start"),
                    Invalid::WrongLength {
                        expected: "3 or 4 ([x, y, z] or [x, y, z, yaw], NED)",
                        got: a.start.len(),
                    },
                ));
            }
        };
        finite_entries(&a.start, || agent_key(i, "start"))?;
        start_within(i, &a.start, 3)?;
        agents.push(Agent {
            start: QuadrotorState::at_rest(position, yaw),
            gamma0: gamma0(i, a)?,
            path: path3(a.path.as_ref(), i)?,
        });
    }
    Ok(Fleet::Quadrotor {
        gains,
        model,
        limits,
        agents,
    })
}

fn quadrotor_limits(limits: Option<&file::LimitsTable>) -> Result<QuadrotorLimits, Fail> {
    let Some(limits) = limits else {
        return Ok(QuadrotorLimits::UNLIMITED);
    };
    let (thrust_min, thrust_max) = match limits.thrust.as_deref() {
        None => (0.0, None),
        Some(&[min, max]) => (min, Some(max)),
        Some(v) => {
            return Err((
                vec![Key("limits"), Key("thrust")],
                Invalid::WrongLength {
                    expected: "2 ([min, max] in N)",
                    got: v.len(),
                },
            ));
        }
    };
    let (rates, rates_scalar) = match &limits.rates {
        None => (None, false),
        Some(Numbers::Scalar(r)) => (Some(Vector3::repeat(*r)), true),
        Some(Numbers::List(v)) => match v.as_slice() {
            &[r1, r2, r3] => (Some(Vector3::new(r1, r2, r3)), false),
            _ => {
                return Err((
                    vec![Key("limits"), Key("rates")],
                    Invalid::WrongLength {
                        expected: "3 (one per axis), or a single number for all three",
                        got: v.len(),
                    },
                ));
            }
        },
    };
    QuadrotorLimits::new(thrust_min, thrust_max, rates).map_err(|e| dynamics_fail(e, rates_scalar))
}

fn path_key(i: usize, k: &'static str) -> Vec<KeyStep> {
    vec![Key("agents"), Index(i), Key("path"), Key(k)]
}

/// A centre or direction of `D` finite entries.
fn vector<const D: usize>(
    v: &[f64],
    i: usize,
    key: &'static str,
    expected: &'static str,
) -> Result<[f64; D], Fail> {
    let arr: [f64; D] = v.try_into().map_err(|_| {
        (
            path_key(i, key),
            Invalid::WrongLength {
                expected,
                got: v.len(),
            },
        )
    })?;
    finite_entries(&arr, || path_key(i, key))?;
    Ok(arr)
}

fn path_missing(i: usize, vehicle: &'static str) -> Fail {
    (
        vec![Key("agents"), Index(i), Key("path")],
        Invalid::Missing { context: vehicle },
    )
}

fn path_fail(i: usize) -> impl Fn(ControlError) -> Fail {
    move |e| control_fail(vec![Key("agents"), Index(i), Key("path")], e, &[])
}

fn path2(table: Option<&PathTable>, i: usize) -> Result<Path2, Fail> {
    const CENTER: &str = "2 ([x, y]: unicycle paths are planar)";
    let Some(table) = table else {
        return Err(path_missing(i, "vehicle = \"unicycle\""));
    };
    let c2 = |c: &[f64]| vector::<2>(c, i, "center", CENTER).map(Vector2::from);
    match table {
        PathTable::Circle {
            center,
            radius,
            scale,
            phase,
        } => {
            Path2::circle(c2(center)?, *radius, *scale, phase.unwrap_or(0.0)).map_err(path_fail(i))
        }
        PathTable::Line { center, direction } => {
            let center = c2(center)?;
            let d = vector::<2>(
                direction,
                i,
                "direction",
                "2 ([x, y]: unicycle paths are planar)",
            )?;
            Path2::line(center, Vector2::from(d)).map_err(path_fail(i))
        }
        PathTable::Lemniscate {
            center,
            a,
            scale,
            phase,
        } => Path2::lemniscate(c2(center)?, *a, *scale, phase.unwrap_or(0.0)).map_err(path_fail(i)),
        PathTable::Helix { .. } => Err((
            path_key(i, "kind"),
            Invalid::PathNotForVehicle {
                kind: "helix",
                vehicle: "unicycle",
            },
        )),
    }
}

fn path3(table: Option<&PathTable>, i: usize) -> Result<Path3, Fail> {
    const CENTER: &str = "3 ([x, y, z], NED: quadrotor paths are in space)";
    let Some(table) = table else {
        return Err(path_missing(i, "vehicle = \"quadrotor\""));
    };
    let c3 = |c: &[f64]| vector::<3>(c, i, "center", CENTER).map(Vector3::from);
    match table {
        PathTable::Circle {
            center,
            radius,
            scale,
            phase,
        } => {
            Path3::circle(c3(center)?, *radius, *scale, phase.unwrap_or(0.0)).map_err(path_fail(i))
        }
        PathTable::Line { center, direction } => {
            let center = c3(center)?;
            let d = vector::<3>(direction, i, "direction", "3 ([x, y, z], NED)")?;
            Path3::line(center, Vector3::from(d)).map_err(path_fail(i))
        }
        PathTable::Lemniscate {
            center,
            a,
            scale,
            phase,
        } => Path3::lemniscate(c3(center)?, *a, *scale, phase.unwrap_or(0.0)).map_err(path_fail(i)),
        PathTable::Helix {
            center,
            radius,
            scale,
            climb,
            phase,
        } => Path3::helix(c3(center)?, *radius, *scale, *climb, phase.unwrap_or(0.0))
            .map_err(path_fail(i)),
    }
}
