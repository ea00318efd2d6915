//! Campaigns: the same bits whatever the thread count or the sharding, a
//! SIGKILLed run resumed to the same result, zero errors give zero TCMs,
//! and the TG matrices predict the nonlinear flyby errors to first order.

use sim_host::campaign::scenario::{GuidanceSettings, Scenario, Sigmas};
use sim_host::campaign::summary::Summary;
use sim_host::campaign::{in_process, part_path, Campaign, CampaignError, Manifest, Shard};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The reference scenario, small, with the plan's nominal rows (the
/// storage, sharding and filter tests are not about the guidance's
/// linearisation; one test below flies it re-centred).
fn small(samples: u64, part_size: u64) -> Scenario {
    Scenario { samples, part_size, bootstrap: 200, guidance: GuidanceSettings::NOMINAL, ..Scenario::reference() }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sim-host-campaign-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run `shard` of `c` into `dir` on a pool of `threads`.
fn run(c: &Campaign, dir: &Path, shard: Shard, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| c.run(dir, shard, &in_process, &|_| {})).unwrap();
}

/// Merge `dir` as `sim-host merge` does; the summary's bytes.
fn merge(dir: &Path) -> Vec<u8> {
    let m = Manifest::load(dir).unwrap();
    let records = m.read_all(dir).unwrap();
    sim_host::campaign::report::write(dir, &Summary::of(&m, &records), &records, true).unwrap();
    std::fs::read(dir.join("summary.json")).unwrap()
}

fn parts(dir: &Path, n: u64) -> Vec<Vec<u8>> {
    (0..n).map(|p| std::fs::read(part_path(dir, p)).unwrap()).collect()
}

/// With both laws re-centred by the ground's guidance updates (the
/// heaviest path: references flown per TCM and pass).
#[test]
fn one_thread_two_threads_and_four_shards_give_the_same_bits() {
    let mut sc = small(8, 2);
    sc.guidance.set("recentred").unwrap();
    let c = Campaign::new(sc).unwrap();
    let (a, b, s) = (tmp("t1"), tmp("t2"), tmp("shards"));
    run(&c, &a, Shard::ALL, 1);
    run(&c, &b, Shard::ALL, 2);
    for k in 0..4 {
        // Before the first shard there is no campaign; after shard k of 4
        // (one part of the 4 each), 4 − k parts are missing.
        match Manifest::load(&s) {
            Err(CampaignError::NotACampaign(_)) => assert_eq!(k, 0, "the manifest is written by the first shard"),
            Ok(m) => match m.read_all(&s) {
                Err(CampaignError::Incomplete { missing, parts: 4, .. }) => assert_eq!(missing as u64, 4 - k, "before shard {k}"),
                other => panic!("before shard {k}: {:?}", other.map(|r| r.len())),
            },
            Err(e) => panic!("before shard {k}: {e}"),
        }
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
    let err = pool.install(|| other.run(&a, Shard::ALL, &in_process, &|_| {})).unwrap_err();
    let seed = Scenario::reference().seed;
    assert!(err.to_string().contains("different campaign") && err.to_string().contains(&format!("seed: {seed} → 7")), "{err}");
    for d in [a, b, s] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// TG by multiple shooting gives the same bits on one and two threads:
/// each sample carries its own warm starts from TCM to TCM. So it does
/// with free target times.
#[test]
fn tg_by_multiple_shooting_gives_the_same_bits_on_one_and_two_threads() {
    let mut sc = small(8, 2);
    sc.laws = vec![sim_host::tour::uplink::Law::Tg];
    sc.guidance.set("recentred").unwrap();
    sc.guidance.tg_solve = sim_host::ground::guidance::TgSolve::Multiple;
    let mut free = sc.clone();
    free.guidance.free_time_min = sim_host::tour::uplink::FreeTimes::Every(30.0);
    // One scenario's campaign on 1 and 2 threads: the same bits; its
    // first directory and summary.
    let on_both = |sc: Scenario, tag: &str| {
        let c = Campaign::new(sc).unwrap();
        let (a, b) = (tmp(&format!("{tag}-t1")), tmp(&format!("{tag}-t2")));
        run(&c, &a, Shard::ALL, 1);
        run(&c, &b, Shard::ALL, 2);
        assert_eq!(merge(&a), merge(&b), "{tag}: summary.json differs between 1 and 2 threads");
        assert_eq!(parts(&a, 4), parts(&b, 4));
        let _ = std::fs::remove_dir_all(b);
        let summary = merge(&a);
        (a, summary)
    };
    let (a, fixed) = on_both(sc, "ms");
    let (fa, with_free) = on_both(free, "ms-free");
    assert_ne!(with_free, fixed, "the free times changed nothing");
    let _ = std::fs::remove_dir_all(fa);
    // The report names the solve, not a pass count it did not use.
    let html = std::fs::read_to_string(a.join("report.html")).unwrap();
    assert!(
        html.contains("<td>TG</td><td>recentred</td><td>multiple shooting</td>"),
        "{}",
        &html[html.find("Guidance linearisation").unwrap_or(0)..][..600]
    );
    let _ = std::fs::remove_dir_all(a);
}

/// A small scenario file beside `dir` (`samples` in parts of 4) and the
/// CLI command that flies it on one thread into a given directory.
fn cli_campaign(dir: &Path, samples: u64, extra: &'static [&'static str]) -> (PathBuf, impl Fn(&Path) -> Command) {
    let scenario = dir.with_extension("toml");
    std::fs::write(&scenario, format!("samples = {samples}\npart_size = 4\nbootstrap = 200\n")).unwrap();
    let file = scenario.clone();
    let command = move |out: &Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_sim-host"));
        c.args(["campaign", "--threads", "1"]).args(extra).arg("--scenario").arg(&file).arg("--out").arg(out);
        c
    };
    (scenario, command)
}

