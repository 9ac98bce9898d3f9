//! The model, written over lanes of samples: the roll plant (14), the wave moment
//! (a regular wave; an irregular sea of random phases, random amplitudes or a Markov
//! shaping filter; white noise), the controller (15) and its variants, the
//! unbalanced-mass actuator (13), (18)–(20), and the real actuator's dynamics; beyond
//! the paper's plant, a real ship: its restoring curve, its physical data and scaling,
//! nonlinear damping, parametric modulation and wind (`hull.rs` gathers them).

pub(crate) mod actuator;
pub(crate) mod actuator_dynamics;
pub(crate) mod controller;
pub(crate) mod hull;
pub(crate) mod markov_sea;
pub(crate) mod parametric;
pub(crate) mod plant;
pub(crate) mod random_amplitude;
pub(crate) mod restoring;
pub(crate) mod sea;
mod shaping_tables;
pub(crate) mod ship;
pub(crate) mod wave;
pub(crate) mod white_noise;
pub(crate) mod wind;
