//! The SPICE ephemeris (feature `spice`) against the embedded one, with the
//! user's kernels: `SIM_HOST_SPK=/path/jup365.bsp,/path/de440s.bsp`.
//! Without kernels the test says so and passes; nothing is downloaded.
#![cfg(feature = "spice")]

use guidance_core::Epoch;
use sim_host::physics::body::{Body, MOONS};
use sim_host::physics::ephemeris::{AnalyticEphemeris, Ephemeris, DAY_S};
use sim_host::physics::spice::SpiceEphemeris;

#[test]
fn kernel_moons_agree_with_the_mean_elements() {
    let Ok(list) = std::env::var("SIM_HOST_SPK") else {
        eprintln!("skipped: set SIM_HOST_SPK to comma-separated SPK paths (a Jovian satellite kernel and a planetary one) to compare the SPICE ephemeris with the embedded one");
        return;
    };
    let paths: Vec<&str> = list.split(',').collect();
    let spk = SpiceEphemeris::load(&paths).unwrap();
    let analytic = AnalyticEphemeris;
    let t = Epoch(967_723_200.0 + 16.0 * DAY_S);
    for body in MOONS {
        let a = analytic.state(body, t).unwrap();
        let s = spk.state(body, t).unwrap();
        let r = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let d = ((a[0] - s[0]).powi(2) + (a[1] - s[1]).powi(2) + (a[2] - s[2]).powi(2)).sqrt();
        // Mean elements place a moon within about a degree of its true
        // longitude: 2 % of the orbit radius.
        assert!(d < 0.02 * r, "{body:?}: {d} km apart");
        // Kernel velocities are the derivatives of kernel positions.
        let (p, m) = (spk.state(body, Epoch(t.0 + 1.0)).unwrap(), spk.state(body, Epoch(t.0 - 1.0)).unwrap());
        for k in 0..3 {
            assert!(((p[k] - m[k]) / 2.0 - s[3 + k]).abs() < 1e-6, "{body:?} v{k}");
        }
    }
    let sun = spk.state(Body::Sun, t).unwrap();
    let r_sun = (sun[0] * sun[0] + sun[1] * sun[1] + sun[2] * sun[2]).sqrt() / 149_597_870.7;
    assert!((4.9..5.5).contains(&r_sun), "Sun at {r_sun} au");
}