#[test]
fn a_killed_campaign_resumes_to_the_uninterrupted_result() {
    let (killed, clean) = (tmp("killed"), tmp("clean"));
    let (scenario, args) = cli_campaign(&killed, 48, &[]);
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
    let mut links: Vec<_> = [sim_host::tour::uplink::Law::Tg, sim_host::tour::uplink::Law::Dg]
        .iter()
        .map(|&l| in_process(l, c.plan(l).unwrap()).unwrap())
        .collect();
    for i in 0..2 {
        for r in c.fly(&mut links, i).unwrap() {
            assert!(r.error.is_empty(), "{}", r.error);
            // The truth is one propagation through every flyby, the
            // nominal leg by leg: the TCMs mop up the flybys'
            // amplification of rounding (measured ≤ 0.7 mm/s each).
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

/// Rewrite part `p` of `dir` with `rows`, under the part's own metadata.
fn rewrite_part(c: &Campaign, dir: &Path, p: u64, rows: &[sim_host::campaign::store::Record]) {
    let meta = [("campaign", c.manifest.fingerprint.clone()), ("part", p.to_string())];
    sim_host::campaign::store::write_part(&part_path(dir, p), &c.layout(), rows, &meta).unwrap();
}

#[test]
fn merge_refuses_a_missing_or_duplicated_sample_and_names_it() {
    let c = Campaign::new(small(6, 2)).unwrap();
    let dir = tmp("holes");
    run(&c, &dir, Shard::ALL, 1);
    let m = Manifest::load(&dir).unwrap();
    let layout = c.layout();
    let read = |p| sim_host::campaign::store::read_part(&part_path(&dir, p), &layout).unwrap();
    let (p0, p1) = (read(0), read(1));
    assert_eq!(m.read_all(&dir).unwrap().len(), 12);
    // Part 1 without its last record (sample 3, dg).
    rewrite_part(&c, &dir, 1, &p1[..3]);
    let e = m.read_all(&dir).unwrap_err().to_string();
    assert!(e.contains("sample 3 (dg) is missing from part 1"), "{e}");
    // Part 1 with sample 2 (tg) twice.
    rewrite_part(&c, &dir, 1, &[p1.clone(), vec![p1[0].clone()]].concat());
    let e = m.read_all(&dir).unwrap_err().to_string();
    assert!(e.contains("sample 2 (tg) is stored 2 times (parts [1, 1])"), "{e}");
    // Part 2 also holding sample 0 (tg) of part 0.
    rewrite_part(&c, &dir, 1, &p1);
    let p2 = read(2);
    rewrite_part(&c, &dir, 2, &[p2.clone(), vec![p0[0].clone()]].concat());
    let e = m.read_all(&dir).unwrap_err().to_string();
    assert!(e.contains("sample 0 (tg) is stored 2 times (parts [0, 2]); it belongs to part 0 only"), "{e}");
    // A sample the campaign does not fly.
    let mut alien = p0[0].clone();
    alien.sample = 6;
    rewrite_part(&c, &dir, 2, &[p2.clone(), vec![alien]].concat());
    let e = m.read_all(&dir).unwrap_err().to_string();
    assert!(e.contains("part-00002.parquet: holds sample 6 (tg), which this campaign does not fly"), "{e}");
    // Restored, the campaign merges again.
    rewrite_part(&c, &dir, 2, &p2);
    assert_eq!(m.read_all(&dir).unwrap().len(), 12);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn status_names_done_missing_and_stale_parts() {
    let c = Campaign::new(small(6, 2)).unwrap();
    let dir = tmp("status");
    run(&c, &dir, Shard { index: 1, count: 3 }, 1);
    // A writer of part 2 killed mid-write.
    let stale = dir.join("samples").join(".part-00002.parquet.tmp-999999");
    std::fs::write(&stale, b"half a parquet file").unwrap();
    // Part 0 there but not parquet: corrupt, with the reader's reason.
    std::fs::write(part_path(&dir, 0), b"PAR1 not really").unwrap();
    let m = Manifest::load(&dir).unwrap();
    let st = m.status(&dir);
    assert_eq!((st.done.as_slice(), st.missing.as_slice()), (&[1][..], &[0, 2][..]));
    assert_eq!(st.stale, vec![(2, stale.clone())]);
    assert_eq!(st.corrupt.iter().map(|(p, _)| *p).collect::<Vec<_>>(), vec![0]);
    // The CLI says the same and exits 3 (incomplete).
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["status", "--shards", "3"]).arg(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(3), "{text}");
    for line in [
        "1 done, 2 missing (1 of them corrupt, 0 outdated), 1 stale",
        "shard 0/3: missing (0 of 1 parts done)",
        "shard 1/3: done",
        "shard 2/3: stale",
        "part 0: corrupt (samples 0..2): ",
        "part 2: missing",
    ] {
        assert!(text.contains(line), "{line:?} not in:\n{text}");
    }
    // Flying shard 2 removes the temporary; then every part is done.
    run(&c, &dir, Shard { index: 2, count: 3 }, 1);
    run(&c, &dir, Shard { index: 0, count: 3 }, 1);
    let st = m.status(&dir);
    assert_eq!((st.done.len(), st.missing.len(), st.stale.len()), (3, 0, 0));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_shard_index_comes_from_the_scheduler_when_not_given() {
    assert_eq!(Shard::parse("/4", Some("3")).unwrap(), Shard { index: 3, count: 4 });
    assert_eq!(Shard::parse("2/4", Some("3")).unwrap(), Shard { index: 2, count: 4 });
    for bad in ["/4", "4/4", "x/4", "1/0"] {
        let e = Shard::parse(bad, None).unwrap_err().to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX"), "{e}");
    }
    assert!(Shard::parse("/4", None).unwrap_err().to_string().contains("neither is set"));
}

/// A directory that is not a campaign's, and an --out that is a file, are
/// named as such.
#[test]
fn directories_that_are_not_campaigns_are_named() {
    let dir = tmp("not-a-campaign");
    std::fs::create_dir_all(&dir).unwrap();
    for cmd in ["status", "merge", "report"] {
        let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).arg(cmd).arg(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains("is not a campaign directory: it has no campaign.json"), "{cmd}: {err}");
    }
    let file = dir.join("a-file");
    std::fs::write(&file, b"").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["campaign", "--samples", "1", "--out"]).arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("is a file; it must name a directory"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn emit_sbatch_writes_a_job_array_of_the_campaign() {
    let dir = tmp("sbatch");
    let script = dir.with_extension("sbatch");
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args(["campaign", "--samples", "120", "--seed", "5", "--shard", "/6", "--threads", "2", "--emit-sbatch"])
        .arg(&script)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&script).unwrap();
    for line in ["#SBATCH --array=0-5\n", "#SBATCH --cpus-per-task=2\n", "--samples 120 --seed 5 --laws tg,dg", "--shard /6"] {
        assert!(text.contains(line), "{line:?} not in:\n{text}");
    }
    assert!(text.contains(&format!("#SBATCH --output={}/slurm/%A_%a.log", dir.display())), "{text}");
    // Slurm does not create the log directory; the emitter does. Nothing flown.
    assert!(dir.join("slurm").is_dir() && !dir.join("campaign.json").exists());
    // bash accepts the script.
    assert!(Command::new("bash").arg("-n").arg(&script).status().unwrap().success());
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_file(script);
}

#[test]
fn with_the_filter_in_the_loop_outliers_are_gated_and_the_bits_hold() {
    use sim_host::campaign::scenario::NavMode;
    use sim_host::navigation::tracking::TrackingSettings;
    // 20σ outliers in 2 % of the measurements. Each arc's data are flown
    // three times (the re-centring passes); the outliers with them.
    let tracking = TrackingSettings { outlier_probability: 0.02, outlier_sigmas: 20.0, ..TrackingSettings::default() };
    let c = Campaign::new(Scenario { nav: NavMode::Filter, tracking, ..small(6, 2) }).unwrap();
    let (a, s) = (tmp("filter-one"), tmp("filter-shards"));
    run(&c, &a, Shard::ALL, 1);
    for k in 0..3 {
        run(&c, &s, Shard { index: k, count: 3 }, 2);
    }
    assert_eq!(merge(&a), merge(&s), "summary.json differs between one run and 3 merged shards");
    assert_eq!(parts(&a, 3), parts(&s, 3));
    let m = Manifest::load(&a).unwrap();
    let summary = Summary::of(&m, &m.read_all(&a).unwrap());
    for (law, l) in &summary.laws {
        let t = &l.tracking;
        println!("{law}: {t:?}");
        assert_eq!(l.failed, 0, "{:?}", l.failures);
        assert!(t.used_mean > 150.0, "{law}: {t:?}");
        // The gate (ν²/S ≤ 25) rejects every one (measured: 27 of 27).
        assert!(t.outliers_planted >= 10, "{law}: {t:?}");
        assert_eq!(t.outliers_rejected, t.outliers_planted, "{law}: {t:?}");
        assert!(t.false_rejections as f64 <= 0.01 * t.used_mean * l.samples as f64, "{law}: {t:?}");
        for (k, q) in l.knowledge.iter().enumerate() {
            assert!(q.nees_mean.is_finite() && q.sigma_km.iter().all(|s| *s > 0.0), "{law} arc {k}: {q:?}");
        }
        // A knowledge point after every slot of the schedule.
        assert_eq!(l.knowledge_history.len(), c.schedule.as_ref().unwrap().slots.len());
        assert!(l.knowledge_history.iter().all(|p| p.samples == l.samples), "every slot of the nominal's schedule is visible");
    }
    assert_eq!(m.history.len(), c.schedule.as_ref().unwrap().slots.len());
    // The history recomputed with pandas/numpy from the parts' list columns
    // (scripts/campaign_figures.py writes knowledge.csv) is the summary's.
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/campaign_figures.py");
    let out = Command::new("python3").arg(script).arg(&a).output().expect("python3 runs");
    assert!(out.status.success(), "campaign_figures.py:\n{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(a.join("figures").join("knowledge.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let mut compared = 0;
    for (row, line) in lines.enumerate() {
        let v: Vec<&str> = line.split(',').collect();
        let law = v[col("law")];
        let i = row % m.history.len();
        let p = &summary.laws[law].knowledge_history[i];
        let num = |name: &str| v[col(name)].parse::<f64>().unwrap();
        let ours = [p.nees_mean, p.err_rms_km[0], p.err_rms_km[2], p.sigma_km[1], p.err_rms_mps[1], p.sigma_mps[2]];
        let theirs =
            [num("nees_mean"), num("err_rms_r_km"), num("err_rms_n_km"), num("sigma_t_km"), num("err_rms_t_mps"), num("sigma_n_mps")];
        for (o, t) in ours.iter().zip(theirs) {
            assert!((o - t).abs() <= 1e-9 * o.abs(), "{law} history point {i}: {o} against pandas {t}");
            compared += 1;
        }
        assert!((num("day") - m.history[i].day).abs() < 1e-9);
    }
    assert_eq!(compared, 6 * 2 * m.history.len());
    for d in [a, s] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn compare_puts_the_surrogate_and_the_filter_side_by_side() {
    use sim_host::campaign::scenario::NavMode;
    let (s, f) = (tmp("cmp-surrogate"), tmp("cmp-filter"));
    for (dir, nav) in [(&s, NavMode::Surrogate), (&f, NavMode::Filter)] {
        run(&Campaign::new(Scenario { nav, ..small(4, 2) }).unwrap(), dir, Shard::ALL, 2);
        merge(dir);
    }
    let html = s.with_extension("html");
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).arg("compare").arg(&s).arg(&f).arg("--out").arg(&html).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // What differs is said, on stderr and in the page.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("note: sim-host-campaign-cmp-filter") && err.contains("in nav: \"surrogate\" → \"filter\""), "{err}");
    assert!(std::fs::read_to_string(&html).unwrap().contains("<b>Note:</b>"));
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    let lines: Vec<&str> = text.lines().collect();
    let row = |label: &str| lines.iter().find(|l| l.starts_with(label)).unwrap_or_else(|| panic!("no row {label}:\n{text}")).to_string();
    assert!(row("navigation").split_whitespace().eq(["navigation", "surrogate", "surrogate", "filter", "filter"]));
    // Every column's 95th percentile and arc-1 NEES are its summary's, in
    // column order (surrogate TG, DG, filter TG, DG).
    let (p95, nees) = (row("Δv 95th"), row("arc 1 mean NEES"));
    for dir in [&s, &f] {
        let m = Manifest::load(dir).unwrap();
        let summary = Summary::of(&m, &m.read_all(dir).unwrap());
        for law in ["tg", "dg"] {
            let l = &summary.laws[law];
            let d = &l.dv_total_mps;
            assert!(p95.contains(&format!("{:.1} [{:.1}, {:.1}]", d.p95, d.p95_ci[0], d.p95_ci[1])), "{law}: {p95}");
            let k = &l.knowledge[0];
            assert!(nees.contains(&format!("{:.2} [{:.2}, {:.2}]", k.nees_mean, k.nees_bounds[0], k.nees_bounds[1])), "{law}: {nees}");
        }
    }
    assert!(std::fs::read_to_string(&html).unwrap().contains("<th>"));
    // One unit per knowledge column; a table wider than a terminal says
    // where its HTML is.
    for head in sim_host::campaign::report::KNOWLEDGE_HEADS {
        assert!(!(head.contains("km") && head.contains("mm/s")), "{head}");
    }
    let width = text.lines().map(|l| l.chars().count()).max().unwrap();
    assert_eq!(err.contains("columns wide, the same table there as HTML"), width > 120, "{width} columns: {err}");
    // A directory without a summary is named.
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).arg("compare").arg(&s).arg(s.join("nowhere")).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("nowhere/summary.json"));
    // The same campaign twice is refused, naming it; so is one that is not
    // finished (a manifest, no summary), with the command that says why.
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).arg("compare").arg(&s).arg(&s).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(1) && err.contains("is given twice") && err.contains("cmp-surrogate"), "{err}");
    std::fs::remove_file(f.join("summary.json")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host")).arg("compare").arg(&s).arg(&f).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(1) && err.contains("not finished") && err.contains("sim-host status"), "{err}");
    for d in [s, f] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(html);
}

/// The command line refuses by name, before any flight, what cannot
/// work: a link that is none, a guidance mode that is none, options that
/// need another one; and it takes `--scenario reference` in every command
/// that flies a scenario.
#[test]
fn the_command_line_refuses_what_cannot_work_before_any_flight() {
    let dir = tmp("cli-refusals");
    let sim = || Command::new(env!("CARGO_BIN_EXE_sim-host"));
    for (args, says) in [
        (&["campaign", "--samples", "2", "--link", "foo"][..], "\"foo\": expected \"inprocess\", \"fmu=PATH\" or \"ipc\""),
        (&["campaign", "--samples", "2", "--link", "fmu="][..], "expected \"inprocess\""),
        (&["campaign", "--samples", "2", "--guidance", "tg=sideways"][..], "neither \"nominal\" nor \"recentred\""),
        (&["nominal", "--min-eu1", "5"][..], "--design"),
        (&["nominal", "--design", "--file", "x.json"][..], "cannot be used with"),
        (&["uq", "--order", "0"][..], "'--order <ORDER>': 0 is not in 1.."),
    ] {
        let out = sim().args(args).arg("--out").arg(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?}: nothing is written");
    }
    // "reference" names the built-in scenario for campaign as for uplink.
    let out =
        sim().args(["campaign", "--scenario", "reference", "--samples", "1", "--guidance", "nominal", "--out"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // One of a thing is not "1 parts".
    assert!(err.contains(": 1 sample × 2 laws, ") && err.contains("1 part of 50") && err.contains("1 part flown, 0 found done"), "{err}");
    let m = Manifest::load(&dir).unwrap();
    assert_eq!(m.scenario.name, Scenario::reference().name);
    // Without --out a scenario file's campaign goes to campaign-STEM.
    std::fs::write(dir.join("mini.toml"), "seed = 5\n").unwrap();
    let out =
        sim().current_dir(&dir).args(["campaign", "--scenario", "mini.toml", "--samples", "1", "--guidance", "nominal"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(Manifest::load(&dir.join("campaign-mini")).unwrap().scenario.seed, 5);
    let _ = std::fs::remove_dir_all(dir);
}

/// A free target time that cannot be flown is refused by its key before
/// any flight: a negative or non-finite window, a flyby the tour does not
/// have.
#[test]
fn free_target_times_that_cannot_be_flown_are_refused_by_key() {
    use sim_host::tour::uplink::FreeTimes;
    let per = |label: &str, min: f64| FreeTimes::PerFlyby([(label.to_string(), min)].into());
    for (free, says) in [
        (FreeTimes::Every(-5.0), "guidance.free_time_min = -5"),
        (per("8C1", f64::NAN), "guidance.free_time_min.8C1"),
        (per("9X9", 30.0), "9X9"),
    ] {
        let mut sc = Scenario::reference();
        sc.guidance.free_time_min = free;
        let err = Campaign::new(sc).err().expect("refused").to_string();
        assert!(err.contains(says), "{err}");
    }
}

#[test]
fn re_centring_passes_out_of_range_are_refused_by_name() {
    let dir = tmp("recentre-link");
    let bad =
        Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["campaign", "--recentre-passes", "9", "--out"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("filter.recentre_passes") && err.contains('9'), "{err}");
    assert!(!dir.join("campaign.json").exists(), "nothing is flown");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_guidance_settings_are_refused_by_name() {
    let dir = tmp("guidance-link");
    let sim = || Command::new(env!("CARGO_BIN_EXE_sim-host"));
    for (args, says) in [
        (&["--guidance-passes", "0"][..], "guidance.passes = 0"),
        (&["--guidance-passes", "9"][..], "guidance.passes = 9"),
        (&["--guidance", "sideways"][..], "\"sideways\" is neither"),
        (&["--guidance", "tg=recentred,xg=nominal"][..], "unknown law \"xg\""),
    ] {
        let bad = sim().arg("campaign").args(args).arg("--out").arg(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(!bad.status.success() && err.contains(says), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// SIGTERM stops a campaign as SIGINT does, with the shell's status for
/// it (143), and says what is stored.
#[test]
fn a_terminated_campaign_exits_143_and_says_what_is_stored() {
    let dir = tmp("sigterm");
    let (scenario, args) = cli_campaign(&dir, 24, &["--progress-every", "0.05"]);
    let log = dir.with_extension("log");
    let child = args(&dir).stderr(std::fs::File::create(&log).unwrap()).stdout(std::process::Stdio::null()).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&log).unwrap_or_default().contains("progress: ") && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // The handler is installed before the first part flies.
    std::thread::sleep(std::time::Duration::from_millis(100));
    assert!(Command::new("kill").arg("-TERM").arg(child.id().to_string()).status().unwrap().success());
    let status = child.wait_with_output().unwrap().status;
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(status.code(), Some(143), "{text}");
    assert!(text.contains("interrupted: ") && text.contains("of 6 parts are stored"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(log);
    let _ = std::fs::remove_file(scenario);
}

/// Without a terminal the campaign logs plain progress lines; SIGINT drops
/// the part in flight and names the parts stored, exit status 130; the
/// same command then resumes to the uninterrupted result.
#[test]
fn an_interrupted_campaign_says_what_is_stored_and_the_same_command_resumes() {
    let (stopped, clean) = (tmp("sigint"), tmp("sigint-clean"));
    let (scenario, args) = cli_campaign(&stopped, 24, &["--progress-every", "0.05"]);
    let log = stopped.with_extension("log");
    let child = args(&stopped).stderr(std::fs::File::create(&log).unwrap()).stdout(std::process::Stdio::null()).spawn().unwrap();
    let done = |d: &Path| {
        std::fs::read_dir(d.join("samples"))
            .map_or(0, |r| r.filter_map(Result::ok).filter(|e| e.file_name().to_string_lossy().ends_with(".parquet")).count())
    };
    let t0 = std::time::Instant::now();
    while done(&stopped) < 2 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(Command::new("kill").arg("-INT").arg(child.id().to_string()).status().unwrap().success());
    let status = child.wait_with_output().unwrap().status;
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(status.code(), Some(130), "{text}");
    let stored = done(&stopped);
    assert!((2..6).contains(&stored), "{stored} parts stored at the interrupt");
    assert!(text.contains(&format!("interrupted: {stored} of 6 parts are stored")) && text.contains("the same command resumes"), "{text}");
    assert!(text.lines().any(|l| l.starts_with("progress: ") && l.contains("/24 samples") && l.contains("left")), "{text}");
    assert!(!stopped.join("summary.json").exists());
    let rerun = args(&stopped).output().unwrap();
    assert!(rerun.status.success());
    assert!(String::from_utf8_lossy(&rerun.stderr).contains(&format!("{stored} found done")));
    assert!(args(&clean).output().unwrap().status.success());
    assert_eq!(std::fs::read(stopped.join("summary.json")).unwrap(), std::fs::read(clean.join("summary.json")).unwrap());
    for d in [stopped, clean] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(scenario);
    let _ = std::fs::remove_file(log);
}

/// Numbers out of range reach their validators, which name the input and
/// the rule (clap alone took "-3" for an unknown flag).
#[test]
fn out_of_range_numbers_are_refused_by_name() {
    let bin = env!("CARGO_BIN_EXE_sim-host");
    let cases: [(&[&str], &str); 4] = [
        (&["campaign", "--samples", "-3"], "'--samples <SAMPLES>': -3: expected a whole number of at least 1"),
        (&["campaign", "--progress-every", "0"], "'--progress-every <SECONDS>': 0: expected a number above 0"),
        (&["status", "--shards", "0", "."], "'--shards <SHARDS>': 0: expected a whole number of at least 1"),
        (
            &["propagate", "--from", "2030-01-01", "--to", "2030-01-02", "--state", "1,2,3,4,5,6", "--tol", "-1"],
            "'--tol <TOL>': -1: expected a number above 0",
        ),
    ];
    for (args, want) in cases {
        let out = Command::new(bin).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{args:?}: {err}");
    }
}

/// The help gives the defaults a campaign takes from the reference
/// scenario, and the top level gives examples.
#[test]
fn the_help_shows_the_reference_defaults_and_examples() {
    let help = |args: &[&str]| {
        String::from_utf8_lossy(&Command::new(env!("CARGO_BIN_EXE_sim-host")).args(args).output().unwrap().stdout).into_owned()
    };
    let r = Scenario::reference();
    let campaign = help(&["campaign", "--help"]).split_whitespace().collect::<Vec<_>>().join(" ");
    for want in
        [format!("the reference scenario's: {}", r.samples), format!("the reference scenario's: {}", r.seed), "[default: 10]".into()]
    {
        assert!(campaign.contains(&want), "{want:?} not in campaign --help");
    }
    assert!(help(&["propagate", "--help"]).contains("[default: 1e-12]"));
    assert!(help(&["--help"]).contains("Examples:\n  sim-host campaign "));
}

/// The same campaign with more samples in the same directory reuses the
/// parts it has, flies the new ones (and the last one again when its range
/// grew), and gives the bytes of the larger campaign flown in one go.
#[test]
fn a_campaign_grows_in_its_directory() {
    let (grown, once) = (tmp("grown"), tmp("grown-once"));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let fly = |samples: u64, dir: &Path| {
        let c = Campaign::new(small(samples, 4)).unwrap();
        pool.install(|| c.run(dir, Shard::ALL, &in_process, &|_| {})).unwrap()
    };
    assert_eq!(fly(6, &grown), (2, 0));
    // At 10 samples, before flying: part 1 holds 4..6 of the 4..8 it must.
    let grown_manifest = Campaign::new(small(10, 4)).unwrap().manifest;
    let st = grown_manifest.status(&grown);
    assert_eq!((st.done, st.missing, st.corrupt, st.outdated), (vec![0], vec![1, 2], vec![], vec![(1, "4..6".to_string())]));
    // Parts 0..4 (kept), 4..6 → 4..8 (flown again), 8..10 (new).
    assert_eq!(fly(10, &grown), (2, 1));
    assert_eq!(fly(10, &once), (3, 0));
    assert_eq!(merge(&grown), merge(&once));
    assert_eq!(parts(&grown, 3), parts(&once, 3));
    assert_eq!(std::fs::read(grown.join("campaign.json")).unwrap(), std::fs::read(once.join("campaign.json")).unwrap());
    for d in [grown, once] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Every figure of the report is a non-empty SVG whose text is at least
/// 12 px and whose two axis labels each give a unit (", unit" or
/// "(dimensionless)"); the flyby before any TCM says why the laws
/// coincide.
#[test]
fn the_report_figures_read_at_a_glance() {
    use sim_host::campaign::scenario::NavMode;
    let dir = tmp("figures");
    run(&Campaign::new(Scenario { nav: NavMode::Filter, ..small(6, 3) }).unwrap(), &dir, Shard::ALL, 2);
    merge(&dir);
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let svgs: Vec<&str> = html.split("<svg").skip(1).map(|s| s.split("</svg>").next().unwrap()).collect();
    assert!(svgs.len() >= 12, "{} figures", svgs.len());
    // The attribute's value, and a text element's content.
    let attr = |tag: &str, name: &str| tag.split(&format!("{name}=\"")).nth(1).and_then(|v| v.split('"').next()).map(str::to_string);
    for svg in &svgs {
        let texts: Vec<(f64, String)> = svg
            .split("<text")
            .skip(1)
            .map(|t| {
                let (tag, rest) = t.split_once('>').unwrap();
                let size: f64 = attr(tag, "font-size").unwrap().parse().unwrap();
                (size, rest.split("</text>").next().unwrap().trim().to_string())
            })
            .collect();
        assert!(texts.len() > 10, "an empty figure");
        assert!(texts.iter().all(|(px, _)| *px >= 12.0), "text under 12 px: {texts:?}");
        // The axis labels are the texts of their own size (between the
        // ticks' and the title's).
        let sizes: std::collections::BTreeSet<u64> = texts.iter().map(|(px, _)| (px * 1000.0) as u64).collect();
        let axis = *sizes.iter().nth(1).unwrap();
        let labels: Vec<&String> = texts.iter().filter(|(px, _)| (px * 1000.0) as u64 == axis).map(|(_, t)| t).collect();
        assert_eq!(labels.len(), 2, "{labels:?}");
        for l in labels {
            let unit = l.rsplit_once(", ").is_some_and(|(_, u)| !u.is_empty() && !u.contains(' ')) || l.ends_with("(dimensionless)");
            assert!(unit, "axis label without a unit: {l:?}");
            assert!(!l.contains('_'), "a raw column key: {l:?}");
        }
        // Tick labels: no "500.0".
        assert!(texts.iter().all(|(_, t)| !(t.ends_with(".0") && t[..t.len() - 2].parse::<f64>().is_ok())), "{texts:?}");
    }
    // (The note is wrapped over several text lines.)
    assert!(html.contains("No TCM comes before 5G5:"));
    // Δv is not negative: its KDE reflected at 0; the tail on its own
    // panel; histogram bins by rule; the gamma scale with its unit.
    for says in [
        "KDE, reflected at 0",
        "Tail of the stochastic Δv",
        "log₁₀ (1 − F) (dimensionless)",
        "bins (Freedman–Diaconis).",
        "gamma fit k, θ (m/s)",
    ] {
        assert!(html.contains(says), "{says:?} not in the report");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// The report opens in headless Chromium without a console message, and
/// the DOM it builds holds every figure.
#[test]
fn the_report_opens_in_a_browser_without_console_errors() {
    let dir = tmp("browser");
    run(&Campaign::new(small(4, 2)).unwrap(), &dir, Shard::ALL, 2);
    merge(&dir);
    let report = dir.join("report.html");
    let out = Command::new("chromium")
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0", "--dump-dom"])
        .arg(format!("file://{}", report.display()))
        .output()
        .expect("chromium runs (./scripts/test-all.sh installs Debian's chromium)");
    let (dom, log) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{log}");
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE") || l.contains("Uncaught")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    let html = std::fs::read_to_string(&report).unwrap();
    assert!(html.matches("<svg").count() >= 8);
    assert_eq!(dom.matches("<svg").count(), html.matches("<svg").count(), "figures lost by the browser's parser");
    let _ = std::fs::remove_dir_all(dir);
}

/// Two campaigns on one directory: the second is refused at once with
/// the first's pid, before any design, and the first finishes with every
/// part; a directory of another scenario's campaign is refused before the
/// design too, naming the setting that differs.
#[test]
fn a_second_campaign_on_a_directory_in_use_is_refused_at_once() {
    let dir = tmp("locked");
    let (scenario, args) = cli_campaign(&dir, 24, &["--progress-every", "0.05"]);
    let log = dir.with_extension("log");
    let mut first = args(&dir).stderr(std::fs::File::create(&log).unwrap()).stdout(std::process::Stdio::null()).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&log).unwrap_or_default().contains("progress: ") && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let t1 = std::time::Instant::now();
    let second = args(&dir).output().unwrap();
    let refused_in = t1.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "{err}");
    assert!(err.contains(&format!("is in use by another campaign run (pid {})", first.id())), "{err}");
    // The design takes seconds; the refusal comes before it.
    assert!(!err.contains("prepared in"), "{err}");
    println!("refused in {refused_in:.3} s");
    assert!(first.wait().unwrap().success(), "{}", std::fs::read_to_string(&log).unwrap());
    assert_eq!(Manifest::load(&dir).unwrap().status(&dir).done.len(), 6);
    // The first's bytes are those of the same campaign flown alone.
    let alone = dir.with_extension("alone");
    assert!(args(&alone).output().unwrap().status.success());
    assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), std::fs::read(alone.join("summary.json")).unwrap());
    assert_eq!(parts(&dir, 6), parts(&alone, 6));
    let _ = std::fs::remove_dir_all(&alone);
    // Another scenario's directory.
    let other = dir.with_extension("other.toml");
    std::fs::write(&other, "samples = 4\npart_size = 4\nbootstrap = 200\nseed = 7\n").unwrap();
    let out =
        Command::new(env!("CARGO_BIN_EXE_sim-host")).args(["campaign", "--scenario"]).arg(&other).arg("--out").arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("holds a campaign of another scenario") && err.contains("seed: 20300901 → 7"), "{err}");
    assert!(!err.contains("prepared in"), "{err}");
    for f in [scenario, other, log] {
        let _ = std::fs::remove_file(f);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM while a campaign of 2³² samples per law is still being set up
/// (the nominal flown on the ephemeris, the plans built) ends it within a
/// second, with the shell's status for the signal.
#[test]
fn a_terminated_setup_of_a_huge_campaign_ends_within_a_second() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tmp("huge");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args(["campaign", "--samples", "4294967296", "--out"])
        .arg(&dir)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(50));
    assert!(Command::new("kill").arg("-TERM").arg(child.id().to_string()).status().unwrap().success());
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed().as_secs_f64() < 1.0, "still running a second after SIGTERM");
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    println!("ended {:.3} s after SIGTERM: {status:?}", t0.elapsed().as_secs_f64());
    assert!(status.code() == Some(143) || status.signal() == Some(15), "{status:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
