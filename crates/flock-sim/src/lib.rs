//! Thin simulator: scenario files, the sampled-data stepping loop and result files.
