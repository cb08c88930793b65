//! The two bindings: each ties one model crate to its generated variable table.

pub mod actuator;
pub mod controller;
