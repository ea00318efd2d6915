//! The flight library on the target: each entry point runs once on the
//! fixed reference inputs of `guidance_core::fixtures`, and the image
//! prints over semihosting
//!
//! * `result <name> <hex>…`: the bits of every output number, which the
//!   host test compares with the same calls made on the host;
//! * `cost <name> instructions=… stack=…`: the emulated instruction count
//!   (SysTick under `-icount shift=0`, calibrated against a loop of known
//!   length) and the stack high-water mark (painted window);
//! * `image text=… rodata=… data=… flash=…`: the sizes of the whole image.
//!
//! It exits with success only when every entry point returned `Ok`.
#![no_std]
#![no_main]

use core::fmt::Write as _;
use core::hint::black_box;
use core::mem::MaybeUninit;
use core::ptr::{addr_of, read_volatile, write_volatile};
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hprintln};
use guidance_core::dg;
use guidance_core::exec::{Executive, Input};
use guidance_core::fixtures;
use guidance_core::od::process_noise;
use guidance_core::plan::{GuidanceLaw, NavSource, Plan};
use guidance_core::tg::{self, TgSettings};

/// SysTick reload: the full 24-bit range.
const RELOAD: u32 = 0x00FF_FFFF;
/// SysTick wraps counted by its exception.
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    hprintln!("hard fault: {:?}", frame);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

/// SysTick ticks since start, extended past 24 bits by the wrap count.
fn ticks() -> u64 {
    loop {
        let w = WRAPS.load(Ordering::Relaxed);
        let c = SYST::get_current();
        if WRAPS.load(Ordering::Relaxed) == w {
            return u64::from(w) * u64::from(RELOAD + 1) + u64::from(RELOAD - c);
        }
    }
}

