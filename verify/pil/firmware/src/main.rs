//! MSP430 processor-in-the-loop firmware.
//!
//! Runs every controller of `pil_controllers!` that belongs to this build's image
//! (`PIL_IMAGE`, see `pil_controllers::image`) as one sequence over its vectors, which it
//! generates on the target with `pil_vectors::Vectors` (the same code the host runner
//! runs), or over the recorded closed-loop stream `REPLAY`. Outputs go to the buffer
//! `PIL_OUT`; when it is full, and after each controller, the firmware calls `pil_flush`,
//! where the runner's breakpoint dumps it, so every output of every step is compared.
//! On `SAMPLES` evenly spaced steps per controller it paints a stack window and calls
//! `pil_mark` before and after the step, where the runner reads the tracer's cycle and
//! instruction counters. Per-controller facts (vectors run, peak stack, state size,
//! checksum of the input words) go to `PIL_INFO`; then it calls `done`.
#![no_std]
#![no_main]
#![feature(asm_experimental_arch)]

mod mspabi;
mod rt;

use core::ptr::{addr_of, addr_of_mut, read_volatile, write_volatile};
use pil_controllers::{Controller, MAX_OUT, Source, VEC_WORDS, pil_controllers};
use pil_vectors::{Fletcher32, Vectors};

mod params {
    include!(concat!(env!("OUT_DIR"), "/params.rs"));
}
use params::{COUNT, IMAGE, REPLAY, SAMPLES, SEED};

/// `PIL_INFO[0]`: magic, so the runner knows it read the right memory.
const MAGIC: u16 = 0x9119;
/// Status word values.
const STATUS_RUNNING: u16 = 1;
const STATUS_DONE: u16 = 2;
const STATUS_PANIC: u16 = 0xDEAD;
const STATUS_ABORT: u16 = 0xAB07;

/// Header words of `PIL_INFO`: magic, status, controllers, vectors.
const INFO_HEADER: usize = 4;
/// Per-controller words in `PIL_INFO`: vectors run, peak stack bytes of one step
/// (return address included), `size_of` its state, Fletcher-32 of its input words (2).
const INFO_PER_CTRL: usize = 5;
/// Words of the output buffer (4 KiB of the 8 KiB of RAM).
const OUT_WORDS: usize = 2048;
/// Bytes of stack painted below the stack pointer before each measured step. The
/// runner flags a step whose stack reaches the bottom of the window.
const STACK_WINDOW: u16 = 768;
/// `pil_mark` phases.
const PHASE_BEGIN: u16 = 0;
const PHASE_END: u16 = 1;

/// The output buffer; the runner dumps it at each `pil_flush`.
#[unsafe(no_mangle)]
static mut PIL_OUT: [i16; OUT_WORDS] = [0; OUT_WORDS];
/// Words in `PIL_OUT`.
static mut OUT_LEN: u16 = 0;

