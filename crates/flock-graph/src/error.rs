//! Errors of graph construction and spectral computations.

/// Everything that can go wrong when building or analysing a [`Graph`](crate::Graph).
///
/// Agents are named in messages by their **1-based number** (agent 1 … agent n),
/// as in scenario files, even though the Rust API indexes agents from 0.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    /// A graph needs at least one agent.
    #[error("a graph needs at least one agent, got 0")]
    Empty,
    /// An agent index outside `0..n` (reported 1-based).
    #[error("agent {agent} is out of range: the graph has {n} agents (numbered 1 to {n})")]
    AgentOutOfRange {
        /// The offending agent, 1-based (0 when a 1-based input gave 0).
        agent: usize,
        /// Number of agents.
        n: usize,
    },
    /// A link from an agent to itself.
    #[error("self-loop at agent {agent}: an agent cannot receive from itself")]
    SelfLoop {
        /// The agent, 1-based.
        agent: usize,
    },
    /// A weight that is negative, NaN or infinite.
    #[error("weight a[{i}][{j}] = {weight} is invalid: weights must be finite and non-negative")]
    InvalidWeight {
        /// Receiving agent, 1-based.
        i: usize,
        /// Sending agent, 1-based.
        j: usize,
        /// The offending value.
        weight: f64,
    },
    /// The same link given twice.
    #[error("link {i} <- {j} is given more than once")]
    DuplicateLink {
        /// Receiving agent, 1-based.
        i: usize,
        /// Sending agent, 1-based.
        j: usize,
    },
    /// An adjacency matrix with the wrong number of rows.
    #[error("adjacency matrix has {rows} rows, expected {n} (one per agent)")]
    WrongRowCount {
        /// Rows found.
        rows: usize,
        /// Rows expected.
        n: usize,
    },
    /// An adjacency row with the wrong number of entries.
    #[error("adjacency row {row} has {len} entries, expected {n} (the matrix must be square)")]
    NotSquare {
        /// The row, 1-based.
        row: usize,
        /// Entries found.
        len: usize,
        /// Entries expected.
        n: usize,
    },
    /// More than one way of giving the graph was used at once.
    #[error("more than one graph source given ({sources}): give exactly one")]
    MultipleSources {
        /// The sources found, comma-separated.
        sources: String,
    },
    /// No way of giving the graph was used.
    #[error("no graph source given: give one of graph, edges, arcs, adjacency")]
    NoSource,
    /// A named topology that does not exist.
    #[error("unknown topology {name:?}: expected one of complete, line, ring, star")]
    UnknownTopology {
        /// The name given.
        name: String,
    },
    /// A vector whose length does not match the number of agents.
    #[error("{what} has length {len}, expected {n} (one entry per agent)")]
    LengthMismatch {
        /// Which vector.
        what: &'static str,
        /// Its length.
        len: usize,
        /// Number of agents.
        n: usize,
    },
    /// A non-finite or non-positive gain.
    #[error("gain {gain} is invalid: it must be finite and positive")]
    InvalidGain {
        /// The offending gain.
        gain: f64,
    },
    /// The eigenvalue solver did not converge.
    #[error("the eigenvalue solver did not converge for a {n}-agent Laplacian")]
    NoConvergence {
        /// Number of agents.
        n: usize,
    },
}