/// `2n + 1` instructions: `subs`/`bne` pairs and the final fall-through.
#[inline(never)]
fn spin(n: u32) {
    // SAFETY: register-only loop, no memory or stack access.
    unsafe {
        core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

/// Instructions per SysTick tick, from two spin loops whose lengths differ
/// by exactly 2 000 000 instructions (the call overhead cancels).
fn calibrate() -> f64 {
    let t0 = ticks();
    spin(1_000_000);
    let t1 = ticks();
    spin(2_000_000);
    let t2 = ticks();
    2_000_000.0 / ((t2 - t1) as f64 - (t1 - t0) as f64)
}

/// Bytes of stack painted below the measuring frame (the TG budget is
/// 16 KiB; decoding a whole plan by value needs far more).
const WINDOW: usize = 256 * 1024;
const PAINT: u32 = 0xC0DE_5AFE;

/// Paint `WINDOW` bytes below this function's own frame.
#[inline(never)]
fn paint() {
    let sp = cortex_m::register::msp::read() as usize - 64;
    let mut a = sp - WINDOW;
    while a < sp {
        // SAFETY: below the stack pointer, inside RAM (4 MiB, the stack
        // starts at its top): no live data is there.
        unsafe { write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }
}

/// Lowest word below `top` that is no longer painted, as bytes used.
fn high_water(top: usize) -> usize {
    let mut a = top - WINDOW;
    // SAFETY: the same window `paint` wrote.
    while a < top && unsafe { read_volatile(a as *const u32) } == PAINT {
        a += 4;
    }
    top - a
}

/// Run `f` once, measured; print its cost line.
#[inline(never)]
fn measure<R>(name: &str, per_tick: f64, f: impl FnOnce() -> R) -> R {
    let top = cortex_m::register::msp::read() as usize;
    paint();
    let t0 = ticks();
    let r = black_box(f());
    let t1 = ticks();
    let stack = high_water(top);
    let instructions = (t1 - t0) as f64 * per_tick;
    hprintln!("cost {} instructions={:.0} stack={}", name, instructions, stack);
    r
}

/// Print `result <name>` and the bits of `values`.
fn result(name: &str, values: &[f64]) {
    let mut line: heapless::String<1024> = heapless::String::new();
    let _ = write!(line, "result {name}");
    for v in values {
        let _ = write!(line, " {:016x}", v.to_bits());
    }
    hprintln!("{}", line.as_str());
}

extern "C" {
    static __stext: u8;
    static __etext: u8;
    static __srodata: u8;
    static __erodata: u8;
    static __sdata: u8;
    static __edata: u8;
    static __sidata: u8;
}

fn image_sizes() {
    // SAFETY: linker-provided symbols; only their addresses are used.
    let (text, rodata, data, flash) = unsafe {
        let a = |s: &u8| s as *const u8 as usize;
        let data = a(&*addr_of!(__edata)) - a(&*addr_of!(__sdata));
        (
            a(&*addr_of!(__etext)) - a(&*addr_of!(__stext)),
            a(&*addr_of!(__erodata)) - a(&*addr_of!(__srodata)),
            data,
            a(&*addr_of!(__sidata)) + data,
        )
    };
    hprintln!("image text={} rodata={} data={} flash={}", text, rodata, data, flash);
}

/// Room for the encoded reference plan.
static mut FRAME: [u8; 48 * 1024] = [0; 48 * 1024];
/// The standby plan slot the uplink is decoded into.
static mut SLOT: MaybeUninit<Plan> = MaybeUninit::uninit();

#[entry]
fn main() -> ! {
    let mut cp = cortex_m::Peripherals::take().unwrap_or_else(|| panic!("peripherals taken"));
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(RELOAD);
    cp.SYST.clear_current();
    cp.SYST.enable_interrupt();
    cp.SYST.enable_counter();
    // The counter reads 0 until its first reload.
    while SYST::get_current() == 0 {}
    let per_tick = calibrate();
    hprintln!("calibration instructions_per_tick={:.4}", per_tick);
    let mut ok = true;

    // Target guidance: 8 TCMs, 15 rows.
    let problem = black_box(fixtures::reference_tg_problem());
    let settings = TgSettings::default();
    match measure("tg_solve", per_tick, || tg::solve(&problem, &settings)) {
        Ok(sol) => {
            result("tg.dv", &sol.dv.map(|d| d.0).as_flattened()[..3 * problem.tcms]);
            result("tg.residuals", &sol.residuals[..problem.rows.len()]);
        }
        Err(e) => {
            hprintln!("tg_solve failed: {:?}", e);
            ok = false;
        }
    }
    // The same with two free C/A times, one window binding.
    let mut free = black_box(fixtures::reference_tg_problem_free());
    match measure("tg_solve_free", per_tick, || tg::solve_with_times(&mut free, &settings)) {
        Ok(sol) => {
            result("tg_free.dv", &sol.dv.map(|d| d.0).as_flattened()[..3 * free.tcms]);
            result("tg_free.times", &sol.times_s[..free.times.len()]);
        }
        Err(e) => {
            hprintln!("tg_solve_free failed: {:?}", e);
            ok = false;
        }
    }

    // Differential guidance.
    let (dx, stm, q) = black_box(fixtures::reference_dg());
    match measure("dg_solve", per_tick, || dg::solve(&dx, &stm, q)) {
        Ok(dv) => result("dg.dv", &dv.0),
        Err(e) => {
            hprintln!("dg_solve failed: {:?}", e);
            ok = false;
        }
    }

    // A filter step: 6-h time update and one range update.
    let (mut nav, stm, nominal, m) = black_box(fixtures::reference_filter());
    let step = measure("filter_step", per_tick, || {
        nav.propagate(m.epoch, &stm.matrix(), &process_noise(1e-18, 0.25 * fixtures::DAY)).and_then(|()| nav.measure(&nominal, &m, 25.0))
    });
    match step {
        Ok(_) => {
            result("filter.dx", &nav.dx);
            result("filter.p", nav.p.as_flattened());
        }
        Err(e) => {
            hprintln!("filter_step failed: {:?}", e);
            ok = false;
        }
    }

    // The uplink: encode the reference plan, decode and validate it.
    let plan = fixtures::reference_plan(GuidanceLaw::Target(settings), NavSource::GroundFix);
    // SAFETY: the only reference to FRAME, in the single thread of main.
    let frame: &mut [u8] = unsafe { &mut *core::ptr::addr_of_mut!(FRAME) };
    let len = plan.encode(frame).map(|b| b.len()).unwrap_or(0);
    let bytes = black_box(&frame[..len]);
    // SAFETY: the only reference to SLOT, in the single thread of main.
    let slot: &mut Plan = unsafe { (*core::ptr::addr_of_mut!(SLOT)).write(Plan::empty()) };
    let decoded = measure("plan_decode", per_tick, || slot.decode_into(bytes));
    hprintln!("plan frame_bytes={}", len);
    ok &= decoded.is_ok() && *slot == plan;

    // The executive: the first cut-off with the ground's fix, which runs a
    // TG solve and commands TCM 1.
    match Executive::new(plan) {
        Ok(mut exec) => {
            let fix = fixtures::reference_fix(exec.plan());
            let out = measure("exec_step", per_tick, || exec.step(fix.epoch, &Input::Fix(fix)));
            match out {
                Ok(out) => {
                    result("exec.dv", &out.command.map_or([f64::NAN; 3], |c| c.dv.0));
                    result("exec.dx", &out.estimate.dx);
                    ok &= out.command.is_some();
                }
                Err(e) => {
                    hprintln!("exec_step failed: {}", e);
                    ok = false;
                }
            }
        }
        Err(e) => {
            hprintln!("plan refused: {}", e);
            ok = false;
        }
    }

    image_sizes();
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}
