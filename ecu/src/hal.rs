//! The traits the control task needs from a board. QEMU's board lives in `src/board/`;
//! a real ECU implements the same traits over its ADC, GPIO/low-side drivers and watchdog.

/// One raw ADC sample of a channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RawSample {
    /// ADC counts.
    pub counts: u16,
    /// Control periods since this conversion was refreshed (0 = converted this period).
    pub age: u32,
}

/// The two sensors of the actuator.
pub trait Sensors {
    /// Piston position channel.
    fn position(&mut self) -> RawSample;
    /// Chamber pressure channel.
    fn pressure(&mut self) -> RawSample;
}

/// The two valve drivers. The task calls [`ValveOutputs::set_supply`] and
/// [`ValveOutputs::set_exhaust`] in break-before-make order (the valve that closes first), so
/// no write sequence ever has both commanded open.
pub trait ValveOutputs {
    /// Supply (fill) valve coil on/off.
    fn set_supply(&mut self, open: bool);
    /// Exhaust (vent) valve coil on/off.
    fn set_exhaust(&mut self, open: bool);
}

/// Independent watchdog: fed only at the end of a healthy control period.
pub trait Watchdog {
    /// Restart the watchdog's countdown.
    fn feed(&mut self);
}
