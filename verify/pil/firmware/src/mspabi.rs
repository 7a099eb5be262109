//! MSP430 EABI run-time helpers that LLVM calls and Rust's `compiler_builtins` does not
//! define for this target (see README.md, "EABI helpers", for how the list was found).
//!
//! * Multiplies (`__mspabi_mpyi`, `mpyl`, `mpyll`, and `mpysl`, which LLVM never emits
//!   but the harness's `fixed_wide` controller calls): two variants, chosen by the
//!   `hwmult` feature:
//!   - default: software shift-and-add (a part without a multiplier);
//!   - `hwmult`: the MPY16 peripheral at 0x0130 (MPY, MPYS, MAC, MACS, OP2, RESLO,
//!     RESHI, SUMEXT), which is what mspdebug's `simio add hwmult` simulates (it has no
//!     MPY32 at 0x0140). Interrupts are masked around each use, as on real parts.
//!
//!   `__mspabi_mpyl` (32x32) has a fast path in both variants for operands whose high
//!   words are 0 or -1 (zero- or sign-extended 16-bit values, which is what the generated
//!   `mul16`/`mul16x32` pass): the 16x16 product of the low words (16 unrolled
//!   shift-and-add steps, or one MPY), with the high word corrected for a -1 high word;
//!   both high words 0 skip the correction (and, on MPY16, the checks of the other path).
//! * 32-bit variable shifts (`__mspabi_slll`, `srll`, `sral`): a loop of 1-bit shifts.
//! * 16-bit division (`__mspabi_divi`, `divu`, `remi`, `remu`): shift-and-subtract.
//! * `abort` (LLVM lowers `llvm.trap` to a call to it): marks the run as aborted.
//! * `__mspabi_divul` (u32 / u32): 16 unrolled restoring steps when the divisor fits 16
//!   bits and the quotient does (the generated `div32_16`'s case), else `__udivsi3`.
//! * f32 and the other 32-bit division helpers: a jump (`br #f`, 3 cycles) to the
//!   `compiler_builtins` function with the same semantics and calling convention.
//!   (A linker-script `PROVIDE(__mspabi_addf = __addsf3)` would cost nothing, but lld
//!   does not fetch archive members for symbols named in scripts: "symbol not found".)
//!
//! Calling conventions (MSP430 EABI, as LLVM implements them): arguments in R12..R15,
//! result in R12(:R13..), R4..R10 callee-saved. 64-bit helpers (`mpyll`) use LLVM's
//! `MSP430_BUILTIN` convention instead: first operand R8:R11, second R12:R15, result
//! R12:R15 (low word first), and R8..R10 must still be preserved.

use core::arch::global_asm;

