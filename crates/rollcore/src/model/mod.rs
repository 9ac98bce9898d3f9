//! The model, written over lanes of samples: the roll plant (14), the wave moment
//! (a regular wave or an irregular sea), the controller (15) and its variants, the
//! unbalanced-mass actuator (13), (18)–(20), and the real actuator's dynamics; beyond
//! the paper's plant, a real ship: its restoring curve, its physical data and scaling,
//! nonlinear damping, parametric modulation and wind (`hull.rs` gathers them).

pub(crate) mod actuator;
pub(crate) mod actuator_dynamics;
pub(crate) mod controller;
pub(crate) mod hull;
pub(crate) mod parametric;
pub(crate) mod plant;
pub(crate) mod restoring;
pub(crate) mod sea;
pub(crate) mod ship;
pub(crate) mod wave;
pub(crate) mod wind;
