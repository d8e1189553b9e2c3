//! The `(γ, γ̇)` neighbour exchange: a small versioned UDP message and the
//! receiver's table of what each neighbour last said.
//!
//! # Wire format, version 1
//!
//! One message per datagram, exactly [`GAMMA_MESSAGE_LEN`] = 36 bytes, all
//! numbers little endian:
//!
//! | offset | size | field | meaning |
//! |---|---|---|---|
//! | 0 | 4 | magic | the bytes `F L K G` (`0x46 0x4C 0x4B 0x47`) |
//! | 4 | 1 | version | 1 |
//! | 5 | 1 | flags | 0 (reserved; receivers of version 1 ignore it) |
//! | 6 | 2 | agent | `u16`, the sender's agent number, 1-based as in scenario files |
//! | 8 | 4 | sequence | `u32`, increases by one per message of that agent |
//! | 12 | 8 | send time | `f64`, seconds on the sender's bridge clock |
//! | 20 | 8 | γ | `f64`, path parameter |
//! | 28 | 8 | γ̇ | `f64`, its rate |
//!
//! A datagram of another length, magic or version, agent 0, or a non-finite
//! number is rejected whole ([`GammaDecodeError`]) and never reaches the
//! consensus. A later version may append fields; it will change `version`.
//!
//! # Receiving (SCENARIOS.md "Networks", across processes)
//!
//! A receiver keeps, per neighbour, the message with the highest sequence it
//! got (a lower or equal sequence is a duplicate or arrived out of order and is
//! dropped, unless the neighbour had gone stale: then the sender may have
//! restarted and its new count is taken). Before anything arrives it holds the
//! neighbour's scenario values `(γ₀, 0)`, as the network models do.
//!
//! A neighbour is **stale** when nothing has arrived from it for longer than the
//! bridge's neighbour timeout (measured from the last receipt, or from the
//! bridge's start if nothing came yet). What the consensus then uses is the
//! [`StalePolicy`]:
//!
//! * [`Hold`](StalePolicy::Hold) — the last values, as received (the default;
//!   the formation waits for a member that fell silent);
//! * [`Extrapolate`](StalePolicy::Extrapolate) — `γ + γ̇·(t − t_received)` and
//!   `γ̇`, fresh or stale (measured on the receiver's clock, so no clock
//!   synchronisation is needed; the send time is only carried for diagnostics
//!   and for lock-step runs);
//! * [`Drop`](StalePolicy::Drop) — the last values while fresh; once stale the
//!   link is removed from the sum and degree weights renormalise over the links
//!   that remain (SCENARIOS.md's rule for links that vanish).

/// The four magic bytes that open every message.
pub const GAMMA_MAGIC: [u8; 4] = *b"FLKG";
/// The wire-format version this crate writes and reads.
pub const GAMMA_VERSION: u8 = 1;
/// The fixed size of a version-1 message in bytes.
pub const GAMMA_MESSAGE_LEN: usize = 36;

/// One agent's `(γ, γ̇)` announcement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GammaMessage {
    /// The sender, 1-based.
    pub agent: u16,
    /// Per-sender message counter.
    pub sequence: u32,
    /// Send time on the sender's bridge clock (s).
    pub send_time: f64,
    /// Path parameter γ.
    pub gamma: f64,
    /// Its rate γ̇.
    pub gamma_dot: f64,
}

/// Why a datagram is not a valid neighbour message.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GammaDecodeError {
    /// Not 36 bytes.
    #[error("neighbour message of {0} bytes, expected {GAMMA_MESSAGE_LEN}")]
    Length(usize),
    /// The first four bytes are not `FLKG`.
    #[error("neighbour message without the FLKG magic")]
    Magic,
    /// A version this crate does not read.
    #[error("neighbour message version {0}, expected {GAMMA_VERSION}")]
    Version(u8),
    /// Agent number 0 (agents are numbered from 1).
    #[error("neighbour message from agent 0 (agents are numbered from 1)")]
    AgentZero,
    /// A NaN or infinite number.
    #[error("neighbour message with a non-finite {0}")]
    NonFinite(&'static str),
}

