//! The model, written over lanes of samples: the roll plant (14), the wave moment
//! (a regular wave; an irregular sea of random phases, random amplitudes or a Markov
//! shaping filter; white noise), the controller (15) and its variants, the
//! unbalanced-mass actuator (13), (18)–(20), and the real actuator's dynamics.

pub(crate) mod actuator;
pub(crate) mod actuator_dynamics;
pub(crate) mod controller;
pub(crate) mod markov_sea;
pub(crate) mod plant;
pub(crate) mod random_amplitude;
pub(crate) mod sea;
mod shaping_tables;
pub(crate) mod wave;
pub(crate) mod white_noise;
