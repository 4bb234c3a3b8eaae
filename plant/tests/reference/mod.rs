//! Reference solutions for verifying the guideway model (test-only: not part of the library).
//!
//! They live with the tests, not in the shipped library: nothing in the simulation path uses
//! them. They are deliberately **independent** of the simulator's modal guideway model (modal Newmark
//! integration, pseudo-static decomposition of support motion):
//!
//! * [`fryba`]: the exact modal-series (closed form per mode) response of a
//!   damped simply supported beam to one constant force crossing it (Frýba's
//!   classical moving-force problem), with the classical undamped dynamic
//!   amplification values derived in closed form.
//! * [`fe_beam`]: a Hermite-cubic finite-element beam with a consistent mass
//!   matrix, mass-proportional damping and *prescribed* support displacements,
//!   solved in total coordinates (partitioned free/prescribed DOFs) by Newmark
//!   average acceleration. It checks the pseudo-static decomposition and the
//!   modal truncation of the simulator from the outside.

pub mod fe_beam;
pub mod fryba;
