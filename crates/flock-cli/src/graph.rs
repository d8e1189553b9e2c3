//! `flock graph`: the formation graph of a scenario, its weights, Laplacian,
//! spectrum and weak points.

use crate::error::CliError;
use crate::format::{self, fixed, number};
use flock_graph::{DENSE_SPECTRUM_LIMIT, Graph, GraphError, Weighting};
use flock_sim::Scenario;
use std::io::Write;

/// Matrices and spectra are printed up to this many agents.
const PRINT_LIMIT: usize = 12;

/// Cut agents whose split groups are listed one by one.
const CUT_DETAIL_LIMIT: usize = 12;

/// Why a scenario has no `λ₂(L_W)` (the summary's `lambda2` is null).
pub(crate) fn lambda2_absent(scenario: &Scenario) -> String {
    match &scenario.formation {
        None => "no [formation]".into(),
        Some(_) if scenario.agents() < 2 => "single agent".into(),
        Some(_) if scenario.agents() > DENSE_SPECTRUM_LIMIT => {
            format!("not computed above {DENSE_SPECTRUM_LIMIT} agents")
        }
        Some(_) => "directed graph: L_W is not similar to a symmetric matrix".into(),
    }
}

/// `flock graph`.
pub(crate) fn graph(out: &mut dyn Write, arg: &str) -> Result<(), CliError> {
    let scenario = flock_sim::load(arg)?;
    let n = scenario.agents();
    let Some(formation) = &scenario.formation else {
        let who = if n == 1 {
            "its agent runs".to_owned()
        } else {
            format!("each of its {n} agents runs")
        };
        writeln!(
            out,
            "{}: no [formation]: {who} on its own (v_d = speed = {})",
            scenario.name,
            number(scenario.speed)
        )?;
        return Ok(());
    };
    let adjacency = &formation.graph;
    // Validated by load, so this does not fail; the message is the library's.
    let weights = formation
        .weights()
        .map_err(|reason| graph_error(&scenario, reason))?;

    writeln!(
        out,
        "{}: formation graph of {n} agents ({})",
        scenario.name,
        scenario.fleet.kind().name()
    )?;
    let symmetric = adjacency.is_symmetric();
    if symmetric {
        writeln!(
            out,
            "links: {} undirected edges ({} directed links)",
            adjacency.links() / 2,
            adjacency.links()
        )?;
        writeln!(out, "symmetric: yes (undirected, a_ij = a_ji)")?;
    } else {
        writeln!(
            out,
            "links: {} directed links (i receives from j)",
            adjacency.links()
        )?;
        writeln!(out, "symmetric: no (directed)")?;
    }
    let components = adjacency.components();
    if components.len() == 1 {
        writeln!(out, "connectivity: connected (1 component)")?;
    } else {
        writeln!(
            out,
            "connectivity: NOT connected, {} components: {}",
            components.len(),
            format::groups(&components)
        )?;
    }
    if !symmetric {
        let roots = adjacency.spanning_tree_roots();
        if roots.is_empty() {
            writeln!(
                out,
                "spanning tree: no directed spanning tree (agreement is not reached from every initial state)"
            )?;
        } else {
            writeln!(
                out,
                "spanning tree: roots [{}] (information from them reaches every agent)",
                format::agents(&roots)
            )?;
        }
    }
    let rule = match formation.weighting {
        Weighting::Degree => "degree (w_ij = a_ij / d_i, the thesis's 1/|N_i|)",
        Weighting::Unit => "unit (w_ij = a_ij)",
    };
    writeln!(
        out,
        "weights: {rule}, gain k_c = {}",
        number(formation.gain)
    )?;

    if n <= PRINT_LIMIT {
        writeln!(out, "Laplacian L_W = D_W - W:")?;
        write_laplacian(out, &weights)?;
    } else {
        writeln!(
            out,
            "Laplacian L_W: not printed for more than {PRINT_LIMIT} agents"
        )?;
    }
    match weights
        .algebraic_connectivity()
        .map_err(|reason| graph_error(&scenario, reason))?
    {
        Some(lambda2) => writeln!(out, "λ₂(L_W) = {}", number(lambda2))?,
        None => writeln!(out, "λ₂(L_W): none ({})", lambda2_absent(&scenario))?,
    }
    if n <= PRINT_LIMIT {
        write_spectrum(out, &weights).map_err(|e| match e {
            Spectrum::Io(e) => CliError::Stdout(e),
            Spectrum::Graph(reason) => graph_error(&scenario, reason),
        })?;
    }
    write_cut_agents(out, adjacency)?;
    Ok(())
}

