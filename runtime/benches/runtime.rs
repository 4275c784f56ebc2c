//! Placeholder created so the workspace manifest parses; the runtime author replaces it.
fn main() {}
