//! The executive alone, as it would be linked for flight: decode the
//! uplinked frame (encoded on the host by the build script), validate it,
//! and run the whole timeline with the ground's fixes, no formatting code.
//! Its size is the executive's flash footprint; it exits with success when
//! every TCM was commanded.
#![no_std]
#![no_main]

use core::hint::black_box;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use guidance_core::exec::{Executive, Input, NavFix};
use guidance_core::plan::Plan;

static FRAME: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/plan.bin"));

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

fn run() -> Option<u32> {
    let plan = Plan::<12, 24, 64>::decode(black_box(FRAME)).ok()?;
    let mut exec = Executive::new(plan).ok()?;
    let var = [1.0, 1.0, 1.0, 1e-12, 1e-12, 1e-12];
    while let Some(cut) = exec.next_cutoff() {
        let fix = NavFix { epoch: cut, dx: black_box([1.0, -1.0, 0.5, 1e-6, 0.0, -1e-6]), var };
        exec.step(cut, &Input::Fix(fix)).ok()?;
    }
    Some(exec.state().counters.commands)
}

#[entry]
fn main() -> ! {
    let ok = run() == Some(8);
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}