fn graph_error(scenario: &Scenario, reason: impl Into<flock_sim::Invalid>) -> CliError {
    CliError::Sim(flock_sim::SimError::Invalid {
        key: format!("{}: formation", scenario.name),
        reason: reason.into(),
    })
}

/// The dense `L_W`, columns right-aligned, at most four decimals.
fn write_laplacian(out: &mut dyn Write, weights: &Graph) -> std::io::Result<()> {
    let l = weights.laplacian_dense();
    let n = weights.agents();
    let cells: Vec<Vec<String>> = (0..n)
        .map(|i| (0..n).map(|j| fixed(l[(i, j)], 4)).collect())
        .collect();
    let column = cells.iter().flatten().map(String::len).max().unwrap_or(1);
    for row in &cells {
        let row: Vec<String> = row.iter().map(|c| format!("{c:>column$}")).collect();
        writeln!(out, "  [ {} ]", row.join("  "))?;
    }
    Ok(())
}

enum Spectrum {
    Io(std::io::Error),
    Graph(GraphError),
}

/// All eigenvalues of `L_W` (real when `L_W` is symmetrisable, else complex).
fn write_spectrum(out: &mut dyn Write, weights: &Graph) -> Result<(), Spectrum> {
    let text: Vec<String> = match weights.real_laplacian_spectrum().map_err(Spectrum::Graph)? {
        Some(values) => values.iter().map(|v| fixed(*v, 6)).collect(),
        None => match weights.laplacian_eigenvalues().map_err(Spectrum::Graph)? {
            Some(values) => values
                .iter()
                .map(|z| {
                    let scale = z.re.abs().max(1.0);
                    if z.im.abs() <= 1e-12 * scale {
                        fixed(z.re, 6)
                    } else {
                        let sign = if z.im < 0.0 { '-' } else { '+' };
                        format!("{}{sign}{}i", fixed(z.re, 6), fixed(z.im.abs(), 6))
                    }
                })
                .collect(),
            None => return Ok(()),
        },
    };
    writeln!(out, "eigenvalues of L_W: {}", text.join(", ")).map_err(Spectrum::Io)
}

/// The agents whose loss splits the (undirected underlying) graph, with the
/// groups left behind.
fn write_cut_agents(out: &mut dyn Write, adjacency: &Graph) -> std::io::Result<()> {
    let cut = adjacency.cut_agents();
    if cut.is_empty() {
        if adjacency.agents() > 2 {
            writeln!(
                out,
                "no cut agents: losing any single agent leaves the others connected as they were"
            )?;
        }
        return Ok(());
    }
    if let [agent] = cut.as_slice() {
        writeln!(
            out,
            "warning: losing agent {} splits the formation:",
            agent + 1
        )?;
    } else {
        writeln!(
            out,
            "warning: losing any one of agents {} splits the formation:",
            format::agents(&cut)
        )?;
    }
    for &agent in cut.iter().take(CUT_DETAIL_LIMIT) {
        let groups = adjacency.components_without(Some(agent));
        writeln!(
            out,
            "  without agent {}: {}",
            agent + 1,
            format::groups(&groups)
        )?;
    }
    if cut.len() > CUT_DETAIL_LIMIT {
        writeln!(out, "  … and {} more", cut.len() - CUT_DETAIL_LIMIT)?;
    }
    Ok(())
}
