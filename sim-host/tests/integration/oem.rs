//! The stored OEM of the nominal is read by two independent Python readers
//! (`oem` and `ccsds-ndm` from PyPI, installed by the test command), and
//! its states are the nominal's.

use sim_host::physics::ephemeris::AnalyticEphemeris;
use sim_host::tour::uplink::NominalFlow;
use std::process::Command;

#[test]
fn python_readers_read_the_nominal_oem() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let path = format!("{dir}/data/nominal-europa.oem");
    let out = Command::new("python3").arg(format!("{dir}/tests/oem_readers.py")).arg(&path).output().expect("python3 runs");
    assert!(
        out.status.success(),
        "the Python readers failed (./scripts/test-all.sh installs oem and ccsds-ndm):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let n = sim_host::tour::nominal::builtin().unwrap();
    let eph = AnalyticEphemeris;
    let flow = NominalFlow::new(&n, &eph).unwrap();
    let ends = flow.states(&[n.spec.start, n.spec.end]).unwrap();
    let kvn = std::fs::read_to_string(&path).unwrap();
    let rows = kvn.lines().filter(|l| l.starts_with("2030-")).count();
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(f[1].parse::<usize>().unwrap(), rows, "{}", f[0]);
        let v: Vec<f64> = f[2..].iter().map(|x| x.parse().unwrap()).collect();
        // The first state is the start state, exactly (the file carries
        // the shortest round-trip decimal of each f64). The last comes from
        // a propagation with the file's many stops, which takes other steps
        // out of 8C1 than the two-stop one here: within 1 m and 1 mm/s.
        for (k, (got, want)) in v.iter().zip(ends[0].iter().chain(ends[1].iter())).enumerate() {
            let tol = match k {
                0..6 => 0.0,
                6..9 => 1e-3,
                _ => 1e-6,
            };
            assert!((got - want).abs() <= tol, "{} component {k}: {got} vs {want}", f[0]);
        }
    }
    assert_eq!(text.lines().count(), 2);
}
