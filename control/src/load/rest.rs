//! Rest detection: when a sample tells the load (eq. 2 at rest: fl(x1) = A·(p − P0)).

use crate::params::Params;
use crate::real::Real;

/// Decides when a sample is informative for the load estimate: valves closed for longer
/// than the dead time plus a settling time, the position within ±pos_tol of where it was
/// when the still window began (for as long), inside the stroke, pressure plausible.
/// (The −40 rad/s velocity filter lags far too much after a fast move to detect rest:
/// 40 ms after the piston stopped it still reads about 14 mm/s.)
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RestDetector<R = f64> {
    /// Consecutive samples with the position within ±pos_tol of `anchor`.
    pub still: u32,
    /// Position at the start of the still window [m].
    pub anchor: R,
    /// Consecutive informative samples (1 on the first sample of a rest phase).
    pub n: u32,
}

impl<R: Real> RestDetector<R> {
    /// Update with this sample and say whether it is a rest sample.
    #[allow(clippy::too_many_arguments)]
    pub fn informative(
        &mut self,
        p: &Params<R>,
        x: R,
        pressure: R,
        closed_samples: u32,
        need_closed: u32,
        pos_tol: R,
        margin: R,
    ) -> bool {
        if (x - self.anchor).abs() <= pos_tol {
            self.still = self.still.saturating_add(1);
        } else {
            self.anchor = x;
            self.still = 0;
        }
        // The end stops are allowed here (the caller treats them apart); the margin
        // only keeps positions beyond the stroke out.
        let ok = closed_samples >= need_closed
            && self.still >= need_closed
            && x >= -margin
            && x <= p.stroke + margin
            && pressure >= p.P0 * R::of(0.5)
            && pressure <= p.PS;
        self.n = if ok { self.n.saturating_add(1) } else { 0 };
        ok
    }
}
