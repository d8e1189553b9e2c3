//! Spectra of Laplacians (dense, via faer).

use crate::{Graph, GraphError};

/// Largest number of agents for which the dense spectral routines run: above
/// it they return `Ok(None)` instead of an `O(n³)` dense eigendecomposition.
pub const DENSE_SPECTRUM_LIMIT: usize = 500;

/// A complex eigenvalue `re + i·im`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eigenvalue {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Graph {
    /// All eigenvalues of `L = D − A` (complex in general for directed graphs),
    /// sorted by real part then imaginary part. `Ok(None)` above
    /// [`DENSE_SPECTRUM_LIMIT`] agents.
    ///
    /// # Errors
    /// [`GraphError::NoConvergence`] if the eigenvalue solver fails.
    pub fn laplacian_eigenvalues(&self) -> Result<Option<Vec<Eigenvalue>>, GraphError> {
        let n = self.agents();
        if n > DENSE_SPECTRUM_LIMIT {
            return Ok(None);
        }
        let l = self.laplacian_dense();
        let mut values: Vec<Eigenvalue> = l
            .eigenvalues()
            .map_err(|_| GraphError::NoConvergence { n })?
            .into_iter()
            .map(|z| Eigenvalue { re: z.re, im: z.im })
            .collect();
        values.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        Ok(Some(values))
    }

    /// The eigenvalues of `L` in increasing order when they are all real
    /// because `L` is similar to a symmetric matrix, else `Ok(None)` (also
    /// above [`DENSE_SPECTRUM_LIMIT`] agents).
    ///
    /// `L` is symmetrisable when positive `π` exist with `π_i a_ij = π_j a_ji`
    /// (detailed balance); then `S = Π^{1/2} L Π^{−1/2}` is symmetric with the
    /// same spectrum. This covers symmetric graphs (`π = 1`) and the
    /// degree-normalised weights `a_ij / d_i` of a symmetric adjacency
    /// (`π = d`), the weights the thesis's protocol uses. `π` is found by one
    /// traversal per component and checked on every link: `O(n + links)`
    /// before the dense solve.
    ///
    /// # Errors
    /// [`GraphError::NoConvergence`] if the eigenvalue solver fails.
    pub fn real_laplacian_spectrum(&self) -> Result<Option<Vec<f64>>, GraphError> {
        let n = self.agents();
        if n > DENSE_SPECTRUM_LIMIT {
            return Ok(None);
        }
        let Some(pi) = self.detailed_balance() else {
            return Ok(None);
        };
        let sqrt_pi: Vec<f64> = pi.iter().map(|p| p.sqrt()).collect();
        let mut s = faer::Mat::<f64>::zeros(n, n);
        for i in 0..n {
            let mut d = 0.0;
            for (j, w) in self.in_neighbours(i) {
                s[(i, j)] = -w * sqrt_pi[i] / sqrt_pi[j];
                d += w;
            }
            s[(i, i)] = d;
        }
        // Exact symmetry for the solver (the two halves agree to rounding).
        for i in 0..n {
            for j in 0..i {
                let m = 0.5 * (s[(i, j)] + s[(j, i)]);
                s[(i, j)] = m;
                s[(j, i)] = m;
            }
        }
        let mut values = s
            .self_adjoint_eigenvalues(faer::Side::Lower)
            .map_err(|_| GraphError::NoConvergence { n })?;
        values.sort_by(f64::total_cmp);
        Ok(Some(values))
    }

    /// The algebraic connectivity `λ₂(L)`: the second-smallest eigenvalue of a
    /// symmetrisable Laplacian (see [`Graph::real_laplacian_spectrum`]).
    /// `Ok(None)` for a single agent, a graph whose Laplacian is not
    /// symmetrisable (a genuinely directed graph), or above
    /// [`DENSE_SPECTRUM_LIMIT`] agents. Zero exactly when the graph is
    /// disconnected (up to rounding).
    ///
    /// # Errors
    /// [`GraphError::NoConvergence`] if the eigenvalue solver fails.
    pub fn algebraic_connectivity(&self) -> Result<Option<f64>, GraphError> {
        if self.agents() < 2 {
            return Ok(None);
        }
        Ok(self
            .real_laplacian_spectrum()?
            .and_then(|values| values.get(1).copied()))
    }

    /// The largest eigenvalue of a symmetrisable Laplacian (`λ_max`), which
    /// sets the delay margin `π / (2 λ_max)` of the delayed agreement protocol.
    ///
    /// # Errors
    /// [`GraphError::NoConvergence`] if the eigenvalue solver fails.
    pub fn largest_laplacian_eigenvalue(&self) -> Result<Option<f64>, GraphError> {
        Ok(self
            .real_laplacian_spectrum()?
            .and_then(|values| values.last().copied()))
    }

    /// Positive `π` with `π_i a_ij = π_j a_ji` for every link, if they exist
    /// (normalised to `π = 1` at the smallest agent of each component).
    fn detailed_balance(&self) -> Option<Vec<f64>> {
        let n = self.agents();
        let mut pi = vec![0.0; n];
        // Every link must have its reverse for detailed balance to hold.
        for i in 0..n {
            if self.in_neighbours(i).any(|(j, _)| self.weight(j, i) == 0.0) {
                return None;
            }
        }
        let mut stack = Vec::new();
        for start in 0..n {
            if pi[start] != 0.0 {
                continue;
            }
            pi[start] = 1.0;
            stack.push(start);
            while let Some(i) = stack.pop() {
                for (j, a_ij) in self.in_neighbours(i) {
                    // π_j = π_i a_ij / a_ji.
                    let candidate = pi[i] * a_ij / self.weight(j, i);
                    if pi[j] == 0.0 {
                        pi[j] = candidate;
                        stack.push(j);
                    } else if (pi[j] - candidate).abs() > 1e-9 * pi[j].max(candidate) {
                        return None;
                    }
                }
            }
        }
        pi.iter().all(|p| p.is_finite() && *p > 0.0).then_some(pi)
    }
}

