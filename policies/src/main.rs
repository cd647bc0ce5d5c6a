//! `tjunction-policies`: trains and evaluates tjunction's drivers.

fn main() {}
