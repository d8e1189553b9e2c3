//! Lock-step runs: bridges and emulated vehicles on one simulated clock, every
//! message over real loopback UDP, deterministic and as fast as the machine
//! allows.
//!
//! Tick `k` at `t_k = k / rate`:
//!
//! 1. every bridge advances its agents' `(γ, γ̇)` to `t_k` and sends them to its
//!    neighbour peers ([`Bridge::begin_tick`]);
//! 2. every bridge waits (bounded, wall clock) for its vehicles' telemetry of
//!    `t_k` and its remote neighbours' messages of `t_k` ([`Bridge::wait_ready`]);
//! 3. every bridge evaluates the law and sends its setpoints ([`Bridge::finish_tick`]);
//! 4. every emulator waits (bounded) for the setpoint its bridge sent, then
//!    integrates over `[t_k, t_{k+1})` with it held, sending the telemetry of
//!    `t_{k+1}` ([`Emulator::advance`]).
//!
//! So the loop is MATH.md §6's sampled-data scheme with the setpoint period as
//! its step, run across sockets. The waits only absorb socket latency: what is
//! used at each tick does not depend on timing, so runs repeat exactly. (A
//! bridge whose neighbour has gone silent waits for it until it is stale in
//! simulated time, which costs the wall-clock timeout once per tick.)

use std::time::Duration;

use crate::bridge::Bridge;
use crate::emulator::Emulator;

/// One emulated vehicle and the bridge agent that flies it.
#[derive(Debug)]
pub struct LockstepVehicle {
    /// The vehicle.
    pub emulator: Emulator,
    /// Index of the bridge in [`Lockstep::bridges`].
    pub bridge: usize,
    /// The agent (0-based) it is.
    pub agent: usize,
}

/// Bridges and emulators stepped together (see the module docs).
#[derive(Debug)]
pub struct Lockstep {
    /// The bridges.
    pub bridges: Vec<Bridge>,
    /// The vehicles.
    pub vehicles: Vec<LockstepVehicle>,
    period: f64,
    k: u64,
    wait: Duration,
}

impl Lockstep {
    /// A run at `rate` ticks per second (the bridges' setpoint rate), waiting at
    /// most `wait` of wall time for each message.
    pub fn new(
        bridges: Vec<Bridge>,
        vehicles: Vec<LockstepVehicle>,
        rate: f64,
        wait: Duration,
    ) -> Self {
        Self {
            bridges,
            vehicles,
            period: 1.0 / rate,
            k: 0,
            wait,
        }
    }

    /// The current tick's time `t_k` (s).
    pub fn time(&self) -> f64 {
        self.k as f64 * self.period
    }

    /// The tick period (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The tick counter `k`.
    pub fn tick_count(&self) -> u64 {
        self.k
    }

    /// One tick.
    pub fn step(&mut self) {
        let now = self.time();
        for b in &mut self.bridges {
            b.begin_tick(now);
        }
        for b in &mut self.bridges {
            b.wait_ready(now, self.wait);
        }
        for b in &mut self.bridges {
            b.finish_tick(now);
        }
        for v in &mut self.vehicles {
            let expected = self
                .bridges
                .get(v.bridge)
                .is_some_and(|b| b.sent_setpoint(v.agent));
            if expected {
                let before = v.emulator.stats().setpoints + v.emulator.stats().rejected_setpoints;
                v.emulator.poll_until(self.wait, |e| {
                    e.stats().setpoints + e.stats().rejected_setpoints > before
                });
            } else {
                v.emulator.poll();
            }
        }
        for v in &mut self.vehicles {
            v.emulator.advance(self.period);
        }
        self.k += 1;
    }

    /// Steps until `t_k ≥ seconds` or `stop(self)` holds, calling `observe`
    /// after every tick.
    pub fn run_until(
        &mut self,
        seconds: f64,
        mut observe: impl FnMut(&mut Self),
        stop: impl Fn(&Self) -> bool,
    ) {
        while self.time() < seconds - 1e-9 && !stop(self) {
            self.step();
            observe(self);
        }
    }
}
