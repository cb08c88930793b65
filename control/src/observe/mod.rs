//! Observer: what the laws take for the state besides the position. The velocity through
//! the paper's filter ([`velocity`]), and the air x3 ([`air`]).

pub mod air;
pub mod velocity;
