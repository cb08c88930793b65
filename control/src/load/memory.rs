//! Set-point memory: the load estimate where the piston last rested at each set point.

use crate::real::Real;

/// Number of set points [`SetPointMemory`] keeps.
pub const SP_MEMORY: usize = 4;

/// Set-point memory ([`crate::load::IntegralConfig::sp_memory`]): the load estimate at the last
/// [`SP_MEMORY`] set points where the piston rested, each taken when its hold ended.
///
/// Why: a clutch goes back to the same few set points (engaged, touch point, disengaged),
/// and the estimate at a set point is at its best when the hold there ends (rest data at
/// that very position, 1-3 N). The moves in between are learnt in steady motion, with
/// 12 N of pressure noise per sample and a few N of velocity-filter lag, and through the
/// global fit they move the estimate at the other set points too: measured over 12 plant
/// seeds x 11 load cases, the estimate at 16 mm goes from 3 N (sd) at the end of the
/// first sequence's 16 mm hold to 15 N when the second sequence comes back to 16 mm, that
/// is 0.14 mm of rest position. Recalled, the remembered value is within 2-3 N.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetPointMemory<R = f64> {
    /// Remembered set points x1* [m].
    pub x: [R; SP_MEMORY],
    /// Load estimate fl(x1*) when the hold there ended [N].
    pub f: [R; SP_MEMORY],
    /// Time stamp of each entry (0: empty): the oldest is replaced first.
    pub age: [u32; SP_MEMORY],
    /// Time stamp of the last store (stores so far; renumbered before it would overflow).
    pub clock: u32,
}

impl<R: Real> Default for SetPointMemory<R> {
    fn default() -> Self {
        SetPointMemory { x: [R::ZERO; SP_MEMORY], f: [R::ZERO; SP_MEMORY], age: [0; SP_MEMORY], clock: 0 }
    }
}

impl<R: Real> SetPointMemory<R> {
    /// Remember the load `f` [N] at set point x [m]: replaces the entry within `tol` of x,
    /// else an empty one, else the oldest. Non-finite values are not stored.
    pub fn store(&mut self, x: R, f: R, tol: R) {
        if !(x.is_finite() && f.is_finite()) {
            return;
        }
        if self.clock == u32::MAX {
            // Renumber the entries 1..=SP_MEMORY in their order (empty ones stay 0) so the
            // newest keeps the highest stamp: ordering survives any number of stores.
            let old = self.age;
            for a in self.age.iter_mut().filter(|a| **a > 0) {
                *a = old.iter().filter(|b| **b > 0 && **b <= *a).count() as u32;
            }
            self.clock = SP_MEMORY as u32;
        }
        self.clock = self.clock.saturating_add(1);
        let same = self.age.iter().zip(self.x.iter()).position(|(a, xi)| *a > 0 && (*xi - x).abs() <= tol);
        let empty = self.age.iter().position(|a| *a == 0);
        let oldest = (0..SP_MEMORY).min_by_key(|i| self.age.get(*i).copied().unwrap_or(0));
        if let Some(k) = same.or(empty).or(oldest) {
            if let (Some(xk), Some(fk), Some(ak)) = (self.x.get_mut(k), self.f.get_mut(k), self.age.get_mut(k)) {
                *xk = x;
                *fk = f;
                *ak = self.clock;
            }
        }
    }

    /// The remembered (set point, load) within `tol` of x, if any (the newest if several).
    pub fn recall(&self, x: R, tol: R) -> Option<(R, R)> {
        let mut best: Option<(u32, R, R)> = None;
        for ((xi, fi), a) in self.x.iter().zip(self.f.iter()).zip(self.age.iter()) {
            if *a > 0 && (*xi - x).abs() <= tol && best.is_none_or(|(b, _, _)| *a > b) {
                best = Some((*a, *xi, *fi));
            }
        }
        best.map(|(_, xi, fi)| (xi, fi))
    }
}
