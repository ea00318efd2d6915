//! Studies across the layers: what a modelling choice does to the
//! trajectory and the measurements, answered on a tour's nominal.

pub mod ephemeris;
