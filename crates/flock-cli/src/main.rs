//! The `flock` command-line tool.
fn main() {}
