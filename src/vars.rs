//! Variable metadata shared by the generated tables (see build.rs) and the FMI layer.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
    /// A computed variable that is no output (state derivatives, event indicators).
    Local,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// What the XML says about one variable.
#[derive(Debug)]
pub struct VarMeta {
    pub name: &'static str,
    pub vr: u32,
    pub causality: Causality,
    pub variability: Variability,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub unit: &'static str,
}

/// A variable is either settable (an input or a parameter) or an output.
pub enum Split<I, O> {
    Settable(I),
    Output(O),
}

/// A generated variable enum (one per FMU and type).
pub trait Var: Copy + 'static {
    /// The enum of the settable subset (inputs and parameters).
    type In: Copy;
    /// The enum of the outputs.
    type Out: Copy;
    /// Which of the two this variable is.
    fn split(self) -> Split<Self::In, Self::Out>;
    /// The Rust type of the values (f64, i32, bool).
    type Value: Copy;
    /// The XML's start value of a settable variable.
    fn start(v: Self::In) -> Self::Value;
    /// "Real", "Integer" or "Boolean", for messages.
    const KIND: &'static str;
    const ALL: &'static [Self];
    /// The settable subset, in XML order.
    const SETTABLE: &'static [Self::In];
    /// The variable a settable one is.
    fn of(v: Self::In) -> Self;
    fn from_vr(vr: u32) -> Option<Self>;
    fn meta(self) -> &'static VarMeta;
    fn settable(self) -> Option<Self::In> {
        match self.split() {
            Split::Settable(s) => Some(s),
            Split::Output(_) => None,
        }
    }
}
