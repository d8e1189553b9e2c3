//! Deterministic SVG figures of flock runs (plotters, SVG backend only).
