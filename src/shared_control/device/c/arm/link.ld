/* mps2-an386 (Cortex-M4): code in SSRAM1 at 0x0 (standing in for flash), the constant
 * tables in the 16 MB PSRAM at 0x21000000 (so that a model over 4 MB runs too; on a real
 * part they go to flash with the code), data, bss and the stack in SSRAM2/3 at 0x20000000. */
MEMORY
{
    FLASH  (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
    TABLES (r)   : ORIGIN = 0x21000000, LENGTH = 16M
}
ENTRY(sc_reset_handler)
SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        . = ALIGN(8);
    } > FLASH
    .rodata : {
        *(.rodata*)
        . = ALIGN(8);
    } > TABLES
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : {
        _sdata = .;
        *(.data*)
        . = ALIGN(8);
        _edata = .;
    } > RAM AT > FLASH
    .bss (NOLOAD) : {
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(8);
        _ebss = .;
    } > RAM
    _estack = ORIGIN(RAM) + LENGTH(RAM);
}
