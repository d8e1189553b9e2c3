//! Project automation: `cargo xtask reproduce` and `cargo xtask bench`.
fn main() {}
