//! Start-up code, reset vector, stack painting.

use core::arch::global_asm;

/// Word the stack window is painted with before each measured step.
pub const STACK_PAINT: u16 = 0xA55A;

// _start: set SP, stop the watchdog, copy .data, zero .bss, call pil_main.
// It is in .text._start, which link.x places first in .text.
global_asm!(
    r#"
    .section .text._start,"ax",@progbits
    .global _start
    .type _start,@function
_start:
    mov #__stack_top, r1
    mov #0x5a80, &0x0120        ; WDTCTL = WDTPW | WDTHOLD
    mov #__sidata, r12
    mov #__sdata, r13
1:  cmp #__edata, r13
    jhs 2f
    mov @r12+, r14              ; (LLVM's assembler rejects mov @rN+, 0(rM))
    mov r14, 0(r13)
    incd r13
    jmp 1b
2:  mov #__sbss, r13
3:  cmp #__ebss, r13
    jhs 4f
    clr 0(r13)
    incd r13
    jmp 3b
4:  call #pil_main
5:  jmp 5b

    .section .reset_vector,"a",@progbits
    .word _start

    ; pil_paint_window(bytes) -> u16: paint [max(SP - bytes, __ebss), SP) with
    ; STACK_PAINT; return SP.
    .section .text.pil_paint_window,"ax",@progbits
    .global pil_paint_window
    .type pil_paint_window,@function
pil_paint_window:
    mov r1, r13
    sub r12, r13
    cmp #__ebss, r13
    jhs 1f
    mov #__ebss, r13
1:  mov r1, r12
2:  cmp r12, r13
    jhs 3f
    mov #0xa55a, 0(r13)
    incd r13
    jmp 2b
3:  ret
"#
);

unsafe extern "C" {
    fn pil_paint_window(bytes: u16) -> u16;
    static __ebss: u16;
}

/// Paints `bytes` of free stack below the stack pointer; returns the stack pointer.
pub fn paint_window(bytes: u16) -> u16 {
    // SAFETY: writes only below the current stack pointer, above .bss.
    unsafe { pil_paint_window(bytes) }
}

/// Bytes of stack used below `sp` since [`paint_window`]`(bytes)` returned `sp`. A
/// result of `bytes` or more means the window was too small to see the peak.
pub fn peak_since(sp: u16, bytes: u16) -> u16 {
    // SAFETY: reads RAM between the bottom of the painted window and `sp`.
    unsafe {
        let ebss = &raw const __ebss as u16;
        let mut p = sp.saturating_sub(bytes).max(ebss) as *const u16;
        while (p as u16) < sp && core::ptr::read_volatile(p) == STACK_PAINT {
            p = p.add(1);
        }
        sp - p as u16
    }
}
