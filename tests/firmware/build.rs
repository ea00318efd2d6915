//! Put memory.x where the linker finds it, link with cortex-m-rt's script,
//! and encode the reference uplink frame on the host for the executive
//! image to decode on the target.
use guidance_core::fixtures::reference_plan;
use guidance_core::plan::{GuidanceLaw, NavSource};
use guidance_core::tg::TgSettings;
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
    let mut buf = vec![0u8; 1 << 16];
    let frame = plan.encode(&mut buf).expect("the reference plan fits 64 KiB");
    fs::write(out.join("plan.bin"), frame).expect("OUT_DIR is writable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg=-Tlink.x");
    println!("cargo:rerun-if-changed=memory.x");
}
