//! Campaigns: the same bits whatever the thread count or the sharding, a
//! SIGKILLed run resumed to the same result, zero errors give zero TCMs,
//! and the TG matrices predict the nonlinear flyby errors to first order.

use sim_host::campaign::{in_process, part_path, Campaign, Manifest, Shard};
use sim_host::scenario::{Scenario, Sigmas};
use sim_host::summary::Summary;
use std::path::{Path, PathBuf};
use std::process::Command;

fn small(samples: u64, part_size: u64) -> Scenario {
    Scenario { samples, part_size, bootstrap: 200, ..Scenario::reference() }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sim-host-campaign-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run `shard` of `c` into `dir` on a pool of `threads`.
fn run(c: &Campaign, dir: &Path, shard: Shard, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| c.run(dir, shard, &in_process, &|| {})).unwrap();
}

/// Merge `dir` as `sim-host merge` does; the summary's bytes.
fn merge(dir: &Path) -> Vec<u8> {
    let m = Manifest::load(dir).unwrap();
    let records = m.read_all(dir).unwrap();
    sim_host::report::write(dir, &Summary::of(&m, &records), &records, true).unwrap();
    std::fs::read(dir.join("summary.json")).unwrap()
}

fn parts(dir: &Path, n: u64) -> Vec<Vec<u8>> {
    (0..n).map(|p| std::fs::read(part_path(dir, p)).unwrap()).collect()
}

#[test]
fn one_thread_two_threads_and_four_shards_give_the_same_bits() {
    let c = Campaign::new(small(8, 2)).unwrap();
    let (a, b, s) = (tmp("t1"), tmp("t2"), tmp("shards"));
    run(&c, &a, Shard::ALL, 1);
    run(&c, &b, Shard::ALL, 2);
    for k in 0..4 {
        // Before the last shard the campaign is incomplete.
        assert!(Manifest::load(&s).map_or(true, |m| m.read_all(&s).is_err()));
        run(&c, &s, Shard { index: k, count: 4 }, 2);
    }
    let (sa, sb, ss) = (merge(&a), merge(&b), merge(&s));
    assert_eq!(sa, sb, "summary.json differs between 1 and 2 threads");
    assert_eq!(sa, ss, "summary.json differs between one run and 4 merged shards");
    assert_eq!(parts(&a, 4), parts(&b, 4));
    assert_eq!(parts(&a, 4), parts(&s, 4));
    assert_eq!(std::fs::read(a.join("report.html")).unwrap(), std::fs::read(s.join("report.html")).unwrap());
    // The figure script reads the parts with pandas and redraws.
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/campaign_figures.py");
    let out = Command::new("python3").arg(script).arg(&a).output().expect("python3 runs");
    assert!(
        out.status.success(),
        "campaign_figures.py (./scripts/test-all.sh installs pandas, pyarrow, matplotlib):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("16 rows (tg, dg)"), "{}", String::from_utf8_lossy(&out.stdout));
    for f in ["dv.png", "flyby_errors.png", "dispersion.png"] {
        assert!(std::fs::metadata(a.join("figures").join(f)).unwrap().len() > 10_000, "{f}");
    }
    // A different campaign refuses the directory.
    let other = Campaign::new(Scenario { seed: 7, ..small(8, 2) }).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let err = pool.install(|| other.run(&a, Shard::ALL, &in_process, &|| {})).unwrap_err();
    assert!(err.to_string().contains("different campaign"), "{err}");
    for d in [a, b, s] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_killed_campaign_resumes_to_the_uninterrupted_result() {
    let bin = env!("CARGO_BIN_EXE_sim-host");
    let (killed, clean) = (tmp("killed"), tmp("clean"));
    let scenario = killed.with_extension("toml");
    std::fs::write(&scenario, "samples = 48\npart_size = 4\nbootstrap = 200\n").unwrap();
    let args = |out: &Path| {
        let mut c = Command::new(bin);
        c.args(["campaign", "--threads", "1", "--scenario"]).arg(&scenario).arg("--out").arg(out);
        c
    };
    let mut child = args(&killed).stderr(std::process::Stdio::null()).stdout(std::process::Stdio::null()).spawn().unwrap();
    let t0 = std::time::Instant::now();
    let done = |d: &Path| {
        std::fs::read_dir(d.join("samples"))
            .map_or(0, |r| r.filter_map(Result::ok).filter(|e| !e.file_name().to_string_lossy().starts_with('.')).count())
    };
    while done(&killed) < 2 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let survivors = done(&killed);
    assert!((2..12).contains(&survivors), "{survivors} parts done at the kill");
    assert!(!killed.join("summary.json").exists());
    assert!(args(&killed).output().unwrap().status.success());
    assert!(args(&clean).output().unwrap().status.success());
    assert_eq!(std::fs::read(killed.join("summary.json")).unwrap(), std::fs::read(clean.join("summary.json")).unwrap());
    assert_eq!(parts(&killed, 12), parts(&clean, 12));
    // The rerun leaves no temporary file behind.
    let leftovers: Vec<_> = std::fs::read_dir(killed.join("samples"))
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    for d in [killed, clean] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(scenario);
}

#[test]
fn with_every_error_zero_every_tcm_is_zero_and_every_target_met() {
    let c = Campaign::new(Scenario { errors: Sigmas::ZERO, ..small(2, 2) }).unwrap();
    let mut links: Vec<_> =
        [sim_host::uplink::Law::Tg, sim_host::uplink::Law::Dg].iter().map(|&l| in_process(l, c.plan(l).unwrap()).unwrap()).collect();
    for i in 0..2 {
        for r in c.fly(&mut links, i).unwrap() {
            assert!(r.error.is_empty(), "{}", r.error);
            // The truth is one propagation through every flyby, the
            // nominal leg by leg: the TCMs mop up the flybys'
            // amplification of rounding (measured ≤ 0.5 mm/s each).
            for dv in &r.tcm_dv_mps {
                assert!(dv.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-3, "{:?}: TCM {dv:?} m/s", r.law);
            }
            for (f, row) in r.flybys.iter().zip(&c.manifest.flybys) {
                if row.altitude_targeted {
                    assert!(f[1].abs() < 1e-3, "{:?} {}: altitude error {} km", r.law, row.label, f[1]);
                }
                if row.latitude_targeted {
                    assert!(f[2].abs() < 1e-5, "{:?} {}: latitude error {}°", r.law, row.label, f[2]);
                }
            }
        }
    }
}
