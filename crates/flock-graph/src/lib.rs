//! Weighted directed communication graphs, Laplacians and spectra for flock formations.