// ---------------------------------------------------------------- shifts, division
global_asm!(
    r#"
    .section .text.__mspabi_slll,"ax",@progbits
    .global __mspabi_slll
    .type __mspabi_slll,@function
; u32 (R12:R13) << R14
__mspabi_slll:
    tst r14
    jz 2f
1:  rla r12
    rlc r13
    dec r14
    jnz 1b
2:  ret

    .section .text.__mspabi_srll,"ax",@progbits
    .global __mspabi_srll
    .type __mspabi_srll,@function
; u32 (R12:R13) >> R14 (logical)
__mspabi_srll:
    tst r14
    jz 2f
1:  clrc
    rrc r13
    rrc r12
    dec r14
    jnz 1b
2:  ret

    .section .text.__mspabi_sral,"ax",@progbits
    .global __mspabi_sral
    .type __mspabi_sral,@function
; i32 (R12:R13) >> R14 (arithmetic)
__mspabi_sral:
    tst r14
    jz 2f
1:  rra r13
    rrc r12
    dec r14
    jnz 1b
2:  ret

    .section .text.__pil_udivmodhi,"ax",@progbits
    .type __pil_udivmodhi,@function
; unsigned R12 / R13 -> quotient R12, remainder R14 (restoring division, 16 steps).
; Division by zero gives quotient 0xFFFF, remainder = dividend (callers in Rust
; never divide by zero: it panics before the call).
__pil_udivmodhi:
    clr r14                 ; remainder
    mov #16, r15
1:  rla r12                 ; shift dividend MSB into ...
    rlc r14                 ; ... the remainder
    cmp r13, r14            ; remainder >= divisor ?
    jlo 2f
    sub r13, r14
    bis #1, r12             ; quotient bit (the bit shifted out of R12 was the dividend's)
2:  dec r15
    jnz 1b
    ret

    .section .text.__mspabi_divul,"ax",@progbits
    .global __mspabi_divul
    .type __mspabi_divul,@function
; u32 R12:R13 / R14:R15 -> R12:R13. Fast path for a 16-bit divisor and a quotient that
; fits 16 bits (dividend high word below the divisor): 16 unrolled restoring steps with
; the remainder in R13 and the dividend, then the quotient, in R12 (a carry out of R13 is
; a 17-bit remainder, which is at least the divisor). Otherwise compiler_builtins.
__mspabi_divul:
    tst r15
    jnz 3f
    cmp r14, r13
    jhs 3f
    mov #1, r11             ; quotient bit (a register: `bis r11` is one cycle)
    .rept 16
    rla r12
    rlc r13
    jc 1f
    cmp r14, r13
    jlo 2f
1:  sub r14, r13
    bis r11, r12
2:
    .endr
    clr r13
    ret
3:  br #__udivsi3

    .section .text.__mspabi_divu,"ax",@progbits
    .global __mspabi_divu
    .type __mspabi_divu,@function
__mspabi_divu:
    call #__pil_udivmodhi
    ret

    .section .text.__mspabi_remu,"ax",@progbits
    .global __mspabi_remu
    .type __mspabi_remu,@function
__mspabi_remu:
    call #__pil_udivmodhi
    mov r14, r12
    ret

    .section .text.__pil_sdivmodhi,"ax",@progbits
    .type __pil_sdivmodhi,@function
; signed R12 / R13 -> quotient R12, remainder R14 (truncating, remainder has the
; dividend's sign). R11 holds the signs: bit0 = negate quotient, bit1 = negate remainder.
__pil_sdivmodhi:
    clr r11
    tst r12
    jge 1f
    inv r12
    inc r12
    xor #3, r11
1:  tst r13
    jge 2f
    inv r13
    inc r13
    xor #1, r11
2:  call #__pil_udivmodhi
    bit #1, r11
    jz 3f
    inv r12
    inc r12
3:  bit #2, r11
    jz 4f
    inv r14
    inc r14
4:  ret

    .section .text.__mspabi_divi,"ax",@progbits
    .global __mspabi_divi
    .type __mspabi_divi,@function
__mspabi_divi:
    call #__pil_sdivmodhi
    ret

    .section .text.__mspabi_remi,"ax",@progbits
    .global __mspabi_remi
    .type __mspabi_remi,@function
__mspabi_remi:
    call #__pil_sdivmodhi
    mov r14, r12
    ret
"#
);

// Jumps from EABI names to compiler_builtins. Each is in its own section, so
// --gc-sections drops the unused ones.
macro_rules! jump_to_builtin {
    ($($eabi:literal => $builtin:literal,)*) => {
        global_asm!($(concat!(
            ".section .text.", $eabi, ",\"ax\",@progbits\n",
            ".global ", $eabi, "\n",
            ".type ", $eabi, ",@function\n",
            $eabi, ":\n",
            "    br #", $builtin, "\n",
        )),*);
    };
}

jump_to_builtin! {
    // f32 arithmetic, conversions (EABI tables 6, 8)
    "__mspabi_addf" => "__addsf3",
    "__mspabi_subf" => "__subsf3",
    "__mspabi_mpyf" => "__mulsf3",
    "__mspabi_divf" => "__divsf3",
    "__mspabi_fixfli" => "__fixsfsi",
    "__mspabi_fixful" => "__fixunssfsi",
    "__mspabi_fltlif" => "__floatsisf",
    "__mspabi_fltulf" => "__floatunsisf",
    // f32 comparison (EABI table 7). LLVM compares the result with 0 using the
    // predicate (OEQ, UNE, OGE, OLT, OLE, OGT). __lesf2 returns -1/0/1, and 1 for
    // unordered, so OGE/OGT with a NaN operand come out true: NaN-free code only.
    "__mspabi_cmpf" => "__lesf2",
    // f64 conversions (EABI tables 6, 8), plain C convention: `libm`'s f32 `sinf`, `cosf`
    // (and the range reduction of large arguments) compute in f64 inside.
    "__mspabi_cvtfd" => "__extendsfdf2",
    "__mspabi_cvtdf" => "__truncdfsf2",
    "__mspabi_fixdli" => "__fixdfsi",
    "__mspabi_fltlid" => "__floatsidf",
    // 32-bit division (EABI table 9)
    "__mspabi_divli" => "__divsi3",
    "__mspabi_remli" => "__modsi3",
    "__mspabi_remul" => "__umodsi3",
}
// f64 arithmetic and comparison (EABI tables 5, 7). LLVM calls them with the
// MSP430_BUILTIN convention (first operand R8:R11, second R12:R15, result R12:R15 or
// R12), compiler_builtins' functions take the C convention (first operand R12:R15,
// second on the stack), so each is a shim: the second operand pushed (its low word at
// the lowest address), the first moved to R12:R15, the call, the stack restored. R8..R10
// are preserved (the C callee saves R4..R10). Only `libm`'s f32 functions use f64 (the
// generated firmware never does); the PIL checks their results bit for bit against the
// host. Comparisons map to `__ledf2` like `__mspabi_cmpf`: NaN-free code only.
macro_rules! builtin_f64_shim {
    ($($eabi:literal => $builtin:literal,)*) => {
        global_asm!($(concat!(
            ".section .text.", $eabi, ",\"ax\",@progbits\n",
            ".global ", $eabi, "\n",
            ".type ", $eabi, ",@function\n",
            $eabi, ":\n",
            "    push r15\n",
            "    push r14\n",
            "    push r13\n",
            "    push r12\n",
            "    mov r8, r12\n",
            "    mov r9, r13\n",
            "    mov r10, r14\n",
            "    mov r11, r15\n",
            "    call #", $builtin, "\n",
            "    add #8, sp\n",
            "    ret\n",
        )),*);
    };
}

builtin_f64_shim! {
    "__mspabi_addd" => "__adddf3",
    "__mspabi_subd" => "__subdf3",
    "__mspabi_mpyd" => "__muldf3",
    "__mspabi_divd" => "__divdf3",
    "__mspabi_cmpd" => "__ledf2",
}
// Not provided on purpose: 64-bit division (__mspabi_divlli, ...; MSP430_BUILTIN too).
// The firmware must not use i64 division, and a link error says so.

// ------------------------------------------------------- multiplies: shift-and-add
#[cfg(not(feature = "hwmult"))]
global_asm!(
    r#"
    .section .text.__mspabi_mpyi,"ax",@progbits
    .global __mspabi_mpyi
    .type __mspabi_mpyi,@function
; R12 * R13 -> R12 (low 16 bits)
__mspabi_mpyi:
    mov r12, r14            ; multiplicand, shifted left
    clr r12                 ; product
1:  clrc
    rrc r13                 ; next multiplier bit -> C
    jnc 2f
    add r14, r12
2:  rla r14
    tst r13                 ; stop when no multiplier bits are left
    jnz 1b
    ret

    .section .text.__mspabi_mpysl,"ax",@progbits
    .global __mspabi_mpysl
    .type __mspabi_mpysl,@function
; signed R12 * R13 -> R12:R13 (32 bits): unsigned 16x16 product, then subtract
; (a < 0 ? b : 0) + (b < 0 ? a : 0) from the high word.
__mspabi_mpysl:
    push r10
    clr r11                 ; high-word correction
    tst r12
    jge 1f
    add r13, r11
1:  tst r13
    jge 2f
    add r12, r11
2:  mov r12, r14            ; multiplicand (32 bits, R14:R15), shifted left
    clr r15
    mov r13, r10            ; multiplier, shifted right
    clr r12
    clr r13                 ; product R12:R13
3:  clrc
    rrc r10
    jnc 4f
    add r14, r12
    addc r15, r13
4:  rla r14
    rlc r15
    tst r10
    jnz 3b
    sub r11, r13
    pop r10
    ret

    .section .text.__mspabi_mpyl,"ax",@progbits
    .global __mspabi_mpyl
    .type __mspabi_mpyl,@function
; R12:R13 * R14:R15 -> R12:R13 (low 32 bits).
; Fast path when both high words are 0 or -1 (sign- or zero-extended 16-bit values,
; what `(a as i32) * (b as i32)` passes for i16/u16 operands; H is 0 or -1 iff H equals
; its own high byte sign-extended, swpb + sxt). Then, with a = Ha*2^16 + La and the same
; for b, the low 32 bits are La*Lb + ((Ha & Lb) + (Hb & La))*2^16 with H = -1 read as
; -1: the unsigned 16x16 product of the low words in 16 unrolled shift-and-add steps (the
; product shifts right through R15:R11, so no loop counter and no 32-bit multiplicand
; shift), the high word minus (Ha & Lb) + (Hb & La). Otherwise the general loop below.
__mspabi_mpyl:
    tst r13
    jnz 7f
    tst r15
    jz 8f                   ; both high words 0: correction (R13) and R15 are already 0
7:  mov r13, r11
    swpb r11
    sxt r11                 ; = R13 iff R13 is 0 or -1
    cmp r13, r11
    jne 5f
    mov r15, r11
    swpb r11
    sxt r11
    cmp r15, r11
    jne 5f
    and r14, r13            ; Ha & Lb (Ha = 0 or -1)
    and r12, r15            ; Hb & La
    add r15, r13            ; high-word correction
    clr r15                 ; product high word; R11 (low) is shifted out entirely
8:
    .rept 16
    rra r14                 ; next multiplier bit -> C
    jnc 6f
    add r12, r15            ; C = carry out of the high word
6:  rrc r15
    rrc r11
    .endr
    sub r13, r15
    mov r11, r12
    mov r15, r13
    ret
5:  push r10
    clr r10                 ; product R10:R11
    clr r11
1:  clrc
    rrc r15                 ; multiplier R14:R15 >> 1, bit -> C
    rrc r14
    jnc 2f
    add r12, r10
    addc r13, r11
2:  rla r12                 ; multiplicand R12:R13 << 1
    rlc r13
    tst r14
    jnz 1b
    tst r15
    jnz 1b
    mov r10, r12
    mov r11, r13
    pop r10
    ret

    .section .text.__mspabi_mpyll,"ax",@progbits
    .global __mspabi_mpyll
    .type __mspabi_mpyll,@function
; MSP430_BUILTIN: R8:R11 * R12:R15 -> R12:R15 (low 64 bits)
__mspabi_mpyll:
    push r10
    push r9
    push r8
    push r7
    push r6
    push r5
    push r4
    clr r4                  ; product R4:R7
    clr r5
    clr r6
    clr r7
1:  clrc
    rrc r15                 ; multiplier R12:R15 >> 1
    rrc r14
    rrc r13
    rrc r12
    jnc 2f
    add r8, r4
    addc r9, r5
    addc r10, r6
    addc r11, r7
2:  rla r8                  ; multiplicand R8:R11 << 1
    rlc r9
    rlc r10
    rlc r11
    tst r12
    jnz 1b
    tst r13
    jnz 1b
    tst r14
    jnz 1b
    tst r15
    jnz 1b
    mov r4, r12
    mov r5, r13
    mov r6, r14
    mov r7, r15
    pop r4
    pop r5
    pop r6
    pop r7
    pop r8
    pop r9
    pop r10
    ret
"#
);

// ------------------------------------------- multiplies: MPY16 hardware multiplier
#[cfg(feature = "hwmult")]
global_asm!(
    r#"
    .equ MPY,    0x0130
    .equ MPYS,   0x0132
    .equ MAC,    0x0134
    .equ OP2,    0x0138
    .equ RESLO,  0x013a
    .equ RESHI,  0x013c
    .equ SUMEXT, 0x013e

    .section .text.__mspabi_mpyi,"ax",@progbits
    .global __mspabi_mpyi
    .type __mspabi_mpyi,@function
__mspabi_mpyi:
    push sr
    dint
    nop
    mov r12, &MPY
    mov r13, &OP2
    mov &RESLO, r12
    pop sr
    ret

    .section .text.__mspabi_mpysl,"ax",@progbits
    .global __mspabi_mpysl
    .type __mspabi_mpysl,@function
__mspabi_mpysl:
    push sr
    dint
    nop
    mov r12, &MPYS
    mov r13, &OP2
    mov &RESLO, r12
    mov &RESHI, r13
    pop sr
    ret

    .section .text.__mspabi_mpyl,"ax",@progbits
    .global __mspabi_mpyl
    .type __mspabi_mpyl,@function
; R12:R13 * R14:R15 -> R12:R13: a0*b0 + ((a0*b1 + a1*b0) << 16).
; Fast path when both high words are 0 or -1 (see the software variant): one unsigned
; MPY of the low words, the high word minus (Ha & Lb) + (Hb & La).
__mspabi_mpyl:
    tst r13
    jnz 7f
    tst r15
    jnz 7f
    push sr                 ; both high words 0: one unsigned product
    dint
    nop
    mov r12, &MPY
    mov r14, &OP2
    mov &RESLO, r12
    mov &RESHI, r13
    pop sr
    ret
7:  mov r13, r11
    swpb r11
    sxt r11                 ; = R13 iff R13 is 0 or -1
    cmp r13, r11
    jne 5f
    mov r15, r11
    swpb r11
    sxt r11
    cmp r15, r11
    jne 5f
    and r14, r13            ; Ha & Lb
    and r12, r15            ; Hb & La
    add r15, r13            ; high-word correction
    push sr
    dint
    nop
    mov r12, &MPY
    mov r14, &OP2
    mov &RESLO, r12
    mov &RESHI, r15
    pop sr
    sub r13, r15
    mov r15, r13
    ret
5:  push sr
    dint
    nop
    mov r12, &MPY
    mov r14, &OP2           ; a0*b0
    mov &RESLO, r11
    mov &RESHI, &RESLO      ; carry the high word into the accumulator
    mov r12, &MAC
    mov r15, &OP2           ; += a0*b1
    mov r13, &MAC
    mov r14, &OP2           ; += a1*b0
    mov &RESLO, r13
    mov r11, r12
    pop sr
    ret

    .section .text.__mspabi_mpyll,"ax",@progbits
    .global __mspabi_mpyll
    .type __mspabi_mpyll,@function
; MSP430_BUILTIN: a = R8:R11, b = R12:R15 -> R12:R15, column by column with MAC;
; R7 counts the carries out of the 32-bit accumulator (SUMEXT after each MAC).
__mspabi_mpyll:
    push r7
    push r6
    push r5
    push r4
    push sr
    dint
    nop
    mov r8, &MPY            ; column 0
    mov r12, &OP2
    mov &RESLO, r4
    mov &RESHI, &RESLO
    mov #0, &RESHI
    mov r8, &MAC            ; column 1
    mov r13, &OP2
    mov &SUMEXT, r7
    mov r9, &MAC
    mov r12, &OP2
    add &SUMEXT, r7
    mov &RESLO, r5
    mov &RESHI, &RESLO
    mov r7, &RESHI
    mov r8, &MAC            ; column 2
    mov r14, &OP2
    mov r9, &MAC
    mov r13, &OP2
    mov r10, &MAC
    mov r12, &OP2
    mov &RESLO, r6
    mov &RESHI, &RESLO      ; column 3 (low 16 bits only: carries don't matter)
    mov r8, &MAC
    mov r15, &OP2
    mov r9, &MAC
    mov r14, &OP2
    mov r10, &MAC
    mov r13, &OP2
    mov r11, &MAC
    mov r12, &OP2
    mov &RESLO, r15
    mov r4, r12
    mov r5, r13
    mov r6, r14
    pop sr
    pop r4
    pop r5
    pop r6
    pop r7
    ret
"#
);

unsafe extern "C" {
    fn done() -> !;
}

/// LLVM lowers `llvm.trap` (e.g. `core::intrinsics::abort`) on MSP430 to `call #abort`.
#[unsafe(no_mangle)]
extern "C" fn abort() -> ! {
    crate::set_status(crate::STATUS_ABORT);
    // SAFETY: `done` never returns; it is the runner's breakpoint.
    unsafe { done() }
}
