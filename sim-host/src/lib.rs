//! The desktop high-fidelity simulator: Jovian dynamics, ephemeris,
//! integrator with STM and events, nominal tour design, uplink builder and
//! Monte Carlo navigation campaigns flying [`guidance_core`].