impl GammaMessage {
    /// The 36 bytes of the message.
    #[must_use]
    pub fn encode(&self) -> [u8; GAMMA_MESSAGE_LEN] {
        let mut out = [0u8; GAMMA_MESSAGE_LEN];
        out[0..4].copy_from_slice(&GAMMA_MAGIC);
        out[4] = GAMMA_VERSION;
        out[5] = 0;
        out[6..8].copy_from_slice(&self.agent.to_le_bytes());
        out[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        out[12..20].copy_from_slice(&self.send_time.to_le_bytes());
        out[20..28].copy_from_slice(&self.gamma.to_le_bytes());
        out[28..36].copy_from_slice(&self.gamma_dot.to_le_bytes());
        out
    }

    /// Decodes one datagram.
    ///
    /// # Errors
    /// [`GammaDecodeError`] for anything but a well-formed version-1 message.
    pub fn decode(bytes: &[u8]) -> Result<Self, GammaDecodeError> {
        let bytes: &[u8; GAMMA_MESSAGE_LEN] = bytes
            .try_into()
            .map_err(|_| GammaDecodeError::Length(bytes.len()))?;
        if bytes[0..4] != GAMMA_MAGIC {
            return Err(GammaDecodeError::Magic);
        }
        if bytes[4] != GAMMA_VERSION {
            return Err(GammaDecodeError::Version(bytes[4]));
        }
        let f64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            f64::from_le_bytes(b)
        };
        let agent = u16::from_le_bytes([bytes[6], bytes[7]]);
        if agent == 0 {
            return Err(GammaDecodeError::AgentZero);
        }
        let message = Self {
            agent,
            sequence: u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]),
            send_time: f64_at(12),
            gamma: f64_at(20),
            gamma_dot: f64_at(28),
        };
        for (name, value) in [
            ("send time", message.send_time),
            ("gamma", message.gamma),
            ("gamma_dot", message.gamma_dot),
        ] {
            if !value.is_finite() {
                return Err(GammaDecodeError::NonFinite(name));
            }
        }
        Ok(message)
    }
}

/// What the consensus uses for a neighbour that has fallen silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StalePolicy {
    /// Keep using its last values.
    #[default]
    Hold,
    /// Advance its last γ with its last γ̇ (also while fresh).
    Extrapolate,
    /// Remove the link once stale (degree weights renormalise).
    Drop,
}

impl StalePolicy {
    /// The policy named `hold`, `extrapolate` or `drop`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "hold" => Some(Self::Hold),
            "extrapolate" => Some(Self::Extrapolate),
            "drop" => Some(Self::Drop),
            _ => None,
        }
    }

    /// The policy's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Extrapolate => "extrapolate",
            Self::Drop => "drop",
        }
    }
}

/// The last message kept from one neighbour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Received {
    pub(crate) message: GammaMessage,
    /// Receiver's clock at receipt.
    pub(crate) received_at: f64,
}

/// What happened to an offered message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Offer {
    /// Kept as the neighbour's latest.
    Accepted,
    /// Older than (or the same as) what is kept.
    Old,
    /// From an agent number the scenario does not have.
    UnknownAgent,
}

/// Per-agent view of the neighbours' announcements (0-based agent indices).
#[derive(Debug, Clone)]
pub(crate) struct NeighbourTable {
    initial_gamma: Vec<f64>,
    last: Vec<Option<Received>>,
    started_at: f64,
}

impl NeighbourTable {
    pub(crate) fn new(initial_gamma: Vec<f64>, started_at: f64) -> Self {
        let n = initial_gamma.len();
        Self {
            initial_gamma,
            last: vec![None; n],
            started_at,
        }
    }

    /// Seconds since agent `j` was last heard (or since the start).
    pub(crate) fn age(&self, j: usize, now: f64) -> f64 {
        now - self.last[j].map_or(self.started_at, |r| r.received_at)
    }

    pub(crate) fn is_stale(&self, j: usize, now: f64, timeout: f64) -> bool {
        self.age(j, now) > timeout
    }

    pub(crate) fn latest(&self, j: usize) -> Option<&Received> {
        self.last.get(j).and_then(Option::as_ref)
    }

    pub(crate) fn offer(&mut self, message: GammaMessage, now: f64, timeout: f64) -> Offer {
        let j = usize::from(message.agent) - 1;
        if j >= self.last.len() {
            return Offer::UnknownAgent;
        }
        let stale = self.is_stale(j, now, timeout);
        match &self.last[j] {
            Some(kept) if message.sequence <= kept.message.sequence && !stale => Offer::Old,
            _ => {
                self.last[j] = Some(Received {
                    message,
                    received_at: now,
                });
                Offer::Accepted
            }
        }
    }

