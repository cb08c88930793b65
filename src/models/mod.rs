//! The two bindings: each ties one model crate to its generated variable table.

/// The items of [`crate::layer::Model`] that a binding takes from its generated table (build.rs):
/// the same for both bindings, so written once.
macro_rules! generated_model_items {
    ($table:ident) => {
        type Real = crate::generated::$table::Real;
        type Integer = crate::generated::$table::Integer;
        type Boolean = crate::generated::$table::Boolean;
        const MODEL_IDENTIFIER: &'static str = crate::generated::$table::MODEL_IDENTIFIER;
        const GUID: &'static str = crate::generated::$table::GUID;
        const LOG_CATEGORIES: &'static [&'static str] = crate::generated::$table::LOG_CATEGORIES;
        const MODEL_EXCHANGE: bool = crate::generated::$table::MODEL_EXCHANGE;
        const CONTINUOUS_STATES: usize = crate::generated::$table::CONTINUOUS_STATES.len();
        const EVENT_INDICATORS: usize = crate::generated::$table::EVENT_INDICATORS.len();
    };
}

pub mod actuator;
pub mod controller;
