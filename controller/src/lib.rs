//! The control law: per-magnet PI levitation (Eq. 31) and LQR lateral guidance (Eqs. 21, 28–29).
