//! `tjunction-app`: the interactive sandbox viewer.

fn main() {}
