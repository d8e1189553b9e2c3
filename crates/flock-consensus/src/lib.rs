//! Agreement protocol and the cooperative path-following speed assignment on the path parameters.
