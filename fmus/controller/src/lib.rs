//! The FMU shell: exports the FMI 2.0 C API for one model (the crate name is the modelIdentifier).
#![allow(non_snake_case)]

clutch_fmu::export_fmi2!(clutch_fmu::models::controller::Controller);
