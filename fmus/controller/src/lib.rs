//! The FMU shell: exports the FMI 2.0 and FMI 3.0 C APIs for one model (the crate name is the modelIdentifier).
#![allow(non_snake_case)]

clutch_fmu::export_fmi2!(clutch_fmu::models::controller::Controller);
clutch_fmu::export_fmi3!(clutch_fmu::models::controller::Controller);