    /// `(γ_j, γ̇_j)` as the consensus should use them at `now`, or `None` when
    /// the link is dropped.
    pub(crate) fn value(
        &self,
        j: usize,
        now: f64,
        policy: StalePolicy,
        timeout: f64,
    ) -> Option<(f64, f64)> {
        let stale = self.is_stale(j, now, timeout);
        match (self.last[j], policy) {
            (_, StalePolicy::Drop) if stale => None,
            (None, _) => Some((self.initial_gamma[j], 0.0)),
            (Some(r), StalePolicy::Extrapolate) => Some((
                r.message.gamma + r.message.gamma_dot * (now - r.received_at),
                r.message.gamma_dot,
            )),
            (Some(r), _) => Some((r.message.gamma, r.message.gamma_dot)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(agent: u16, sequence: u32, gamma: f64) -> GammaMessage {
        GammaMessage {
            agent,
            sequence,
            send_time: 1.5,
            gamma,
            gamma_dot: 0.75,
        }
    }

    #[test]
    fn wire_format_is_fixed_and_little_endian() {
        let m = GammaMessage {
            agent: 3,
            sequence: 0x0102_0304,
            send_time: 2.0,
            gamma: -1.0,
            gamma_dot: 0.5,
        };
        let bytes = m.encode();
        assert_eq!(bytes.len(), 36);
        assert_eq!(&bytes[0..6], b"FLKG\x01\x00");
        assert_eq!(&bytes[6..8], &[3, 0]);
        assert_eq!(&bytes[8..12], &[4, 3, 2, 1]);
        assert_eq!(&bytes[12..20], &2.0f64.to_le_bytes());
        assert_eq!(&bytes[20..28], &(-1.0f64).to_le_bytes());
        assert_eq!(&bytes[28..36], &0.5f64.to_le_bytes());
        assert_eq!(GammaMessage::decode(&bytes), Ok(m));
    }

    #[test]
    fn malformed_messages_are_rejected() {
        let good = message(2, 7, 1.0).encode();
        assert_eq!(
            GammaMessage::decode(&good[..35]),
            Err(GammaDecodeError::Length(35))
        );
        let mut long = good.to_vec();
        long.push(0);
        assert_eq!(
            GammaMessage::decode(&long),
            Err(GammaDecodeError::Length(37))
        );
        let mut bad = good;
        bad[0] = b'X';
        assert_eq!(GammaMessage::decode(&bad), Err(GammaDecodeError::Magic));
        let mut bad = good;
        bad[4] = 2;
        assert_eq!(
            GammaMessage::decode(&bad),
            Err(GammaDecodeError::Version(2))
        );
        let mut bad = good;
        bad[6] = 0;
        assert_eq!(GammaMessage::decode(&bad), Err(GammaDecodeError::AgentZero));
        let mut bad = good;
        bad[20..28].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(
            GammaMessage::decode(&bad),
            Err(GammaDecodeError::NonFinite("gamma"))
        );
        let mut bad = good;
        bad[28..36].copy_from_slice(&f64::INFINITY.to_le_bytes());
        assert_eq!(
            GammaMessage::decode(&bad),
            Err(GammaDecodeError::NonFinite("gamma_dot"))
        );
        // Flags are reserved and ignored.
        let mut flagged = good;
        flagged[5] = 0xff;
        assert!(GammaMessage::decode(&flagged).is_ok());
    }

    #[test]
    fn newest_sequence_wins_and_restarts_are_taken_after_staleness() {
        let mut table = NeighbourTable::new(vec![0.0, 4.0], 0.0);
        // Nothing yet: the scenario's γ₀ and 0.
        assert_eq!(
            table.value(1, 0.1, StalePolicy::Hold, 0.5),
            Some((4.0, 0.0))
        );
        assert_eq!(table.offer(message(2, 5, 1.0), 0.2, 0.5), Offer::Accepted);
        assert_eq!(table.offer(message(2, 4, 9.0), 0.3, 0.5), Offer::Old);
        assert_eq!(table.offer(message(2, 5, 9.0), 0.3, 0.5), Offer::Old);
        assert_eq!(
            table.value(1, 0.3, StalePolicy::Hold, 0.5),
            Some((1.0, 0.75))
        );
        assert_eq!(
            table.offer(message(3, 1, 0.0), 0.3, 0.5),
            Offer::UnknownAgent
        );
        // Silent for more than the timeout: a lower sequence is a restart.
        assert_eq!(table.offer(message(2, 0, 2.0), 1.0, 0.5), Offer::Accepted);
        assert_eq!(
            table.value(1, 1.0, StalePolicy::Hold, 0.5),
            Some((2.0, 0.75))
        );
    }

    #[test]
    fn stale_policies() {
        let mut table = NeighbourTable::new(vec![0.0, 0.0], 0.0);
        table.offer(message(2, 1, 1.0), 1.0, 0.5);
        // Fresh.
        assert_eq!(
            table.value(1, 1.2, StalePolicy::Hold, 0.5),
            Some((1.0, 0.75))
        );
        assert_eq!(
            table.value(1, 1.2, StalePolicy::Drop, 0.5),
            Some((1.0, 0.75))
        );
        let (g, gd) = table.value(1, 1.2, StalePolicy::Extrapolate, 0.5).unwrap();
        assert!((g - 1.15).abs() < 1e-12 && gd == 0.75);
        // Stale at 2.0 s (1 s since the last receipt > 0.5 s).
        assert!(table.is_stale(1, 2.0, 0.5));
        assert_eq!(
            table.value(1, 2.0, StalePolicy::Hold, 0.5),
            Some((1.0, 0.75))
        );
        assert_eq!(table.value(1, 2.0, StalePolicy::Drop, 0.5), None);
        let (g, _) = table.value(1, 2.0, StalePolicy::Extrapolate, 0.5).unwrap();
        assert!((g - 1.75).abs() < 1e-12);
        // Never heard from at all, past the timeout from the start.
        assert_eq!(table.value(0, 2.0, StalePolicy::Drop, 0.5), None);
        assert_eq!(
            table.value(0, 2.0, StalePolicy::Hold, 0.5),
            Some((0.0, 0.0))
        );
        for p in [
            StalePolicy::Hold,
            StalePolicy::Extrapolate,
            StalePolicy::Drop,
        ] {
            assert_eq!(StalePolicy::from_name(p.name()), Some(p));
        }
        assert_eq!(StalePolicy::from_name("keep"), None);
    }
}
