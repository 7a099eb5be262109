/* Minimal MSP430 memory map for the link check of the C harness (as the PIL firmware's:
 * plain RAM; peripherals such as the hwmult at 0x0130 live below 0x0200).
 *   RAM   0x0200..0x21FF  .data, .bss, then the stack (grows down from the top)
 *   ROM   0x2200..0xFFDF  .text (_start first), .rodata, .data load image (the simulator's
 *                         memory is flat, so code may start right above RAM: 55 KiB)
 *   RESET 0xFFFE          reset vector -> _start
 */
MEMORY
{
  RAM   (rwx) : ORIGIN = 0x0200, LENGTH = 0x2000
  ROM   (rx)  : ORIGIN = 0x2200, LENGTH = 0xDDE0
  RESET (r)   : ORIGIN = 0xFFFE, LENGTH = 2
}

ENTRY(_start)

SECTIONS
{
  .text : ALIGN(2)
  {
    KEEP(*(.text._start))
    *(.text .text.*)
    . = ALIGN(2);
  } > ROM

  .rodata : ALIGN(2)
  {
    *(.rodata .rodata.*)
    . = ALIGN(2);
  } > ROM

  .data : ALIGN(2)
  {
    __sdata = .;
    *(.data .data.*)
    . = ALIGN(2);
    __edata = .;
  } > RAM AT > ROM
  __sidata = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(2)
  {
    __sbss = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(2);
    __ebss = .;
  } > RAM

  __stack_top = ORIGIN(RAM) + LENGTH(RAM);

  .reset_vector :
  {
    KEEP(*(.reset_vector))
  } > RESET

  /DISCARD/ :
  {
    *(.ARM.exidx .ARM.exidx.*)
  }
}