macro_rules! harness {
    ($($c:ty),* $(,)?) => {
        const N_CTRL: usize = [$(<$c as Controller>::NAME),*].len();
        /// Header, then `INFO_PER_CTRL` words per controller (see `INFO_PER_CTRL`).
        #[unsafe(no_mangle)]
        static mut PIL_INFO: [u16; INFO_HEADER + INFO_PER_CTRL * N_CTRL] =
            [0; INFO_HEADER + INFO_PER_CTRL * N_CTRL];

        fn run_all() {
            let mut slot = 0u16;
            $(
                const {
                    assert!(<$c as Controller>::INPUTS.len() <= VEC_WORDS);
                    assert!(<$c as Controller>::N_OUT <= MAX_OUT);
                };
                // A constant condition: the other images' controllers are not linked.
                if <$c as Controller>::IMAGES & IMAGE != 0 {
                    run::<$c>(slot);
                }
                slot += 1;
            )*
            let _ = slot;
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

/// Breakpoint target: called just before (`phase` 0) and just after (`phase` 1) each
/// measured step.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn pil_mark(slot: u16, step: u16, phase: u16) {
    static mut LAST: [u16; 3] = [0; 3];
    // SAFETY: as for `info`; the stores keep the arguments live in R12..R14.
    unsafe { write_volatile(addr_of_mut!(LAST), [slot, step, phase]) }
}

/// Breakpoint target: `PIL_OUT[..words]` holds the next outputs of controller `slot`.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn pil_flush(slot: u16, words: u16) {
    static mut LAST: [u16; 2] = [0; 2];
    // SAFETY: as for `pil_mark`.
    unsafe { write_volatile(addr_of_mut!(LAST), [slot, words]) }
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

/// Hands the buffered outputs to the runner and empties the buffer.
fn flush(slot: u16) {
    // SAFETY: single-threaded; the runner reads PIL_OUT while the CPU is stopped.
    unsafe {
        let len = read_volatile(addr_of!(OUT_LEN));
        if len > 0 {
            pil_flush(slot, len);
            write_volatile(addr_of_mut!(OUT_LEN), 0);
        }
    }
}

/// Appends one step's outputs, flushing first when they do not fit.
fn push_outputs(slot: u16, u: &[i16]) {
    // SAFETY: single-threaded; `len + u.len() <= OUT_WORDS` after the flush.
    unsafe {
        if read_volatile(addr_of!(OUT_LEN)) as usize + u.len() > OUT_WORDS {
            flush(slot);
        }
        let len = read_volatile(addr_of!(OUT_LEN)) as usize;
        for (j, &w) in u.iter().enumerate() {
            write_volatile(addr_of_mut!(PIL_OUT[len + j]), w);
        }
        write_volatile(addr_of_mut!(OUT_LEN), (len + u.len()) as u16);
    }
}

/// The number of vectors controller `C` runs.
fn vectors_of<C: Controller>() -> u16 {
    match C::SOURCE {
        Source::Random => COUNT.min(C::MAX_VECTORS),
        Source::Replay => REPLAY.len() as u16,
    }
}

/// Vector `i` of controller `C` (the next of `random` for random sources).
fn vector_of<C: Controller>(random: &mut Vectors, i: u16) -> [i16; VEC_WORDS] {
    match C::SOURCE {
        Source::Random => random.next_vector(),
        Source::Replay => {
            let mut x = [0i16; VEC_WORDS];
            for (w, &r) in x.iter_mut().zip(&REPLAY[i as usize]) {
                *w = r as i16;
            }
            x
        }
    }
}

fn run<C: Controller>(slot: u16) {
    let n = vectors_of::<C>();
    // Measured steps: 0, stride, 2·stride, ... (SAMPLES of them, or every step).
    let stride = (n / SAMPLES).max(1);
    let mut until_sample = 0u16;
    let mut peak = 0u16;
    let mut inputs = Fletcher32::new();
    let mut random = Vectors::new(SEED, C::INPUTS);
    let mut c = C::new();
    for i in 0..n {
        let x = vector_of::<C>(&mut random, i);
        inputs.extend(&x[..C::INPUTS.len()]);
        let mut u = [0i16; MAX_OUT];
        if until_sample == 0 {
            until_sample = stride;
            let sp = rt::paint_window(STACK_WINDOW);
            pil_mark(slot, i, PHASE_BEGIN);
            step_once(&mut c, &x, &mut u);
            pil_mark(slot, i, PHASE_END);
            peak = peak.max(rt::peak_since(sp, STACK_WINDOW));
        } else {
            step_once(&mut c, &x, &mut u);
        }
        until_sample -= 1;
        push_outputs(slot, &u[..C::N_OUT]);
    }
    flush(slot);
    let base = INFO_HEADER + INFO_PER_CTRL * slot as usize;
    let [a, b] = inputs.words();
    info(base, n);
    // +2: the return address of the step_once call (its slot is at `sp`, not painted).
    info(base + 1, peak + 2);
    info(base + 2, core::mem::size_of::<C>() as u16);
    info(base + 3, a);
    info(base + 4, b);
    core::hint::black_box(&mut c);
}

#[unsafe(no_mangle)]
extern "C" fn pil_main() -> ! {
    info(0, MAGIC);
    set_status(STATUS_RUNNING);
    info(2, N_CTRL as u16);
    info(3, COUNT);
    run_all();
    set_status(STATUS_DONE);
    done()
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    set_status(STATUS_PANIC);
    done()
}
