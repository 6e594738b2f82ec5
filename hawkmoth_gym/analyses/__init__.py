"""The study's analyses (MODEL.md §7), driving the Rust simulator from Python."""
