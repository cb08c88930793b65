//! End stops and stiction: the contact modes, the state events that change them, and what
//! happens at each event.

use crate::{static_force, Plant, Y};

/// Contact mode of the piston.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contact {
    /// Moving freely (eq. 2 dynamics, plus Coulomb friction if enabled).
    Free = 0,
    /// Held at the lower stop x1 = 0 (x2 = 0) by a net force pointing into it.
    Lower = 1,
    /// Held at the upper stop x1 = stroke (x2 = 0).
    Upper = 2,
    /// Stuck by stiction somewhere (x2 = 0, |net force| <= static_friction).
    Stuck = 3,
}

impl Contact {
    pub(crate) fn from_u8(v: u8) -> Option<Contact> {
        match v {
            0 => Some(Contact::Free),
            1 => Some(Contact::Lower),
            2 => Some(Contact::Upper),
            3 => Some(Contact::Stuck),
            _ => None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Event {
    LowerStop,
    UpperStop,
    Reversal,
    Release,
}

impl Plant {
    pub(crate) fn classify_initial(&mut self) {
        let [x1, x2, x3, _] = self.y;
        let fs = self.p.static_friction;
        let f = static_force(&self.p, x1, x3);
        self.dir = 0.0;
        if x2 == 0.0 {
            if x1 <= 0.0 && f <= fs {
                self.contact = Contact::Lower;
                return;
            }
            if x1 >= self.p.stroke && f >= -fs {
                self.contact = Contact::Upper;
                return;
            }
            if self.p.friction_enabled() {
                if f.abs() <= fs {
                    self.contact = Contact::Stuck;
                } else {
                    self.contact = Contact::Free;
                    self.dir = if f > 0.0 { 1.0 } else { -1.0 };
                }
                return;
            }
            self.contact = Contact::Free;
        } else {
            self.contact = Contact::Free;
            if self.p.friction_enabled() {
                self.dir = if x2 > 0.0 { 1.0 } else { -1.0 };
            }
        }
    }

    /// Which state event (if any) has occurred at state y, given the current contact mode.
    #[inline]
    pub(crate) fn crossed(&self, y: &Y) -> Option<Event> {
        match self.contact {
            Contact::Free => {
                if y[0] < 0.0 {
                    Some(Event::LowerStop)
                } else if y[0] > self.p.stroke {
                    Some(Event::UpperStop)
                } else if self.dir != 0.0 && self.dir * y[1] < 0.0 {
                    Some(Event::Reversal)
                } else {
                    None
                }
            }
            Contact::Lower => {
                (static_force(&self.p, y[0], y[2]) > self.p.static_friction).then_some(Event::Release)
            }
            Contact::Upper => {
                (-static_force(&self.p, y[0], y[2]) > self.p.static_friction).then_some(Event::Release)
            }
            Contact::Stuck => {
                (static_force(&self.p, y[0], y[2]).abs() > self.p.static_friction).then_some(Event::Release)
            }
        }
    }

    pub(crate) fn transition(&mut self, ev: Event) {
        let fs = self.p.static_friction;
        let fric = self.p.friction_enabled();
        match ev {
            Event::LowerStop | Event::UpperStop => {
                let lower = ev == Event::LowerStop;
                self.y[0] = if lower { 0.0 } else { self.p.stroke };
                self.y[1] = 0.0;
                let f = static_force(&self.p, self.y[0], self.y[2]);
                // Inelastic contact; if the force already points away, leave at once.
                if lower && f > fs {
                    self.contact = Contact::Free;
                    self.dir = if fric { 1.0 } else { 0.0 };
                } else if !lower && -f > fs {
                    self.contact = Contact::Free;
                    self.dir = if fric { -1.0 } else { 0.0 };
                } else {
                    self.contact = if lower { Contact::Lower } else { Contact::Upper };
                    self.dir = 0.0;
                }
            }
            Event::Reversal => {
                self.y[1] = 0.0;
                let f = static_force(&self.p, self.y[0], self.y[2]);
                if f.abs() <= fs {
                    self.contact = Contact::Stuck;
                    self.dir = 0.0;
                } else {
                    self.dir = if f > 0.0 { 1.0 } else { -1.0 };
                }
            }
            Event::Release => {
                let f = static_force(&self.p, self.y[0], self.y[2]);
                self.contact = Contact::Free;
                self.y[1] = 0.0;
                self.dir = if fric { if f > 0.0 { 1.0 } else { -1.0 } } else { 0.0 };
            }
        }
    }
}
