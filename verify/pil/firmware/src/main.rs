//! MSP430 processor-in-the-loop firmware.
//!
//! Runs every controller of `pil_controllers!` over the test vectors linked into
//! `.rodata` (`PIL_VECTORS`), writes the outputs to `PIL_OUT` and per-controller
//! facts to `PIL_INFO`, then calls `done`. The host runner (`verify/pil/runner`) puts
//! breakpoints on `pil_mark` (called before every step and after the last one) and on
//! `done`, and reads the cycle counter of mspdebug's tracer at each stop.
#![no_std]
#![no_main]
#![feature(asm_experimental_arch)]

mod mspabi;
mod rt;

use core::ptr::{addr_of_mut, write_volatile};
use pil_controllers::{Controller, MAX_OUT, VEC_WORDS, pil_controllers};

mod vectors {
    include!(concat!(env!("OUT_DIR"), "/vectors.rs"));
}
use vectors::{COUNT, PIL_VECTORS};

/// `PIL_INFO[0]`: magic, so the runner knows it read the right memory.
const MAGIC: u16 = 0x9119;
/// Status word values.
const STATUS_RUNNING: u16 = 1;
const STATUS_DONE: u16 = 2;
const STATUS_PANIC: u16 = 0xDEAD;
const STATUS_ABORT: u16 = 0xAB07;

/// Per-controller words in `PIL_INFO` after the 4-word header.
const INFO_PER_CTRL: usize = 2;

macro_rules! harness {
    ($($c:ty),* $(,)?) => {
        const N_CTRL: usize = [$(<$c as Controller>::NAME),*].len();
        const OUT_WORDS: usize = COUNT * (0 $(+ <$c as Controller>::N_OUT)*);
        /// Header (magic, status, controllers, vectors), then per controller: peak
        /// stack bytes of one step (from the call of `step_once`, return address
        /// included) and `size_of` of its state.
        #[unsafe(no_mangle)]
        static mut PIL_INFO: [u16; 4 + INFO_PER_CTRL * N_CTRL] = [0; 4 + INFO_PER_CTRL * N_CTRL];
        /// Outputs, controller after controller, `COUNT * N_OUT` words each.
        #[unsafe(no_mangle)]
        static mut PIL_OUT: [i16; OUT_WORDS] = [0; OUT_WORDS];

        fn run_all() {
            let mut slot = 0usize;
            let mut off = 0usize;
            $(
                const { assert!(<$c as Controller>::N_IN <= VEC_WORDS && <$c as Controller>::N_OUT <= MAX_OUT) };
                off = run::<$c>(slot, off);
                slot += 1;
            )*
            let _ = (slot, off);
        }
    };
}
pil_controllers!(harness);

fn set_status(v: u16) {
    info(1, v)
}

fn info(i: usize, v: u16) {
    // SAFETY: single-threaded, no interrupts; volatile so the runner sees it.
    unsafe { write_volatile(addr_of_mut!(PIL_INFO[i]), v) }
}

/// Breakpoint target: called before each step and after the last step of a controller.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn pil_mark(id: u16) {
    static mut LAST: u16 = 0;
    // SAFETY: as for `info`.
    unsafe { write_volatile(addr_of_mut!(LAST), id) }
}

/// Breakpoint target: the run is over (status in `PIL_INFO[1]`).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn done() -> ! {
    loop {
        core::hint::spin_loop();
    }
}

/// One step, never inlined, so every controller is measured through the same call.
#[inline(never)]
fn step_once<C: Controller>(c: &mut C, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
    c.step(x, u)
}

fn run<C: Controller>(slot: usize, off: usize) -> usize {
    let mut c = C::new();
    let sp = rt::paint();
    for (i, x) in PIL_VECTORS.iter().enumerate() {
        pil_mark(((slot as u16) << 12) | i as u16);
        let mut u = [0i16; MAX_OUT];
        step_once(&mut c, x, &mut u);
        for (j, &w) in u.iter().take(C::N_OUT).enumerate() {
            // SAFETY: off + COUNT * N_OUT <= OUT_WORDS by construction of OUT_WORDS.
            unsafe { write_volatile(addr_of_mut!(PIL_OUT[off + i * C::N_OUT + j]), w) }
        }
    }
    pil_mark(((slot as u16) << 12) | 0x0FFF);
    let base = 4 + INFO_PER_CTRL * slot;
    // +2: the return address of the step_once call (its slot is at `sp`, not painted).
    info(base, rt::peak_since(sp) + 2);
    info(base + 1, core::mem::size_of::<C>() as u16);
    core::hint::black_box(&mut c);
    off + COUNT * C::N_OUT
}

#[unsafe(no_mangle)]
extern "C" fn pil_main() -> ! {
    info(0, MAGIC);
    set_status(STATUS_RUNNING);
    info(2, N_CTRL as u16);
    info(3, COUNT as u16);
    run_all();
    set_status(STATUS_DONE);
    done()
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    set_status(STATUS_PANIC);
    done()
}