#[cfg(test)]
mod tests {
    use crate::{Graph, Weighting};
    use std::f64::consts::PI;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-10 * b.abs().max(1.0)
    }

    #[test]
    fn known_algebraic_connectivities() {
        for n in 2..12 {
            let nf = n as f64;
            let k = Graph::complete(n)
                .unwrap()
                .algebraic_connectivity()
                .unwrap()
                .unwrap();
            assert!(close(k, nf), "K_{n}: {k}");
            let p = Graph::line(n)
                .unwrap()
                .algebraic_connectivity()
                .unwrap()
                .unwrap();
            assert!(close(p, 2.0 - 2.0 * (PI / nf).cos()), "P_{n}: {p}");
            if n >= 3 {
                let c = Graph::ring(n)
                    .unwrap()
                    .algebraic_connectivity()
                    .unwrap()
                    .unwrap();
                assert!(close(c, 2.0 - 2.0 * (2.0 * PI / nf).cos()), "C_{n}: {c}");
            }
        }
        assert_eq!(
            Graph::complete(1)
                .unwrap()
                .algebraic_connectivity()
                .unwrap(),
            None
        );
    }

    #[test]
    fn degree_weights_of_a_symmetric_graph_have_a_real_spectrum() {
        // Normalised Laplacian of the path P_n: eigenvalues 1 − cos(kπ/(n−1)).
        let n = 6;
        let w = Graph::line(n)
            .unwrap()
            .weighted(Weighting::Degree, 1.0)
            .unwrap();
        assert!(!w.is_symmetric());
        let values = w.real_laplacian_spectrum().unwrap().unwrap();
        for (k, v) in values.iter().enumerate() {
            let expected = 1.0 - (k as f64 * PI / (n as f64 - 1.0)).cos();
            assert!(close(*v, expected), "{k}: {v} vs {expected}");
        }
    }

    #[test]
    fn figure_2_5_spectra() {
        // (a) complete: 0, 3, 3. (b) directed 3-cycle: 0 and 3/2 ± i√3/2.
        // (c) two followers of agent 1: 0, 1, 1.
        let a = Graph::complete(3)
            .unwrap()
            .laplacian_eigenvalues()
            .unwrap()
            .unwrap();
        let b = Graph::from_arcs(3, &[(0, 2), (1, 0), (2, 1)])
            .unwrap()
            .laplacian_eigenvalues()
            .unwrap()
            .unwrap();
        let c = Graph::from_arcs(3, &[(1, 0), (2, 0)])
            .unwrap()
            .laplacian_eigenvalues()
            .unwrap()
            .unwrap();
        let re = |v: &[crate::Eigenvalue]| v.iter().map(|z| z.re).collect::<Vec<_>>();
        for (got, want) in re(&a).iter().zip([0.0, 3.0, 3.0]) {
            assert!((got - want).abs() < 1e-10);
        }
        assert!(b[0].re.abs() < 1e-10 && b[0].im.abs() < 1e-10);
        assert!((b[1].re - 1.5).abs() < 1e-10 && (b[1].im + 3f64.sqrt() / 2.0).abs() < 1e-10);
        assert!((b[2].re - 1.5).abs() < 1e-10 && (b[2].im - 3f64.sqrt() / 2.0).abs() < 1e-10);
        for (got, want) in re(&c).iter().zip([0.0, 1.0, 1.0]) {
            assert!((got - want).abs() < 1e-10);
        }
        // Directed graphs have no real λ₂ here.
        assert_eq!(
            Graph::from_arcs(3, &[(1, 0), (2, 0)])
                .unwrap()
                .algebraic_connectivity()
                .unwrap(),
            None
        );
    }

    #[test]
    fn disconnected_graph_has_zero_lambda2() {
        let g = Graph::from_edges(4, &[(0, 1), (2, 3)]).unwrap();
        assert!(g.algebraic_connectivity().unwrap().unwrap().abs() < 1e-12);
    }
}
