//! Host and emulated target agree: the firmware image runs the reference
//! entry points under QEMU on a Cortex-M7 (double-precision FPU) and a
//! Cortex-M4F (f64 in software) and prints the bits of every result, which
//! must equal the same calls made here. The costs it prints are checked
//! against the flight budgets and echoed for the record.

use guidance_core::dg;
use guidance_core::exec::{Executive, Input};
use guidance_core::fixtures;
use guidance_core::od::process_noise;
use guidance_core::plan::{GuidanceLaw, NavSource};
use guidance_core::tg::{self, TgSettings};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The TG solve budget on the M7, instructions.
const TG_INSTRUCTIONS_M7: f64 = 100_000.0;
/// The TG solve stack budget, bytes.
const TG_STACK: f64 = 16.0 * 1024.0;
/// The executive's flash budget, bytes.
const EXEC_FLASH: usize = 128 * 1024;

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware")
}

/// Build and run one firmware binary for `cpu` ("m7" or "m4f"); returns
/// its standard output and the ELF path.
fn run_firmware(cpu: &str, bin: &str) -> (String, PathBuf) {
    for tool in ["qemu-system-arm", "arm-none-eabi-size"] {
        let found = Command::new(tool).arg("--version").output().is_ok_and(|o| o.status.success());
        assert!(found, "{tool} not found: run ./scripts/test-all.sh, which installs qemu-system-arm and binutils-arm-none-eabi");
    }
    let target_cpu = if cpu == "m7" { "cortex-m7" } else { "cortex-m4" };
    let target_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/firmware").join(cpu);
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(firmware_dir())
        .args(["run", "--quiet", "--release", "--bin", bin])
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env("RUSTFLAGS", format!("-C target-cpu={target_cpu}"))
        .env("CARGO_TARGET_DIR", &target_dir)
        .env("FIRMWARE_MACHINE", cpu)
        .output()
        .expect("cargo runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{bin} on {cpu} failed ({}); is the thumbv7em-none-eabihf target installed?\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    (stdout, target_dir.join("thumbv7em-none-eabihf/release").join(bin))
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// The host's results of the calls the firmware makes, by name.
fn host_results() -> BTreeMap<String, Vec<u64>> {
    let mut r = BTreeMap::new();
    let problem = fixtures::reference_tg_problem();
    let sol = tg::solve(&problem, &TgSettings::default()).unwrap();
    r.insert("tg.dv".into(), bits(&sol.dv.map(|d| d.0).as_flattened()[..3 * problem.tcms]));
    r.insert("tg.residuals".into(), bits(&sol.residuals[..problem.rows.len()]));
    let mut free = fixtures::reference_tg_problem_free();
    let sol = tg::solve_with_times(&mut free, &TgSettings::default()).unwrap();
    assert!(free.times[0].fixed_s.is_some() && free.times[1].fixed_s.is_none(), "the fixture's first window binds, its second not");
    r.insert("tg_free.dv".into(), bits(&sol.dv.map(|d| d.0).as_flattened()[..3 * free.tcms]));
    r.insert("tg_free.times".into(), bits(&sol.times_s[..free.times.len()]));
    let (dx, stm, q) = fixtures::reference_dg();
    r.insert("dg.dv".into(), bits(&dg::solve(&dx, &stm, q).unwrap().0));
    let (mut nav, stm, nominal, m) = fixtures::reference_filter();
    nav.propagate(m.epoch, &stm.matrix(), &process_noise(1e-18, 0.25 * fixtures::DAY)).unwrap();
    nav.measure(&nominal, &m, 25.0).unwrap();
    r.insert("filter.dx".into(), bits(&nav.dx));
    r.insert("filter.p".into(), bits(nav.p.as_flattened()));
    let plan = fixtures::reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let mut exec = Executive::new(plan).unwrap();
    let fix = fixtures::reference_fix(exec.plan());
    let out = exec.step(fix.epoch, &Input::Fix(fix)).unwrap();
    r.insert("exec.dv".into(), bits(&out.command.unwrap().dv.0));
    r.insert("exec.dx".into(), bits(&out.estimate.dx));
    r
}

/// `key=value` fields of the first line starting with `prefix`.
fn fields(stdout: &str, prefix: &str) -> BTreeMap<String, f64> {
    let line = stdout.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no '{prefix}' line in\n{stdout}"));
    line.split_whitespace().filter_map(|kv| kv.split_once('=')).map(|(k, v)| (k.to_string(), v.parse().unwrap())).collect()
}

/// `text + data` of an ELF as `arm-none-eabi-size` reports it.
fn flash_bytes(elf: &Path) -> usize {
    let out = Command::new("arm-none-eabi-size").arg(elf).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let row: Vec<usize> = text.lines().nth(1).unwrap().split_whitespace().take(2).map(|v| v.parse().unwrap()).collect();
    row[0] + row[1]
}

fn check(cpu: &str) {
    let (stdout, _) = run_firmware(cpu, "guidance-firmware");
    let target: BTreeMap<String, Vec<u64>> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("result "))
        .map(|l| {
            let mut it = l.split_whitespace();
            let name = it.next().unwrap().to_string();
            (name, it.map(|h| u64::from_str_radix(h, 16).unwrap()).collect())
        })
        .collect();
    let host = host_results();
    assert_eq!(target.keys().collect::<Vec<_>>(), host.keys().collect::<Vec<_>>(), "{stdout}");
    for (name, h) in &host {
        assert_eq!(&target[name], h, "{name} differs between the host and the {cpu}");
    }
    let mut report = String::new();
    for l in stdout.lines().filter(|l| ["calibration", "cost ", "image ", "plan "].iter().any(|p| l.starts_with(p))) {
        report.push_str(&format!("{cpu}: {l}\n"));
    }
    // The budget holds with free times too, a window binding.
    for entry in ["cost tg_solve ", "cost tg_solve_free "] {
        let tg_cost = fields(&stdout, entry);
        assert!(tg_cost["stack"] < TG_STACK, "{entry}: TG stack {} B over budget", tg_cost["stack"]);
        if cpu == "m7" {
            assert!(tg_cost["instructions"] < TG_INSTRUCTIONS_M7, "{entry}: TG {} instructions over budget", tg_cost["instructions"]);
        }
    }
    let (_, elf) = run_firmware(cpu, "exec-image");
    let flash = flash_bytes(&elf);
    report.push_str(&format!("{cpu}: exec-image flash={flash} (budget {EXEC_FLASH})\n"));
    assert!(flash < EXEC_FLASH, "executive image {flash} B of flash over budget");
    eprint!("{report}");
}

#[test]
fn cortex_m7_matches_the_host_bit_for_bit_within_budget() {
    check("m7");
}

#[test]
fn cortex_m4f_matches_the_host_bit_for_bit_within_budget() {
    check("m4f");
}
